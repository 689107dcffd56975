#!/usr/bin/env bash
# Install what the vcan VM runner (vcanvm.py) needs, on Debian/Ubuntu: QEMU (software
# emulation, no recommends), a Debian kernel with the vcan module, static busybox for the
# initramfs, can-utils for the tests. Idempotent and non-interactive: does nothing when
# all packages are already installed. Usage: tools/vcan-vm/install-deps.sh
set -euo pipefail

packages=(qemu-system-x86 linux-image-amd64 busybox-static can-utils)

missing=()
for pkg in "${packages[@]}"; do
    if ! dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q 'install ok installed'; then
        missing+=("$pkg")
    fi
done
if [ "${#missing[@]}" -eq 0 ]; then
    echo "vcan VM dependencies already installed: ${packages[*]}"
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
