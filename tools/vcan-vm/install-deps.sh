#!/usr/bin/env bash
# Install what the vcan VM runner (vcanvm.py) needs, on Debian/Ubuntu: QEMU (software
# emulation, no recommends), a Debian kernel with the vcan module, static busybox for the
# initramfs, can-utils for the tests. Idempotent and non-interactive: does nothing when
# all packages are already installed. Usage: tools/vcan-vm/install-deps.sh
set -euo pipefail

packages=(qemu-system-x86 linux-image-amd64 busybox-static can-utils)

exec bash "$(dirname "$0")/../apt-install.sh" "vcan VM dependencies" "${packages[@]}"
