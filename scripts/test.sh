#!/usr/bin/env bash
# SPDX-License-Identifier: MIT
# The second of the README's two commands (and what .ci/run calls): install what is missing,
# build everything (Release), run the whole test suite, build the embed sample against the
# installed package, build and test the runtime alone (no VTK, no CGAL), then the whole suite
# under AddressSanitizer + UndefinedBehaviorSanitizer and each fuzz target for 60 s
# (docs/robustness.md). Each stage prints its wall time (docs/robustness.md has the measured
# ones). STAB_SANITIZERS=0 skips the sanitizer stage, STAB_FUZZ_SECONDS=0 the fuzz stage
# (another number of seconds runs each target that long). STAB_PARAVIEW=1 adds a stage that
# unpacks ParaView (scripts/paraview-local.sh) and runs the stab_view.py test in it.
set -euo pipefail
cd "$(dirname "$0")/.."
jobs=${STAB_JOBS:-2}
stage_start=$SECONDS
stage_name=""
stage() {
  if [[ -n "$stage_name" ]]; then echo "== time: $stage_name $((SECONDS - stage_start)) s"; fi
  stage_name=$1
  stage_start=$SECONDS
  echo "== $1"
}

scripts/install-deps.sh

stage "format: clang-format and SPDX lines (scripts/check-format.sh)"
scripts/check-format.sh

stage "release build and tests"
cmake --preset release >/dev/null
cmake --build --preset release -j"$jobs"
ctest --preset release -j"$jobs"

if [[ "${STAB_PARAVIEW:-0}" != 0 ]]; then
  # Opt-in: ParaView 5.11 unpacked into a private folder by scripts/paraview-local.sh (never the
  # paraview package: it removes libvtk9-dev), then stab_view.py's test in that pvpython. Without
  # this stage the test skips unless a pvpython is already there.
  stage "paraview: stab_view.py in the real client (pvpython under Xvfb)"
  pvpython=$(scripts/paraview-local.sh)
  STAB_PVPYTHON=$pvpython ctest --preset release -R '^paraview[.]'
fi

stage "install, then build samples/embed against the installed package"
rm -rf build/release-install build/embed
cmake --install build/release --prefix build/release-install >/dev/null
for site in build/release-install/lib/python3*/site-packages; do  # the Python module, when built
  if [[ -d "$site" ]]; then PYTHONPATH="$site" python3 -c "import stab; print('installed stab', stab.__version__, stab.__file__)"; fi
done
cmake -S samples/embed -B build/embed -G Ninja -DCMAKE_BUILD_TYPE=Release \
  -DCMAKE_PREFIX_PATH="$PWD/build/release-install" >/dev/null
cmake --build build/embed -j"$jobs"
mkdir -p build/embed/run
build/release/tools/stab-prep -q --scene samples/wedges/wedges.scene --output-dir build/embed/run
build/embed/stab_embed build/embed/run/wedge_stack.stab 1000

stage "samples: stab-run on every scene whose mesh ships (samples/liver-large is generated)"
for scene in samples/wedges/wedges.scene samples/cube/cube.scene samples/cube/cut-cube.scene samples/liver/liver.scene; do
  [[ -f "$scene" ]] || continue
  build/release/tools/stab-run -q --duration 0.2 --scene "$scene" --output-dir "build/samples-run/$(basename "$scene" .scene)"
done

stage "runtime-only build (VTK and CGAL off) and its tests"
cmake --preset runtime-only >/dev/null
cmake --build --preset runtime-only -j"$jobs"
ctest --preset runtime-only -j"$jobs"

if [[ "${STAB_SANITIZERS:-1}" != 0 ]]; then
  # -O1 -g1, no benchmarks, samples or Mesh_3 kinds of stab-mesh (CMakePresets.json); the slow
  # tests run a lighter mode under the sanitizers, leak detection is on with VTK's own leaks
  # suppressed (tests/lsan.supp; docs/robustness.md).
  stage "sanitizers: ASan + UBSan build and the whole test suite"
  cmake --preset sanitizers >/dev/null
  cmake --build --preset sanitizers -j"$jobs"
  ctest --preset sanitizers -j"$jobs"
fi

fuzz_seconds=${STAB_FUZZ_SECONDS:-60}
if [[ "$fuzz_seconds" != 0 ]]; then
  # From a fixed seed (STAB_FUZZ_SEED, 1 here unless set), which makes a failure easier to
  # replay; the runs are not bit-for-bit repeatable (VTK's own state differs from process to
  # process), so a longer run with random seeds (scripts/fuzz.sh 600) is what hunts for new bugs.
  stage "fuzz: each libFuzzer target for $fuzz_seconds s, seed ${STAB_FUZZ_SEED:-1}"
  STAB_FUZZ_SEED=${STAB_FUZZ_SEED:-1} scripts/fuzz.sh "$fuzz_seconds"
fi
stage "done"
echo "== total $SECONDS s"
