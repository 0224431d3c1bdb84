#!/usr/bin/env bash
# The test command of README.md: installs the peers the reference tests compare against
# (a Python venv with numpy, scipy, OpenCV; once) and runs every test of the workspace.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/peers/setup.sh
cargo test --workspace --locked "$@"
