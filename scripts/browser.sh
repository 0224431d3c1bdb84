#!/usr/bin/env bash
# Installs Debian's Chromium and ChromeDriver when they are missing (the dashboard's browser
# tests drive them headless; nothing downloads a browser of its own). Needs apt-get and root;
# elsewhere it says what to install and leaves the decision to the tests, which then fail
# with the same advice.
set -euo pipefail
if [ -x /usr/bin/chromium ] && [ -x /usr/bin/chromedriver ]; then
  echo "browser: $(/usr/bin/chromium --version 2>/dev/null | head -n1) ready"
  exit 0
fi
if command -v apt-get >/dev/null && [ "$(id -u)" = 0 ]; then
  echo "browser: installing chromium and chromium-driver"
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium chromium-driver >/dev/null
  exit 0
fi
echo "browser: /usr/bin/chromium or /usr/bin/chromedriver is missing; install Debian's" >&2
echo "chromium and chromium-driver packages (the dashboard's browser tests need them)" >&2
