#!/usr/bin/env bash
# Installs what the vcan test VM needs (Debian packages) and prepares the VM under
# target/vcan-vm/ (tests/vcan/setup-vm.sh). Run as root, or with sudo available; .ci/run calls
# it before `cargo test`. Safe to run again: installed packages and a ready VM are kept.
set -euo pipefail
cd "$(dirname "$0")/.."

packages=(qemu-system-x86 busybox-static xz-utils cpio iproute2 can-utils)
# (qemu-system-x86 brings qemu-system-x86_64; can-utils brings canplayer and candump.)

sudo=()
if [[ $(id -u) -ne 0 ]]; then
    command -v sudo >/dev/null || { echo "vcan-setup: need root or sudo for apt-get" >&2; exit 1; }
    sudo=(sudo)
fi

missing=()
for p in "${packages[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q 'install ok installed' || missing+=("$p")
done
# apt-get update always: setup-vm.sh asks apt-cache for the current kernel package.
echo "== vcan-setup: apt-get update"
"${sudo[@]}" apt-get update -q >/dev/null
if [[ ${#missing[@]} -gt 0 ]]; then
    echo "== vcan-setup: apt-get install ${missing[*]}"
    "${sudo[@]}" env DEBIAN_FRONTEND=noninteractive \
        apt-get install -y -q --no-install-recommends "${missing[@]}" >/dev/null
fi

echo "== vcan-setup: tests/vcan/setup-vm.sh"
bash tests/vcan/setup-vm.sh
