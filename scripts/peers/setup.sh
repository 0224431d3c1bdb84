#!/usr/bin/env bash
# Creates the Python virtual environment with the peers phyllo is compared against
# (OpenCV, scipy, scikit-image), used by the reference tests and the benchmark scripts, and
# moto, the local S3-compatible server that the screening platform's object-store test runs,
# and schemathesis, which fuzzes the dashboard's API against its OpenAPI document.
# Location: $PHYLLO_PEERS_VENV, default target/peers-venv in the repository.
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
venv=${PHYLLO_PEERS_VENV:-$root/target/peers-venv}
if [ -x "$venv/bin/python" ] && "$venv/bin/python" -c 'import numpy, scipy, cv2, plyfile, skimage, moto.server, boto3, schemathesis' 2>/dev/null; then
  echo "peers: $venv ready"
  exit 0
fi
python3 -m venv "$venv"
"$venv/bin/pip" install --quiet --disable-pip-version-check -r "$root/scripts/peers/requirements.txt"
echo "peers: installed into $venv"
