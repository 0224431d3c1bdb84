#!/usr/bin/env bash
# Chessboard detection + calibration: `phyllo calibrate` against OpenCV
# (scripts/peers/calib_peers.py) on the same images, alternating runs on this machine.
# Prints the median seconds of each and the ratio (< 1: phyllo is faster), per image set.
# Needs the peers' venv (scripts/peers/setup.sh) and a release build (built here).
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
data=${PHYLLO_DATA_DIR:-$root/data}
py=${PHYLLO_PEER_PYTHON:-$root/target/peers-venv/bin/python}
runs=${RUNS:-5}
cd "$root"
cargo build --release -q -p phyllo-cli
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
bench() { # name board left-glob [right-glob]
  local name=$1 board=$2 left=$3 right=${4:-}
  for _ in $(seq "$runs"); do
    if [ -n "$right" ]; then
      target/release/phyllo calibrate --json --board "$board" --square-mm 1 --left "$left" --right "$right" -o "$out/rig.toml" >> "$out/$name.phyllo"
      "$py" scripts/peers/calib_peers.py --board "$board" --left "$left" --right "$right" >> "$out/$name.opencv"
    else
      target/release/phyllo calibrate --json --board "$board" --square-mm 1 --left "$left" -o "$out/rig.toml" >> "$out/$name.phyllo"
      "$py" scripts/peers/calib_peers.py --board "$board" --left "$left" >> "$out/$name.opencv"
    fi
  done
  "$py" - "$name" "$out/$name.phyllo" "$out/$name.opencv" <<'PY'
import json, statistics, sys
name, ours, peer = sys.argv[1], sys.argv[2], sys.argv[3]
o = [json.loads(l) for l in open(ours)]
p = [json.loads(l) for l in open(peer)]
t_o = statistics.median(r["detect_s"] + r["calibrate_s"] for r in o)
t_p = statistics.median(r["detect_s"] + r["calibrate_s"] + r.get("stereo_s", 0.0) for r in p)
found_o = sum(1 for im in o[0]["left_images"] + o[0]["right_images"] if im["not_found"] is None)
found_p = p[0]["detected_left"] + p[0].get("detected_right", 0)
rms_o = o[0]["stereo"]["rms_px"] if o[0]["stereo"] else o[0]["left"]["rms_px"]
rms_p = p[0].get("stereo_rms", p[0]["rms_left"])
print(f"{name:22} phyllo {t_o:.3f} s  opencv {t_p:.3f} s  ratio {t_o / t_p:.2f}  "
      f"boards {found_o} vs {found_p}  RMS {rms_o:.3f} vs {rms_p:.3f} px")
PY
}
bench opencv-9x6-stereo 9x6 "$data/opencv_stereo_chessboard_9x6/left*.jpg" "$data/opencv_stereo_chessboard_9x6/right*.jpg"
bench plantcv-19x13 19x13 "$data/plantcv_checkerboard_19x13_fisheye/checkerboard*.png"
