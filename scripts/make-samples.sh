#!/usr/bin/env bash
# Generates the sample meshes that are too large to check in, into build/samples/ (idempotent:
# a mesh newer than both stab-mesh and the image is left alone; delete it to remake it).
#   build/samples/liver-large/liver-large.msh   ~1e5 tets, sliver removal off (samples/liver-large)
# The image is the segmented liver of CGAL's data (Debian 12: libcgal-demo, which
# scripts/install-deps.sh installs). STAB_BUILD_DIR picks the build (default build/release).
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

image=$out/data/images/liver.inr.gz
if [[ ! -f "$image" ]]; then
  [[ -f "$data" ]] || { echo "make-samples: $data is missing (apt-get install libcgal-demo)" >&2; exit 1; }
  mkdir -p "$out"
  tar xzf "$data" -C "$out" data/images/liver.inr.gz
fi

# make_mesh <output> <stab-mesh arguments...>: run stab-mesh unless the output is up to date.
make_mesh() {
  local target=$1
  shift
  if [[ -f "$target" && "$target" -nt "$mesh" && "$target" -nt "$image" ]]; then
    echo "make-samples: $target is up to date"
    return
  fi
  mkdir -p "$(dirname "$target")"
  "$mesh" "$@" "$target"
}

# Keep these arguments in step with samples/liver-large/README.md and its scene's comment.
make_mesh $out/liver-large/liver-large.msh image "$image" --cell-size 0.0047 --slivers off --seed 0
