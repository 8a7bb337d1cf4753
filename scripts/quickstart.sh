#!/usr/bin/env bash
# SPDX-License-Identifier: MIT
# The first of the README's two commands: install what is missing, build the tools (Release),
# and run stab-prep on a sample mesh that ships with the project.
set -euo pipefail
cd "$(dirname "$0")/.."
jobs=${STAB_JOBS:-2}

scripts/install-deps.sh
cmake --preset release >/dev/null
cmake --build --preset release -j"$jobs" --target stab-prep stab-run
out=build/release/samples-out
mkdir -p "$out"
echo
echo "== stab-prep on samples/wedges/wedge_stack.msh (the paper's stack of wedges)"
build/release/tools/stab-prep --scene samples/wedges/wedges.scene --output-dir "$out"
echo
echo "Open $out/wedge_stack.classified.vtu in ParaView with the summary's 'view' line (pvpython stab_view.py:"
echo "shape classes by name, filtered elements opaque; README.md, docs/mesh-formats.md)."
