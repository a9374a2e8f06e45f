#!/usr/bin/env bash
# System libraries graspaff-sapien needs to *render* on a CPU-only Debian bookworm machine:
# SAPIEN 3.0.3 renders through Vulkan, and only Mesa >= 24.3's lavapipe works with it, so
# mesa-vulkan-drivers and libvulkan1 come from bookworm-backports.  Physics needs none of this.
# Idempotent: does nothing when a recent enough lavapipe is already installed.
set -euo pipefail

want_version="24.3"
have_version="$(dpkg-query -W -f='${Version}' mesa-vulkan-drivers 2>/dev/null || true)"
if [[ -n "$have_version" ]] && dpkg --compare-versions "$have_version" ge "$want_version" \
    && dpkg-query -W -f='${Status}' libvulkan1 2>/dev/null | grep -q "install ok installed"; then
    echo "install-system-deps: mesa-vulkan-drivers $have_version and libvulkan1 already installed"
    exit 0
fi

SUDO=""
if [[ "$(id -u)" != "0" ]]; then
    SUDO="sudo"
fi

codename="$(. /etc/os-release && echo "${VERSION_CODENAME:-bookworm}")"
list="/etc/apt/sources.list.d/backports.list"
# Backports come from the mirror this machine's apt already uses for the main archive.
mirror="$(grep -hsE '^\s*URIs:' /etc/apt/sources.list.d/*.sources | awk '{print $2}' | grep -v -- '-security' | head -n1)"
if [[ -z "$mirror" ]]; then
    mirror="$(grep -hsE '^\s*deb\s' /etc/apt/sources.list | awk '{print $2}' | grep -v -- '-security' | head -n1)"
fi
if [[ -z "$mirror" ]]; then
    echo "install-system-deps: no Debian mirror found in /etc/apt sources" >&2
    exit 1
fi
line="deb ${mirror} ${codename}-backports main"
if ! grep -qsE "^deb .* ${codename}-backports" "$list"; then
    echo "$line" | $SUDO tee "$list" >/dev/null
fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq -t "${codename}-backports" mesa-vulkan-drivers libvulkan1
echo "install-system-deps: installed mesa-vulkan-drivers" \
    "$(dpkg-query -W -f='${Version}' mesa-vulkan-drivers)"
