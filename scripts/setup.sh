#!/usr/bin/env bash
# Installs what the test suite needs beyond Rust, on a Debian-like machine:
# Mesa's software Vulkan driver and the X11 libraries for the GUI's headless
# tests (and Xvfb for its screenshots), Node.js and the Khronos glTF
# validator, Python's OpenEXR, numpy and pygltflib. Idempotent: what is there
# is not installed again. Where it cannot install (not root and no sudo), it
# says exactly what to install and exits non-zero.
set -euo pipefail
cd "$(dirname "$0")/.."

gui_packages="mesa-vulkan-drivers libvulkan1 libgl1-mesa-dri libegl1 libgl1 libx11-xcb1 libxcursor1 libxi6 libxrandr2 libxkbcommon-x11-0 libfontconfig1 xvfb xauth imagemagick"
need_apt=""
if ! ls /usr/share/vulkan/icd.d/lvp_icd.*.json >/dev/null 2>&1 || ! command -v xvfb-run >/dev/null; then
  need_apt="$gui_packages"
fi
if ! command -v node >/dev/null || ! command -v npm >/dev/null; then
  need_apt="$need_apt nodejs npm"
fi
if [ -n "$need_apt" ]; then
  if [ "$(id -u)" = 0 ]; then
    as_root=""
  elif command -v sudo >/dev/null; then
    as_root="sudo"
  else
    echo "scripts/setup.sh: not root and no sudo; install these Debian packages, then run it again:" >&2
    echo "  apt-get install --no-install-recommends $need_apt" >&2
    exit 1
  fi
  $as_root apt-get update -q
  # shellcheck disable=SC2086
  $as_root apt-get install -y -q --no-install-recommends $need_apt
fi

# The Khronos glTF validator, three.js and three-vrm (pinned by
# tools/gltf-validator/package-lock.json).
if [ ! -d tools/gltf-validator/node_modules/gltf-validator ] \
  || [ ! -d tools/gltf-validator/node_modules/@pixiv/three-vrm ]; then
  npm ci --prefix tools/gltf-validator --no-audit --no-fund
fi

# Python's OpenEXR bindings (a second, independent reader of the maps files) and pygltflib.
if ! python3 -c "import OpenEXR, numpy, pygltflib" 2>/dev/null; then
  python3 -m pip install --quiet --disable-pip-version-check OpenEXR numpy pygltflib
fi
