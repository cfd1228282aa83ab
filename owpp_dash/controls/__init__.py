"""The control panel: its handles and their plain reads, the number fields, the settings
as a link and a file, and the hints on what each input can do.
"""
