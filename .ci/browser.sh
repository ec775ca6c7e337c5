#!/usr/bin/env bash
# Install Debian's Chromium for the headless-browser tests of the Meshcat viewer
# (tests/test_viz.py, timescale.show.viz.screenshot). Idempotent and quiet: does nothing when
# /usr/bin/chromium exists; prints apt's log only if the install fails.
# Usage: bash .ci/browser.sh   (as root, or with sudo)
set -euo pipefail

if [ -x /usr/bin/chromium ]; then
    exit 0
fi

SUDO=""
if [ "$(id -u)" -ne 0 ]; then
    SUDO="sudo"
fi

log="$(mktemp)"
trap 'rm -f "$log"' EXIT
export DEBIAN_FRONTEND=noninteractive
if ! { $SUDO apt-get update -qq && \
       $SUDO apt-get install -y -qq --no-install-recommends chromium fonts-dejavu-core; } \
       >"$log" 2>&1; then
    echo "browser.sh: installing chromium failed:" >&2
    cat "$log" >&2
    exit 1
fi

if [ ! -x /usr/bin/chromium ]; then
    echo "browser.sh: chromium did not install to /usr/bin/chromium" >&2
    exit 1
fi
