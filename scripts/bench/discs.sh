#!/usr/bin/env bash
# Leaf discs: `phyllo bench discs` on phyllo-synth's disc-pair (one GROWSCREEN 3D acquisition
# at the seed's 1280×960, f = 3500 px, three discs at 112 mm, 20 mm stage) with the seed's
# default profile, 2 threads. Prints the median time per pair, discs per second, and each
# disc's A3D against its true area. No peer runs this pipeline; the seed's own system needed
# 11.8 s per disc.
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
runs=${RUNS:-5}
cd "$root"
cargo build --release -q -p phyllo-cli
out=target/bench/discs
rm -rf "$out"
target/release/phyllo synth --preset disc-pair -o "$out" > /dev/null
RAYON_NUM_THREADS=${RAYON_NUM_THREADS:-2} target/release/phyllo bench discs "$out/first.png" "$out/second.png" --runs "$runs"
printf "plate,well,treatment,genotype,leaf,position\nP,A1,bench,,,\n" > "$out/layout.csv"
printf "capture,time_h,plate,well,first,second\nc0,0,P,A1,first.png,second.png\n" > "$out/captures.csv"
target/release/phyllo discs "$out/captures.csv" --layout "$out/layout.csv" -o "$out/run" > /dev/null
echo "A3D (mm², by disc, top to bottom) vs true area:"
cut -d, -f9 "$out/run/observations.csv" | tail -n +2
grep disc_ "$out/objects.csv" | cut -d, -f2,4 | sort -t, -k1,1r
