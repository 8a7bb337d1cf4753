#!/usr/bin/env bash
# SPDX-License-Identifier: MIT
# Generates the sample meshes that are too large to check in, into build/samples/ (idempotent:
# a mesh newer than both stab-mesh and its input is left alone; delete it to remake it).
#   build/samples/liver-large/liver-large.msh   ~1e5 tets, sliver removal off (samples/liver-large)
#   build/samples/armadillo/armadillo.msh       12 089 tets, sliver removal off (samples/armadillo)
#   build/samples/camel/camel.msh               10 495 tets, sliver removal off (samples/camel)
# The inputs are the segmented liver image and two closed surfaces of CGAL's data (Debian 12:
# libcgal-demo, which scripts/install-deps.sh installs). STAB_BUILD_DIR picks the build (default
# build/release). Arguments name the samples to make (default: all): scripts/make-samples.sh camel
set -euo pipefail
cd "$(dirname "$0")/.."
jobs=${STAB_JOBS:-2}
build=${STAB_BUILD_DIR:-build/release}
out=build/samples
data=/usr/share/doc/libcgal-demo/data.tar.gz

scripts/install-deps.sh
if [[ ! -x "$build/tools/stab-mesh" ]]; then
  if [[ "$build" == build/release ]]; then
    cmake --preset release >/dev/null
    cmake --build --preset release -j"$jobs" --target stab-mesh
  else
    echo "make-samples: $build/tools/stab-mesh is missing; build the stab-mesh target there first" >&2
    exit 1
  fi
fi
mesh="$build/tools/stab-mesh"

# extract <path inside the archive>: into build/samples/ unless it is there.
extract() {
  if [[ ! -f "$out/$1" ]]; then
    [[ -f "$data" ]] || { echo "make-samples: $data is missing (apt-get install libcgal-demo)" >&2; exit 1; }
    mkdir -p "$out"
    tar xzf "$data" -C "$out" "$1"
  fi
}

# make_mesh <output> <kind> <input> <stab-mesh arguments...>: run stab-mesh unless the output is
# up to date.
make_mesh() {
  local target=$1
  if [[ -f "$target" && "$target" -nt "$mesh" && "$target" -nt "$3" ]]; then
    echo "make-samples: $target is up to date"
    return
  fi
  mkdir -p "$(dirname "$target")"
  shift
  "$mesh" "$@" "$target"
}

wanted=("${@:-liver-large armadillo camel}")
read -r -a wanted <<<"${wanted[*]}"
for w in "${wanted[@]}"; do
  case $w in
    liver-large|armadillo|camel) ;;
    *) echo "make-samples: unknown sample '$w' (known: liver-large, armadillo, camel)" >&2; exit 2 ;;
  esac
done
want() { [[ " ${wanted[*]} " == *" $1 "* ]]; }

# Keep these arguments in step with each sample's README.md and its scene's comment.
if want liver-large; then
  extract data/images/liver.inr.gz
  make_mesh $out/liver-large/liver-large.msh image $out/data/images/liver.inr.gz --cell-size 0.0047 --slivers off --seed 0
fi
if want armadillo; then
  extract data/meshes/armadillo.off
  make_mesh $out/armadillo/armadillo.msh surface $out/data/meshes/armadillo.off --scale 0.001 --cell-size 0.005 --slivers off --seed 0
fi
if want camel; then
  extract data/meshes/camel.off
  make_mesh $out/camel/camel.msh surface $out/data/meshes/camel.off --scale 0.2 --cell-size 0.006 --slivers off --seed 0
fi
