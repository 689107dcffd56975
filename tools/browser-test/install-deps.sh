#!/usr/bin/env bash
# Install what the dashboard's browser test (tests/test_dashboard_browser.py) needs, on
# Debian/Ubuntu: Chromium and its WebDriver, driven headless by selenium (the dev extra).
# Idempotent and non-interactive: does nothing when both are already installed.
# Usage: tools/browser-test/install-deps.sh
set -euo pipefail

packages=(chromium chromium-driver)

exec bash "$(dirname "$0")/../apt-install.sh" "browser test dependencies" "${packages[@]}"
