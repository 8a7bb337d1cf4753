#!/usr/bin/env bash
# The second of the README's two commands (and what .ci/run calls): install what is missing,
# build everything (Release), run the whole test suite, build the embed sample against the
# installed package, and build and test the runtime alone (no VTK, no CGAL).
set -euo pipefail
cd "$(dirname "$0")/.."
jobs=${STAB_JOBS:-2}

scripts/install-deps.sh

echo "== release build and tests"
cmake --preset release >/dev/null
cmake --build --preset release -j"$jobs"
ctest --preset release -j"$jobs"

echo "== install, then build samples/embed against the installed package"
rm -rf build/release-install build/embed
cmake --install build/release --prefix build/release-install >/dev/null
cmake -S samples/embed -B build/embed -G Ninja -DCMAKE_BUILD_TYPE=Release \
  -DCMAKE_PREFIX_PATH="$PWD/build/release-install" >/dev/null
cmake --build build/embed -j"$jobs"
mkdir -p build/embed/run
build/release/tools/stab-prep -q --scene samples/wedges/wedges.scene --output-dir build/embed/run
build/embed/stab_embed build/embed/run/wedge_stack.stab 1000

echo "== samples: stab-run on every scene whose mesh ships (samples/liver-large is generated)"
for scene in samples/wedges/wedges.scene samples/cube/cube.scene samples/cube/cut-cube.scene samples/liver/liver.scene; do
  [[ -f "$scene" ]] || continue
  build/release/tools/stab-run -q --duration 0.2 --scene "$scene" --output-dir "build/samples-run/$(basename "$scene" .scene)"
done

echo "== runtime-only build (VTK and CGAL off) and its tests"
cmake --preset runtime-only >/dev/null
cmake --build --preset runtime-only -j"$jobs"
ctest --preset runtime-only -j"$jobs"
