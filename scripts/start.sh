#!/usr/bin/env bash
# Set up (first run only) and start the dashboard. Extra arguments go to owpp-dash.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
exec .venv/bin/owpp-dash "$@"
