#!/usr/bin/env bash
# Installs BrAPI.js (@solgenomics/brapijs, the Breeding API's JavaScript client, from npm)
# into target/brapi-client: the dashboard test reads a campaign's observations through it, as
# a breeding database's client would. Needs Node.js and npm.
# Location: $PHYLLO_BRAPI_CLIENT, default target/brapi-client in the repository.
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
dir=${PHYLLO_BRAPI_CLIENT:-$root/target/brapi-client}
version=2.0.3
if [ -f "$dir/node_modules/@solgenomics/brapijs/package.json" ] &&
  grep -q "\"version\": \"$version\"" "$dir/node_modules/@solgenomics/brapijs/package.json"; then
  echo "brapi-client: $dir ready"
  exit 0
fi
if ! command -v node >/dev/null || ! command -v npm >/dev/null; then
  echo "brapi-client: node and npm are needed (Debian: apt-get install nodejs npm)" >&2
  exit 1
fi
mkdir -p "$dir"
npm install --silent --no-audit --no-fund --prefix "$dir" "@solgenomics/brapijs@$version"
echo "brapi-client: installed BrAPI.js $version into $dir"
