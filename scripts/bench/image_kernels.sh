#!/usr/bin/env bash
# Runs phyllo-image's criterion benchmarks and the OpenCV/scipy peers on the same input, one
# after the other on this machine, and prints each kernel's time as a ratio to each peer
# (ratio < 1: phyllo is faster). Needs the peers' venv (scripts/peers/setup.sh).
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
data=${PHYLLO_DATA_DIR:-$root/data}
py=${PHYLLO_PEER_PYTHON:-$root/target/peers-venv/bin/python}
cd "$root"
cargo bench -p phyllo-image --bench kernels -- --noplot "$@" >&2
"$py" scripts/bench/image_peers.py "$data" > target/image_peers.json
"$py" - "$root/target/criterion/image" target/image_peers.json <<'PY'
import json, os, sys
crit, peers = sys.argv[1], json.load(open(sys.argv[2]))
print(f"{'kernel':24} {'phyllo ms':>10} {'peer':>8} {'peer ms':>10} {'ratio':>7}")
for kernel, by_peer in peers.items():
    est = os.path.join(crit, kernel, "new", "estimates.json")
    if not os.path.exists(est):
        continue
    ours = json.load(open(est))["median"]["point_estimate"] / 1e9
    for peer, t in by_peer.items():
        print(f"{kernel:24} {ours*1e3:10.2f} {peer:>8} {t*1e3:10.2f} {ours/t:7.2f}")
PY
