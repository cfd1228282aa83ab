#!/usr/bin/env bash
# Create .venv (if needed) and install owpp-dash into it.
#   bash scripts/setup.sh          # runtime only
#   bash scripts/setup.sh --test   # plus the test tools and Debian's chromium
# A stamp in .venv keyed on pyproject.toml skips the pip step when nothing changed.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
mode=${1:-runtime}
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
stamp=".venv/.owpp-setup-$(sha1sum pyproject.toml | cut -c1-12)-${mode#--}"
if [ ! -f "$stamp" ]; then
  # The pinned CPU build of torch first: an unpinned torch would pull a CUDA build.
  .venv/bin/python -c "import torch" 2>/dev/null || .venv/bin/pip install -q torch==2.13.0
  if [ "$mode" = "--test" ]; then
    .venv/bin/pip install -q -e '.[test]'
  else
    .venv/bin/pip install -q -e .
  fi
  touch "$stamp"
fi
if [ "$mode" = "--test" ] && [ ! -x /usr/bin/chromium ]; then
  if [ "$(id -u)" = 0 ]; then
    apt-get update -qq && apt-get install -y -qq chromium >/dev/null
  else
    echo "setup: /usr/bin/chromium is missing; install Debian's chromium (apt-get install chromium)" >&2
    exit 1
  fi
fi
