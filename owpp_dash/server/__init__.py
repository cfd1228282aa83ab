"""The web server: the viser application, the origin and input guards, the served page
and its cache, and the work done once at start.
"""
