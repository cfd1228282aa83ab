"""Scripts sent to the page (one sender, ``page_script``), the vendored plotly.js bundle
and the wait for the page's first paint.
"""
