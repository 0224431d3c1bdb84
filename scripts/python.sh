#!/usr/bin/env bash
# The phyllo Python package (crates/phyllo-py): installs it the way users do,
# `pip install ./crates/phyllo-py` (pip builds the abi3 wheel with maturin, in the release
# profile, reusing target/release), into a virtual environment of its own that has pytest and
# the docs' example dependencies, and runs its pytest suite (crates/phyllo-py/tests: every
# function against the `phyllo` command, zero-copy, GIL, Ctrl-C, errors, the docs' examples).
# `--build-only` stops after the install. Location: $PHYLLO_PY_VENV, default target/py-venv.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
venv=${PHYLLO_PY_VENV:-$root/target/py-venv}
if ! [ -x "$venv/bin/python" ] || ! "$venv/bin/python" -c 'import pytest, pandas, matplotlib, tqdm, mypy' 2>/dev/null; then
  python3 -m venv "$venv"
  "$venv/bin/pip" install --quiet --disable-pip-version-check -r "$root/crates/phyllo-py/tests/requirements.txt"
fi
"$venv/bin/pip" install --quiet --disable-pip-version-check --force-reinstall --no-deps "$root/crates/phyllo-py"
if [ "${1:-}" = "--build-only" ]; then
  exit 0
fi
cd "$root/crates/phyllo-py"
"$venv/bin/python" -m pytest -q -p no:cacheprovider tests "$@"
