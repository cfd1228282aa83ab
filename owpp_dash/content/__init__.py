"""The dashboard's words: display names and units, teaching texts, error messages and
the lessons' data.
"""
