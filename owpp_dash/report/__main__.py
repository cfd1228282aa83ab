"""``python -m owpp_dash.report``: the same as the ``owpp-report`` console script."""

import sys

from .cli import main

if __name__ == "__main__":
    sys.exit(main())
