#!/usr/bin/env bash
# Install the headless browser that the viewer's browser tests drive: Debian's chromium and
# chromium-driver. playwright (PyPI) drives /usr/bin/chromium; no browser is downloaded.
# Idempotent: does nothing when /usr/bin/chromium exists. Needs root (or sudo) and apt-get.
set -euo pipefail

CHROMIUM=/usr/bin/chromium
# For testing this script only: pretend the browser is missing by pointing the check elsewhere.
CHECK=${URCTL_CHROMIUM_CHECK:-$CHROMIUM}

if [ -x "$CHECK" ]; then
    echo "install_browser: $CHECK present ($("$CHECK" --version 2>/dev/null | head -n1 || echo 'version unknown'))"
    exit 0
fi

if ! command -v apt-get >/dev/null 2>&1; then
    echo "install_browser: apt-get not found; install chromium and chromium-driver with your package manager" >&2
    exit 1
fi

SUDO=()
if [ "$(id -u)" -ne 0 ]; then
    if command -v sudo >/dev/null 2>&1; then
        SUDO=(sudo)
    else
        echo "install_browser: run as root (or install sudo) to apt-get install chromium" >&2
        exit 1
    fi
fi

"${SUDO[@]}" env DEBIAN_FRONTEND=noninteractive apt-get update -q
"${SUDO[@]}" env DEBIAN_FRONTEND=noninteractive apt-get install -y -q chromium chromium-driver

if [ ! -x "$CHROMIUM" ]; then
    echo "install_browser: apt-get finished but $CHROMIUM is missing" >&2
    exit 1
fi
echo "install_browser: installed $("$CHROMIUM" --version 2>/dev/null | head -n1)"
