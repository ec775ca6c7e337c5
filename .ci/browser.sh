#!/usr/bin/env bash
# Install Debian's headless-capable Chromium for the Meshcat browser test (tests/test_viz.py).
# Idempotent and quiet: does nothing when /usr/bin/chromium already exists.
# Usage: bash .ci/browser.sh   (as root, or with sudo available)
set -euo pipefail

if [ -x /usr/bin/chromium ]; then
    exit 0
fi

SUDO=""
if [ "$(id -u)" -ne 0 ]; then
    SUDO="sudo"
fi

export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq >/dev/null
$SUDO apt-get install -y -qq --no-install-recommends chromium >/dev/null

if [ ! -x /usr/bin/chromium ]; then
    echo "browser.sh: chromium did not install to /usr/bin/chromium" >&2
    exit 1
fi
