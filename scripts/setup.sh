#!/usr/bin/env bash
# Installs what precast needs at run and test time on Debian/Ubuntu, if it is
# missing: the Vulkan loader, Mesa's lavapipe (a CPU Vulkan driver, used when
# there is no GPU), the Khronos validation layer (the tests count its errors),
# a C++ compiler and cmake (the glslang crate builds its C++, and the
# CharLS JPEG-LS codec its C++ through cmake, once per clean build),
# and for the viewer the X11 client libraries winit loads at run time plus
# Xvfb (a virtual X server: the viewer's tests open their window on it),
# and for the Python package (python/) a python3 with venv and pip.
# Idempotent and quiet when everything is present. Rust itself (cargo 1.85+)
# must already be installed.
set -euo pipefail
need=()
for pkg in libvulkan1 mesa-vulkan-drivers vulkan-validationlayers g++ cmake \
    xvfb libx11-6 libx11-xcb1 libxcursor1 libxrandr2 libxi6 libxkbcommon0 libxkbcommon-x11-0; do
    dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed" || need+=("$pkg")
done
python3 -c 'import venv, ensurepip' >/dev/null 2>&1 || need+=(python3 python3-venv python3-pip)
if [ ${#need[@]} -gt 0 ]; then
    echo "precast setup: installing ${need[*]}" >&2
    sudo=""
    [ "$(id -u)" -ne 0 ] && sudo="sudo"
    $sudo apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${need[@]}" >&2
fi
if ! command -v cargo >/dev/null 2>&1; then
    [ -f "$HOME/.cargo/env" ] && . "$HOME/.cargo/env"
fi
command -v cargo >/dev/null 2>&1 || { echo "precast setup: cargo not found; install Rust (https://rustup.rs) first" >&2; exit 1; }
