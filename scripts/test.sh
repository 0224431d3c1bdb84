#!/usr/bin/env bash
# The test command of README.md: installs the peers the reference tests compare against
# (a Python venv with numpy, scipy, OpenCV; once) and BrAPI.js (npm; the dashboard test's
# BrAPI client), starts PostgreSQL when it is down (the screening platform's tests use it),
# installs Debian's Chromium and ChromeDriver when missing (the dashboard's browser tests),
# runs every test of the workspace, then installs the Python package into its own venv and runs
# its pytest suite against the `phyllo` command those tests built (scripts/python.sh).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/peers/setup.sh
bash scripts/peers/brapi-client.sh
bash scripts/services.sh
bash scripts/browser.sh
cargo test --workspace --locked "$@"
bash scripts/python.sh
