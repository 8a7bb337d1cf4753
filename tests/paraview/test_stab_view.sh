#!/usr/bin/env bash
# SPDX-License-Identifier: MIT
# stab_view.py with the real pvpython, on the wedge sample's classified .vtu and on a short
# stab-run series: exit status, printed categories, screenshots, then check_stab_view.py checks
# the lookup table's annotations and the threshold against the files read with VTK alone.
#
#   test_stab_view.sh STAB_VIEW_PY STAB_PREP STAB_RUN WEDGES_SCENE WORK_DIR
#
# pvpython: $STAB_PVPYTHON, else pvpython on PATH (under xvfb-run when there is no display),
# else the one scripts/paraview-local.sh unpacks; none: skipped (exit 77).
set -euo pipefail
script=$1 prep=$2 run=$3 scene=$4 work=$5
here=$(cd "$(dirname "$0")" && pwd)

pv=()
local_pv=${XDG_CACHE_HOME:-$HOME/.cache}/stab-paraview/bin/pvpython-xvfb
if [[ -n "${STAB_PVPYTHON:-}" ]]; then
  pv=("$STAB_PVPYTHON")
elif command -v pvpython >/dev/null 2>&1; then
  if [[ -z "${DISPLAY:-}" ]] && command -v xvfb-run >/dev/null 2>&1; then
    pv=(xvfb-run -a -n $((100 + $$ % 800)) -s "-screen 0 1280x1024x24" pvpython)
  else
    pv=(pvpython)
  fi
elif [[ -x "$local_pv" ]]; then
  pv=("$local_pv")
else
  echo "skipped: no pvpython (set STAB_PVPYTHON, put pvpython on PATH, or run scripts/paraview-local.sh)"
  exit 77
fi
echo "pvpython: ${pv[*]}"
pv+=(--force-offscreen-rendering)

rm -rf "$work"
mkdir -p "$work"
"$prep" -q --scene "$scene" --output-dir "$work/prep"
# 15 steps of 0.7 ms, a frame every 4: frames at 0, 4, 8, 12 steps and the final state at 15.
"$run" -q --scene "$scene" --duration 0.0105 --output-every 4 --output-dir "$work/run"
vtu=$work/prep/wedge_stack.classified.vtu
pvd=$work/run/wedge_stack.pvd

fail() { echo "FAILED: $*"; exit 1; }
# pvrun OUT ARGS...: pvpython ARGS with its output in OUT (and shown). Here ParaView's window
# now and then cannot connect to a running Xvfb ("bad X server connection", 1 to 4 runs in 10
# on this machine under load, also with a long-lived Xvfb); that, and only that, is tried again,
# up to six runs in all.
pvrun() {
  local out=$1 attempt
  shift
  for attempt in 1 2 3 4 5 6; do
    if "${pv[@]}" "$@" >"$out" 2>&1; then cat "$out"; return 0; fi
    grep -q "bad X server connection" "$out" || break
    echo "pvpython: the X server was not reachable (attempt $attempt)"
  done
  cat "$out"
  return 1
}
pvrun "$work/vtu.out" "$script" "$vtu" --screenshot "$work/vtu.png" ||
  fail "stab_view.py on the classified .vtu exited non-zero"
pvrun "$work/pvd.out" "$script" "$pvd" --time last --screenshot "$work/pvd.png" ||
  fail "stab_view.py on the .pvd exited non-zero"
for out in "$work/vtu.out" "$work/pvd.out"; do
  grep -q '^  0: well_shaped$' "$out" || fail "$out: no '0: well_shaped' category printed"
  grep -q '^  3: wedge$' "$out" || fail "$out: no '3: wedge' category printed"
done
pvrun "$work/check.out" "$here/check_stab_view.py" "$script" "$vtu" "$pvd" 0.0105 "$work/vtu.png" "$work/pvd.png" ||
  fail "check_stab_view.py"
