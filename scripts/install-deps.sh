#!/usr/bin/env bash
# SPDX-License-Identifier: MIT
# Installs the Debian 12 packages that stab's build, tests and tools need. Idempotent and
# non-interactive: packages already present are left alone, and apt runs only when one is missing.
# Never installs `paraview` (on Debian 12 it removes libvtk9-dev).
set -euo pipefail

packages=(
  build-essential cmake ninja-build pkg-config git
  libeigen3-dev libsuitesparse-dev libopenblas-dev
  libcgal-dev libcgal-demo libvtk9-dev libboost-program-options-dev
  libgtest-dev libgmock-dev libbenchmark-dev libtbb-dev libspectra-dev libxxhash-dev
  nlohmann-json3-dev libfmt-dev
  pybind11-dev python3-dev python3-numpy python3-pytest
  clang-format
)
if [[ "${STAB_DEPS_EXTRA:-}" != "" ]]; then
  read -r -a extra <<<"${STAB_DEPS_EXTRA}"
  packages+=("${extra[@]}")
fi

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done
if ((${#missing[@]} == 0)); then
  echo "install-deps: all ${#packages[@]} packages present"
  exit 0
fi

sudo=""
if [[ $(id -u) -ne 0 ]]; then sudo="sudo"; fi
echo "install-deps: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
$sudo apt-get update -qq
$sudo apt-get install -y -qq --no-install-recommends "${missing[@]}"
