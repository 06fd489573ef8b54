#!/usr/bin/env bash
# README command 2: set up, then run the test suite (small resolutions, a few minutes).
set -euo pipefail
cd "$(dirname "$0")/.."
MIMIKA_TEST_BROWSER=1 MIMIKA_TEST_TORCH=1 bash scripts/setup.sh
exec .venv/bin/python -m pytest -q "$@"
