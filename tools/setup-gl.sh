#!/usr/bin/env bash
# Installs on Debian/Ubuntu what MuJoCo's rendering needs: the Mesa libraries for headless EGL
# (llvmpipe) and OSMesa, and for the viewer's test a virtual X display (xvfb, xauth) with
# ImageMagick's `import` to take its screenshot; with --browser also Debian's chromium, which the
# index.html tests drive headless. Does nothing when they are already present.
set -euo pipefail
have() { ldconfig -p | grep -q "$1"; }
packages=""
if ! (have libEGL_mesa.so.0 && have libOSMesa.so && have libGL.so.1 \
  && command -v Xvfb >/dev/null && command -v xauth >/dev/null && command -v import >/dev/null); then
  packages="libegl1 libegl-mesa0 libgl1 libgl1-mesa-dri libosmesa6 xvfb xauth imagemagick"
fi
if [ "${1:-}" = "--browser" ] && ! command -v chromium >/dev/null; then
  packages="$packages chromium"
fi
if [ -z "$packages" ]; then
  exit 0
fi
sudo_cmd=""
if [ "$(id -u)" -ne 0 ]; then sudo_cmd="sudo"; fi
$sudo_cmd apt-get update -qq
DEBIAN_FRONTEND=noninteractive $sudo_cmd apt-get install -y -qq $packages >/dev/null
