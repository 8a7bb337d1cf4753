#!/usr/bin/env bash
# SPDX-License-Identifier: MIT
# Reruns every stab-bench table of README.md and docs/, one bench at a time, one thread, under
# nice, into build/bench-readme/<name>/ (bench.csv, bench.md, bench.svg). The commands are the
# ones README.md prints above each table. Long: about an hour and a half on a 2-core machine
# (the 10^5-tet liver alone about 20 min); name benches to run a few:
#   bench/readme-benches.sh camel armadillo
# Needs build/release (scripts/quickstart.sh or scripts/test.sh) and the generated meshes
# (scripts/make-samples.sh).
set -euo pipefail
cd "$(dirname "$0")/.."
bench=build/release/tools/stab-bench
[[ -x $bench ]] || { echo "readme-benches: build the release preset first (scripts/quickstart.sh)" >&2; exit 1; }
# A private copy: a rebuild during the run does not change the binary under it.
mkdir -p build/bench-readme
copy=build/bench-readme/stab-bench.$$
cp "$bench" "$copy"
trap 'rm -f "$copy"' EXIT
bench=$copy
# The tables were measured with the fast projection at tolerance 1e-6 and 20 iterations, the tools'
# defaults then (today's are the runtime's, 1e-4 and 10); only the projection variants (method)
# read them.
measured_with="--projection-tolerance 1e-6 --projection-iterations 20"
rivals="unfiltered_element mass_scaling mass_scaling_weighted selective_mass_scaling backward_euler"
ours="method no_projection implicit implicit_certified hybrid"

declare -A args=(
  [wedges-damped]="samples/wedges/wedges-damped.scene --reference-fraction 0.05 --repeats 15"
  [wedges]="samples/wedges/wedges.scene --reference-fraction 0.05 --repeats 15"
  [cube]="samples/cube/cube.scene --reference-fraction 0.05 --repeats 9"
  [cut-cube]="samples/cube/cut-cube.scene --repeats 5 --sweep '1 2 5 10'"
  [liver]="samples/liver/liver.scene --repeats 5 --sweep '1 2 5 10 20'"
  [camel]="samples/camel/camel.scene --repeats 5 --duration 0.05"
  [armadillo]="samples/armadillo/armadillo.scene --repeats 5 --duration 0.05"
  [wedges-fourth-hanging]="samples/wedges/wedges-damped.scene --reference-fraction 0.05 --repeats 5 --sweep '5 20' --integrator fourth-order --initial-velocity '0 0 0'"
  [wedges-fourth-kicked]="samples/wedges/wedges-damped.scene --reference-fraction 0.05 --repeats 5 --sweep '5 20' --integrator fourth-order"
  [liver-large]="samples/liver-large/liver-large.scene --repeats 5 --duration 0.03 --sweep '20 90 180'"
)
order=(wedges-damped wedges wedges-fourth-hanging wedges-fourth-kicked cube cut-cube liver camel armadillo liver-large)
names=("${@:-${order[@]}}")
for name in "${names[@]}"; do
  [[ -n "${args[$name]:-}" ]] || { echo "readme-benches: unknown bench '$name' (known: ${order[*]})" >&2; exit 2; }
done
for name in "${names[@]}"; do
  variants="$rivals $ours"
  # liver-large: its element-bound step (1 µs) would take 40 min alone; the global baseline is the fair one.
  [[ $name == liver-large ]] && variants="${variants/unfiltered_element /}"
  # The sliver-rich surfaces' sweeps reach 8 to 30 times the global step, where the paper's
  # constraints on thousands of filtered elements take minutes per run (the cut cube shows them
  # capped).
  [[ $name == camel || $name == armadillo || $name == liver-large ]] && variants="${variants/method /}"
  start=$SECONDS
  echo "readme-benches: $name: stab-bench ${args[$name]} $measured_with --threads 1 --variants '$variants'"
  eval nice "$bench" "${args[$name]}" "$measured_with" --threads 1 --variants "'$variants'" -q --output-dir "build/bench-readme/$name"
  echo "readme-benches: $name in $((SECONDS - start)) s (build/bench-readme/$name/bench.md)"
done
