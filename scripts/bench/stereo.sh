#!/usr/bin/env bash
# Stereo matching: `phyllo bench stereo` (C2, 17x7, LR check) against OpenCV StereoBM and
# StereoSGBM (scripts/peers/stereo_peers.py) on the same pairs, one after the other on this
# machine, with the same number of threads (THREADS, default 2). Prints each median and the
# ratio to StereoBM (< 1: phyllo is faster), then the accuracy of both on the pairs with
# ground truth, and phyllo's peak memory on an 8-megapixel pair with 256 disparities.
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
data=${PHYLLO_DATA_DIR:-$root/data}
py=${PHYLLO_PEER_PYTHON:-$root/target/peers-venv/bin/python}
threads=${THREADS:-2}
runs=${RUNS:-7}
cd "$root"
cargo build --release -q -p phyllo-cli
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
speed() { # name left right min max
  local name=$1 l=$2 r=$3 lo=$4 hi=$5
  RAYON_NUM_THREADS=$threads target/release/phyllo bench stereo "$l" "$r" --disparities "$lo:$hi" --runs "$runs" > "$out/p.json"
  "$py" scripts/peers/stereo_peers.py "$l" "$r" --min-disp "$lo" --num-disp $((hi - lo + 1)) --runs "$runs" --threads "$threads" > "$out/o.json"
  "$py" - "$name" "$out/p.json" "$out/o.json" <<'PY'
import json, sys
name, p, o = sys.argv[1], json.load(open(sys.argv[2])), [json.loads(l) for l in open(sys.argv[3])]
bm = next(r for r in o if r["peer"] == "opencv-stereobm")
sgbm = next(r for r in o if r["peer"] == "opencv-stereosgbm")
print(f"{name:18} {p['width']}x{p['height']} D={p['num_disp']:3}  phyllo {p['median_ms']:8.1f} ms  "
      f"StereoBM {bm['median_ms']:7.1f} ms  ratio {p['median_ms'] / bm['median_ms']:5.2f}  "
      f"(SGBM {sgbm['median_ms']:.1f} ms)  threads {p['threads']}/{bm['threads']}")
PY
}
speed jadeplant-Q "$data/middlebury2014_Q_Jadeplant/im0.png" "$data/middlebury2014_Q_Jadeplant/im1.png" 0 159
speed aloe-full "$data/middlebury2006_full_Aloe_opencv/aloeL.jpg" "$data/middlebury2006_full_Aloe_opencv/aloeR.jpg" 0 255

accuracy() { # name left right max gt scale
  local name=$1 l=$2 r=$3 hi=$4 gt=$5 scale=$6
  target/release/phyllo disparity "$l" "$r" --disparities "0:$hi" --rectified -o "$out/d.pfm" > /dev/null
  "$py" scripts/peers/stereo_score.py scripts/peers "$out/d.pfm" "$gt" "$scale" > "$out/s.json"
  "$py" scripts/peers/stereo_peers.py "$l" "$r" --num-disp $((hi + 1)) --gt "$gt" --gt-scale "$scale" --runs 1 > "$out/o.json"
  "$py" - "$name" "$out/s.json" "$out/o.json" <<'PY'
import json, sys
name, s, o = sys.argv[1], json.load(open(sys.argv[2])), [json.loads(l) for l in open(sys.argv[3])]
bm = next(r for r in o if r["peer"] == "opencv-stereobm")
print(f"{name:18} bad-2 {s['bad2']:.3f} (valid {s['bad2_valid']:.3f}, density {s['density']:.2f})   "
      f"StereoBM bad-2 {bm['bad2']:.3f} (valid {bm['bad2_valid']:.3f}, density {bm['density']:.2f})")
PY
}
m=$data/middlebury2001_2003_Tsukuba_Teddy_Cones
accuracy jadeplant-Q "$data/middlebury2014_Q_Jadeplant/im0.png" "$data/middlebury2014_Q_Jadeplant/im1.png" 159 "$data/middlebury2014_Q_Jadeplant/disp0GT.pfm" 1
a=$data/middlebury2006_third_Aloe_Flowerpots/Aloe
accuracy aloe-third "$a/view1.png" "$a/view5.png" 95 "$a/disp1.png" 3
f=$data/middlebury2006_third_Aloe_Flowerpots/Flowerpots
[ -d "$f" ] && accuracy flowerpots-third "$f/view1.png" "$f/view5.png" 95 "$f/disp1.png" 3
accuracy tsukuba "$m/Tsukuba/imL.png" "$m/Tsukuba/imR.png" 15 "$m/Tsukuba/truedisp.pgm" 16
accuracy teddy "$m/Teddy/imL.png" "$m/Teddy/imR.png" 63 "$m/Teddy/disp2.png" 4
accuracy cones "$m/Cones/imL.png" "$m/Cones/imR.png" 63 "$m/Cones/disp2.png" 4

# Peak memory: an 8-megapixel pair (3456x2304, the seed's DSLR) with 256 disparities.
"$py" - "$out" <<'PY'
import sys, numpy as np, cv2
rng = np.random.default_rng(1)
tex = cv2.GaussianBlur(rng.integers(0, 256, (2304, 3456 + 64)).astype(np.float32), (0, 0), 1.5)
tex = cv2.normalize(tex, None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8)
cv2.imwrite(f"{sys.argv[1]}/l8.png", tex[:, 40:40 + 3456]); cv2.imwrite(f"{sys.argv[1]}/r8.png", tex[:, 0:3456])
PY
RAYON_NUM_THREADS=$threads /usr/bin/time -v target/release/phyllo bench stereo "$out/l8.png" "$out/r8.png" --disparities 0:255 --runs 1 2> "$out/time.txt" > "$out/p8.json"
kb=$(sed -n 's/.*Maximum resident set size (kbytes): //p' "$out/time.txt")
echo "8-megapixel pair, 256 disparities: $(sed -n 's/.*"median_ms":\([0-9.]*\).*/\1/p' "$out/p8.json") ms, peak RSS $((kb / 1024)) MiB"
