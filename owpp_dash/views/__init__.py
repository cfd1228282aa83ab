"""What the page shows: the view panel's tabs, the renderer that writes results into
the handles, and one module per tab or text (atlas, controller, lessons, metrics,
mode & controller, share, pre-training status, the splash).
"""
