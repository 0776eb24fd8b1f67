#!/usr/bin/env bash
# Installs what phrenic needs to build and test, from Debian's packages.
set -euo pipefail
packages=(
  build-essential cmake
  libeigen3-dev libyaml-cpp-dev libpugixml-dev nlohmann-json3-dev libcli11-dev
  libgtest-dev libcgal-dev libgmp-dev libmpfr-dev libboost-dev libassimp-dev
  libceres-dev
  libopencv-dev libssl-dev libjs-chart.js libjs-three libnifti2-dev libopenvdb-dev libtbb-dev
  chromium
  clang libclang-rt-14-dev
)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  SUDO=""
  [[ $(id -u) -ne 0 ]] && SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${missing[@]}"
fi
