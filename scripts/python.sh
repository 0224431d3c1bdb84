#!/usr/bin/env bash
# Builds the phyllo Python package (crates/phyllo-py) as a wheel with maturin, installs it
# into a virtual environment of its own with pytest and the docs' example dependencies, and
# runs its pytest suite (crates/phyllo-py/tests). The wheel is built as users get it (the
# release profile, as `pip install ./crates/phyllo-py` builds it); PHYLLO_PY_PROFILE=dev builds
# a faster, slower-running one. (`cargo rustc --profile test`, which maturin would call, builds
# the test harness, so the wheel cannot reuse what `cargo test` built.)
# Location: $PHYLLO_PY_VENV, default target/py-venv in the repository.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
venv=${PHYLLO_PY_VENV:-$root/target/py-venv}
profile=${PHYLLO_PY_PROFILE:-release}
if ! [ -x "$venv/bin/python" ] || ! "$venv/bin/python" -c 'import maturin, pytest, pandas, matplotlib' 2>/dev/null; then
  python3 -m venv "$venv"
  "$venv/bin/pip" install --quiet --disable-pip-version-check -r "$root/crates/phyllo-py/tests/requirements.txt"
fi
wheels="$root/target/wheels"
rm -rf "$wheels"
"$venv/bin/maturin" build --quiet --locked --profile "$profile" \
  -m "$root/crates/phyllo-py/Cargo.toml" -o "$wheels" --interpreter "$venv/bin/python"
"$venv/bin/pip" install --quiet --disable-pip-version-check --force-reinstall --no-deps "$wheels"/phyllo-*.whl
if [ "${1:-}" = "--build-only" ]; then
  exit 0
fi
cd "$root/crates/phyllo-py"
"$venv/bin/python" -m pytest -q -p no:cacheprovider tests "$@"
