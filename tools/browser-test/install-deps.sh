#!/usr/bin/env bash
# Install what the dashboard's browser test (tests/test_dashboard_browser.py) needs, on
# Debian/Ubuntu: Chromium and its WebDriver, driven headless by selenium (the dev extra).
# Idempotent and non-interactive: does nothing when both are already installed.
# Usage: tools/browser-test/install-deps.sh
set -euo pipefail

packages=(chromium chromium-driver)

missing=()
for pkg in "${packages[@]}"; do
    if ! dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q 'install ok installed'; then
        missing+=("$pkg")
    fi
done
if [ "${#missing[@]}" -eq 0 ]; then
    echo "browser test dependencies already installed: ${packages[*]}"
    exit 0
fi

as_root=()
if [ "$(id -u)" -ne 0 ]; then
    as_root=(sudo)
fi
echo "installing: ${missing[*]}"
"${as_root[@]}" env DEBIAN_FRONTEND=noninteractive apt-get update -q
"${as_root[@]}" env DEBIAN_FRONTEND=noninteractive apt-get install -y -q \
    --no-install-recommends "${missing[@]}"
