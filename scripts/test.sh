#!/usr/bin/env bash
# Set up (first run only) and run the whole test suite, browser tests included.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh --test
.venv/bin/ruff check owpp_model owpp_dash tests benchmarks
exec .venv/bin/python -m pytest -q --durations=30 "$@"
