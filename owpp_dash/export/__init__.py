"""The download: the export bundle, its runs and figures as files, and the zip writer.
"""
