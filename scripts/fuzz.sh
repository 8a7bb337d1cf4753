#!/usr/bin/env bash
# SPDX-License-Identifier: MIT
# Build the libFuzzer targets (tests/fuzz: the .stab loader and each mesh reader) with clang,
# AddressSanitizer and UndefinedBehaviorSanitizer in their own build folder (the `fuzz` preset:
# build/fuzz), then run each for the given number of seconds (default 60) on a working copy of
# its checked-in seed corpus (tests/fuzz/corpus/<target>/), STAB_JOBS (2) targets at a time.
#
#   scripts/fuzz.sh          # 60 s each
#   scripts/fuzz.sh 600 vtu  # 10 min of the .vtu reader alone
#
# STAB_FUZZ_SEED=N starts every target from seed N (libFuzzer's -seed; CI uses 1), which makes a
# failure easier to replay, though two runs from one seed drift apart (VTK's own state differs
# from process to process: measured); STAB_FUZZ_RUNS=N stops each target after N inputs (or
# the seconds, whichever comes first). Unset, each run takes a new random seed, which is what
# finds new bugs. Each verdict prints the seed it ran with.
#
# A crash, a sanitizer report, a leak of the contract (fuzz_bodies.hpp), an input slower than
# 10 s or a single allocation above 2 GiB fails the target: its input is left in
# build/fuzz/artifacts/<target>/ and the script exits 1. Minimise it (fuzz_<target> -minimize_crash=1
# -runs=10000 <input>), add it to tests/fuzz/regressions/<target>/, fix the code: ctest replays it
# (test_fuzz_corpus). docs/robustness.md has the details.
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-60}
shift || true
jobs=${STAB_JOBS:-2}
runs_option=()
if [[ -n "${STAB_FUZZ_RUNS:-}" ]]; then
  [[ "$STAB_FUZZ_RUNS" =~ ^[1-9][0-9]{0,9}$ ]] || { echo "fuzz.sh: STAB_FUZZ_RUNS must be a whole number of inputs, not '$STAB_FUZZ_RUNS'" >&2; exit 2; }
  runs_option=(-runs="$STAB_FUZZ_RUNS")
fi
seed_option=()
if [[ -n "${STAB_FUZZ_SEED:-}" ]]; then
  [[ "$STAB_FUZZ_SEED" =~ ^[1-9][0-9]{0,8}$ ]] || { echo "fuzz.sh: STAB_FUZZ_SEED must be a whole number from 1 to 999999999, not '$STAB_FUZZ_SEED'" >&2; exit 2; }
  seed_option=(-seed="$STAB_FUZZ_SEED")
fi
all=(cache msh tetgen medit vtu vtk)
targets=("${@:-${all[@]}}")

STAB_DEPS_EXTRA="clang libclang-rt-14-dev ${STAB_DEPS_EXTRA:-}" scripts/install-deps.sh

start=$SECONDS
cmake --preset fuzz >/dev/null
cmake --build --preset fuzz -j"$jobs" --target $(printf 'fuzz_%s ' "${targets[@]}")
echo "fuzz: built in $((SECONDS - start)) s"

# The seed libFuzzer printed ("INFO: Seed: N").
seed_of() { grep -m1 -oE 'Seed: [0-9]+' "$1" | awk '{print $2}' || true; }

# One target: its verdict goes to build/fuzz/result_<target> (printed in order below).
run_one() {
  local t=$1
  local exe=build/fuzz/tests/fuzz/fuzz_$t work=build/fuzz/corpus/$t artifacts=build/fuzz/artifacts/$t
  local log=build/fuzz/fuzz_$t.log result=build/fuzz/result_$t
  mkdir -p "$work" "$artifacts"
  # VTK keeps caches alive until exit: leak reports there are not ours.
  if ASAN_OPTIONS=detect_leaks=0:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
     "$exe" "${seed_option[@]}" "${runs_option[@]}" -max_total_time="$seconds" -max_len=16384 -timeout=10 -rss_limit_mb=2048 -malloc_limit_mb=2048 \
            -print_final_stats=1 -artifact_prefix="$artifacts/" "$work" "tests/fuzz/corpus/$t" >"$log" 2>&1; then
    echo "fuzz_$t: $(grep -E '^stat::number_of_executed_units' "$log" | awk '{print $2}') inputs (at most ${seconds} s${STAB_FUZZ_RUNS:+ or $STAB_FUZZ_RUNS inputs}), seed $(seed_of "$log"), no failure" >"$result"
  else
    { echo "fuzz_$t: FAILED (seed $(seed_of "$log")); input in $artifacts/, log $log:"; tail -n 40 "$log"; } >"$result"
  fi
}

# Each libFuzzer process is single-threaded: run STAB_JOBS of them at a time, each for the
# full `seconds` (the 6 targets × 60 s take 3 minutes on 2 cores instead of 6).
running=0
for t in "${targets[@]}"; do
  rm -f "build/fuzz/result_$t"
  run_one "$t" &
  running=$((running + 1))
  if (( running >= jobs )); then
    wait -n || true
    running=$((running - 1))
  fi
done
wait || true
status=0
for t in "${targets[@]}"; do
  if [[ -f "build/fuzz/result_$t" ]]; then
    cat "build/fuzz/result_$t"
    grep -q "FAILED" "build/fuzz/result_$t" && status=1
  else
    echo "fuzz_$t: no verdict (the run did not finish)"
    status=1
  fi
done
echo "fuzz: ran ${#targets[@]} targets, ${jobs} at a time, in $((SECONDS - start)) s"
exit $status
