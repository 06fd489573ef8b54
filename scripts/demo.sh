#!/usr/bin/env bash
# README command 1: set up, then render the happiness job into outputs/happiness/.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
exec .venv/bin/run-pipeline configs/happiness.yaml "$@"
