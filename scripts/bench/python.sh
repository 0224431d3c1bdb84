#!/usr/bin/env bash
# The Python package's overhead: `phyllo.disparity` from Python against `phyllo bench stereo`
# (the Rust benchmark: the same matcher on images already loaded) on Middlebury 2014
# Jadeplant-Q (659 × 497, disparities 0:160), run in turns on this machine with the same
# threads (THREADS, default 2), ROUNDS rounds of RUNS timed runs each. Prints both medians and
# the overhead in percent (issue: under 5 %). Builds the release CLI and the release wheel.
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
data=${PHYLLO_DATA_DIR:-$root/data}/middlebury2014_Q_Jadeplant
threads=${THREADS:-2}
runs=${RUNS:-9}
rounds=${ROUNDS:-5}
cd "$root"
cargo build --release -q -p phyllo-cli
bash scripts/python.sh --build-only
py="$root/target/py-venv/bin/python"
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
for round in $(seq "$rounds"); do
  RAYON_NUM_THREADS=$threads target/release/phyllo bench stereo "$data/im0.png" "$data/im1.png" \
    --disparities 0:160 --runs "$runs" --json >> "$out/rust.jsonl"
  RAYON_NUM_THREADS=$threads "$py" scripts/bench/python_disparity.py "$data" "$runs" >> "$out/py.jsonl"
done
"$py" - "$out/rust.jsonl" "$out/py.jsonl" "$threads" <<'PY'
import json, statistics, sys
rust = [json.loads(l) for l in open(sys.argv[1])]
py = [json.loads(l) for l in open(sys.argv[2])]
r = statistics.median(x["median_ms"] for x in rust)
p = statistics.median(x["median_ms"] for x in py)
print(json.dumps({"pair": "Jadeplant-Q", "threads": int(sys.argv[3]), "rounds": len(rust),
                  "rust_median_ms": round(r, 2), "python_median_ms": round(p, 2),
                  "overhead_percent": round(100 * (p / r - 1), 2),
                  "rust_rounds_ms": [round(x["median_ms"], 2) for x in rust],
                  "python_rounds_ms": [round(x["median_ms"], 2) for x in py]}))
PY
