#!/usr/bin/env bash
# Install Debian packages a test needs, idempotent and non-interactive: does nothing when
# every one is installed already, else apt-get installs the missing ones (no recommends,
# with sudo when not root). Usage: tools/apt-install.sh "WHAT THEY ARE FOR" PACKAGE...
set -euo pipefail
what=$1
shift
missing=()
for pkg in "$@"; do
    if ! dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q 'install ok installed'; then
        missing+=("$pkg")
    fi
done
if [ "${#missing[@]}" -eq 0 ]; then
    echo "$what already installed: $*"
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
