#!/usr/bin/env bash
# Builds and tests phyllo-screen with every hardware driver feature (gphoto2, aravis, v4l2):
# installs the Debian -dev packages they link against when they are missing, lints the
# drivers, and runs the driver tests (which capture from each driver's first camera, or say
# that none is attached and skip it).
set -euo pipefail
cd "$(dirname "$0")/.."
packages=(libgphoto2-dev libaravis-dev libv4l-dev)
missing=()
for p in "${packages[@]}"; do
    dpkg -s "$p" >/dev/null 2>&1 || missing+=("$p")
done
if ((${#missing[@]})); then
    echo "installing ${missing[*]}"
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}"
fi
features=gphoto2,aravis,v4l2
cargo clippy -p phyllo-screen -p phyllo-cli --features phyllo-cli/gphoto2,phyllo-cli/aravis,phyllo-cli/v4l2 --all-targets --locked -- -D warnings
cargo test -p phyllo-screen --features "$features" --locked --lib -- acquire:: --nocapture
