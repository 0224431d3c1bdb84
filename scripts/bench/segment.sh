#!/usr/bin/env bash
# Felzenszwalb segmentation: `phyllo bench segment` against scikit-image's felzenszwalb on the
# same images and parameters (the seed's σ = 0.5, k = 100, min size = 100), one after the
# other. Prints segment counts, medians and the ratio (< 1: phyllo is faster).
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
data=${PHYLLO_DATA_DIR:-$root/data}
py=${PHYLLO_PEER_PYTHON:-$root/target/peers-venv/bin/python}
runs=${RUNS:-5}
cd "$root"
cargo build --release -q -p phyllo-cli
for img in "$data/middlebury2014_Q_Jadeplant/im0.png" "$data/plantcv_testdata_plants/setaria_small_plant_rgb.png" \
           "$data/middlebury2001_2003_Tsukuba_Teddy_Cones/Tsukuba/imL.png"; do
  p=$(target/release/phyllo bench segment "$img" --runs "$runs")
  o=$("$py" scripts/peers/felzenszwalb_reference.py "$img" 100 0.5 100 "$runs")
  "$py" - "$img" "$p" "$o" <<'PY'
import json, os, sys
name, p, o = os.path.basename(sys.argv[1]), json.loads(sys.argv[2]), json.loads(sys.argv[3])
print(f"{name:28} {p['width']}x{p['height']}  segments {p['segments']} vs {o['count']}  "
      f"phyllo {p['median_ms']:7.1f} ms  scikit-image {o['median_ms']:7.1f} ms  ratio {p['median_ms'] / o['median_ms']:.2f}")
PY
done
