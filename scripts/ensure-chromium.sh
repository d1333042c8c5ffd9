#!/usr/bin/env bash
# The report test renders report.html in Debian's headless Chromium; install it where it is missing.
set -euo pipefail
if command -v chromium >/dev/null 2>&1; then
  exit 0
fi
if [ "$(id -u)" -ne 0 ]; then
  echo "chromium is missing and this is not root: install Debian's 'chromium' package (sudo apt-get install chromium)" >&2
  exit 2
fi
echo "installing Debian's chromium for the report test ..."
apt-get update -qq
DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null
command -v chromium >/dev/null
