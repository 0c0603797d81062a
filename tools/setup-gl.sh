#!/usr/bin/env bash
# Installs the Mesa libraries MuJoCo's headless rendering needs (EGL through llvmpipe, and OSMesa)
# on Debian/Ubuntu. Does nothing when they are already present.
set -euo pipefail
have() { ldconfig -p | grep -q "$1"; }
if have libEGL_mesa.so.0 && have libOSMesa.so && have libGL.so.1; then
  exit 0
fi
packages="libegl1 libegl-mesa0 libgl1 libgl1-mesa-dri libosmesa6"
sudo_cmd=""
if [ "$(id -u)" -ne 0 ]; then sudo_cmd="sudo"; fi
$sudo_cmd apt-get update -qq
DEBIAN_FRONTEND=noninteractive $sudo_cmd apt-get install -y -qq $packages >/dev/null
