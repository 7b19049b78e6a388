#!/usr/bin/env bash
# The browser test needs Debian's chromium and chromium-driver (a test tool's own browser
# download does not work here). Installs them once when missing; as root through apt-get.
set -euo pipefail
if [ -x /usr/bin/chromium ] && [ -x /usr/bin/chromedriver ]; then
  exit 0
fi
if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
  echo "browser: installing chromium and chromium-driver (once)" >&2
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium chromium-driver >/dev/null
else
  echo "browser: error: the browser test needs chromium and chromium-driver; install them" \
       "(sudo apt-get install chromium chromium-driver) and run again" >&2
  exit 1
fi
