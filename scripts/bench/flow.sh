#!/usr/bin/env bash
# Small-baseline flow: `phyllo bench flow` (5 and 3 frames) against OpenCV's Farnebäck flow
# (central frame to the next) on phyllo-synth's small-baseline scene with a 0.2 mm step
# (u_x 0.45–0.9 px/frame), one after the other in the same run. Prints time, pixel-frames per
# second, the time ratio (< 1: phyllo is faster) and the depth error of both side by side.
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
py=${PHYLLO_PEER_PYTHON:-$root/target/peers-venv/bin/python}
runs=${RUNS:-5}
cd "$root"
cargo build --release -q -p phyllo-cli
out=target/bench/flow
rm -rf "$out"
target/release/phyllo synth --preset small-baseline --step-mm 0.2 -o "$out" > /dev/null
f=("$out"/frame_00{0,1,2,3,4}.png)
for set in 5 3; do
  if [ "$set" = 5 ]; then frames=("${f[@]}"); else frames=("${f[@]:1:3}"); fi
  p=$(target/release/phyllo bench flow "${frames[@]}" --runs "$runs")
  target/release/phyllo flow-depth "${frames[@]}" --step-mm 0.2 --focal-px 900 -o "$out/depth$set.pfm" > /dev/null
  o=$("$py" scripts/peers/farneback_flow.py "$runs" 0.2 900 "$out/frame_002_depth.pfm" "${frames[@]}" --phyllo "$out/depth$set.pfm")
  "$py" - "$set" "$p" "$o" <<'PY'
import json, sys
n, p, o = sys.argv[1], json.loads(sys.argv[2]), json.loads(sys.argv[3])
pe, oe = o["phyllo_depth_error"], o["depth_error"]
print(f"{n} frames {p['width']}x{p['height']}: phyllo {p['median_ms']:.1f} ms "
      f"({p['pixel_frames_per_s'] / 1e6:.1f} M pixel-frames/s, {p['threads']} threads), "
      f"Farneback {o['median_ms']:.1f} ms ({o['threads']} threads), ratio {p['median_ms'] / o['median_ms']:.2f}")
print(f"   depth error, median signed / median abs / within 1 %: phyllo {pe['median_signed_pct']:.3f} % / "
      f"{pe['median_abs_pct']:.3f} % / {pe['share_within_1pct']:.2f} over {pe['pixels']} valid px; "
      f"Farneback {oe['median_signed_pct']:.3f} % / {oe['median_abs_pct']:.3f} % / {oe['share_within_1pct']:.2f} over {oe['pixels']} px")
PY
done
