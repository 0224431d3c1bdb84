#!/usr/bin/env bash
# Same-time A/B of two phyllo binaries on one stereo pair: both run `phyllo bench stereo` at
# once, one thread each, pinned to different cores, the cores swapped every round. On a
# machine whose speed drifts within minutes (the 2-vCPU VMs these notes were written on)
# this resolves differences of about 3 %, where sequential runs do not.
#
# Usage: scripts/bench/stereo_ab.sh BIN_A BIN_B [ROUNDS] [MIN:MAX]
#   e.g. scripts/bench/stereo_ab.sh /tmp/phyllo_old target/release/phyllo 10 0:159
# Prints each round's best-of-7 times and the median ratio B/A (< 1: B is faster).
# The pair defaults to Jadeplant-Q; set LEFT and RIGHT for another one.
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
data=${PHYLLO_DATA_DIR:-$root/data}
a=$1
b=$2
rounds=${3:-10}
disp=${4:-0:159}
left=${LEFT:-$data/middlebury2014_Q_Jadeplant/im0.png}
right=${RIGHT:-$data/middlebury2014_Q_Jadeplant/im1.png}
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
run() { # binary core result-file
  RAYON_NUM_THREADS=1 taskset -c "$2" "$1" bench stereo "$left" "$right" \
    --disparities "$disp" --runs 7 > "$3"
}
for i in $(seq "$rounds"); do
  if [ $((i % 2)) = 0 ]; then ca=0 cb=1; else ca=1 cb=0; fi
  run "$a" "$ca" "$out/a.json" &
  run "$b" "$cb" "$out/b.json"
  wait
  python3 - "$out/a.json" "$out/b.json" <<'PY'
import json, sys
a, b = (json.load(open(p))["min_ms"] for p in sys.argv[1:3])
print(f"{a:.2f} {b:.2f}")
PY
done | python3 -c '
import statistics, sys
rows = [tuple(map(float, l.split())) for l in sys.stdin]
for a, b in rows:
    print(f"A {a:7.1f} ms   B {b:7.1f} ms   B/A {b / a:.3f}")
q = [b / a for a, b in rows]
print(f"median B/A {statistics.median(q):.3f} (min {min(q):.3f}, max {max(q):.3f}, {len(q)} rounds)")'
