#!/usr/bin/env bash
# SPDX-License-Identifier: MIT
# A private ParaView (Debian 12's 5.11) for scripts/stab_view.py's test, without installing the
# `paraview` package: python3-paraview conflicts with python3-vtk9, so apt would remove
# libvtk9-dev and every build against VTK would break. Instead, only ParaView's dependencies
# that conflict with nothing are installed (plus xvfb for a display), and the two ParaView
# packages are unpacked with dpkg -x into DIR.
#
#   scripts/paraview-local.sh [DIR]
#
# DIR defaults to ${XDG_CACHE_HOME:-$HOME/.cache}/stab-paraview (where the ctest test looks).
# Prints the path of DIR/bin/pvpython-xvfb, pvpython under a throw-away X server (Debian's
# ParaView is X11-only: even offscreen rendering needs a display); DIR/bin/pvpython uses the
# display you have. A second call only writes the two wrappers again and prints the path.
# apt-get needs root or sudo.
# STAB_PARAVIEW=1 scripts/test.sh calls this, then runs the ParaView test.
set -euo pipefail
dir=${1:-${XDG_CACHE_HOME:-$HOME/.cache}/stab-paraview}
wrapper=$dir/bin/pvpython-xvfb
fail() { echo "paraview-local: $*" >&2; exit 1; }

mkdir -p "$dir/debs" "$dir/root" "$dir/bin"
if [[ ! -x "$dir/root/usr/bin/pvpython" ]]; then
  [[ -r /etc/debian_version ]] || fail "needs Debian (apt-get, dpkg)"
  as_root=()
  if [[ $(id -u) -ne 0 ]]; then as_root=(sudo); fi
  export DEBIAN_FRONTEND=noninteractive

  # What apt would install with paraview, less the two packages we unpack ourselves.
  mapfile -t deps < <(apt-get install --simulate -y paraview 2>/dev/null |
    awk '$1 == "Inst" && $2 != "paraview" && $2 != "python3-paraview" && $2 != "paraview-doc" {print $2}')
  deps+=(xvfb xauth)
  # Never let this remove anything (libvtk9-dev above all): check the plan before running it.
  if removed=$(apt-get install --simulate -y --no-install-recommends "${deps[@]}" 2>/dev/null |
               awk '$1 == "Remv" {print $2}') && [[ -n "$removed" ]]; then
    fail "installing ParaView's dependencies would remove: $removed; nothing done"
  fi
  "${as_root[@]}" apt-get install -y -qq --no-install-recommends "${deps[@]}" >"$dir/apt.log" 2>&1 ||
    fail "apt-get install failed, see $dir/apt.log"
  (cd "$dir/debs" && apt-get download paraview python3-paraview) >"$dir/download.log" 2>&1 ||
    fail "apt-get download failed, see $dir/download.log"
  for deb in "$dir"/debs/*.deb; do dpkg -x "$deb" "$dir/root"; done
fi

libdir=$dir/root/usr/lib/$(dpkg-architecture -qDEB_HOST_MULTIARCH 2>/dev/null || echo x86_64-linux-gnu)
pvlib=$(find "$libdir" -maxdepth 1 -type d -name 'paraview-*' | head -n 1)
[[ -x "$dir/root/usr/bin/pvpython" && -n "$pvlib" ]] || fail "the unpacked packages hold no pvpython"
cat >"$dir/bin/pvpython" <<EOF
#!/bin/sh
# ParaView unpacked by scripts/paraview-local.sh: its libraries and Python modules come first.
LD_LIBRARY_PATH="$libdir:$pvlib\${LD_LIBRARY_PATH:+:\$LD_LIBRARY_PATH}" \\
PYTHONPATH="$dir/root/usr/lib/python3/dist-packages\${PYTHONPATH:+:\$PYTHONPATH}" \\
exec "$dir/root/usr/bin/pvpython" "\$@"
EOF
cat >"$wrapper" <<EOF
#!/bin/sh
# pvpython under a throw-away X server. xvfb-run -a takes the first free display from -n on;
# starting from a number of our own makes two runs that start at once (parallel tests, other
# users of the machine) unlikely to race for the same one.
exec xvfb-run -a -n \$(( 100 + \$\$ % 800 )) -s "-screen 0 1280x1024x24" "$dir/bin/pvpython" "\$@"
EOF
chmod +x "$dir/bin/pvpython" "$wrapper"
"$dir/bin/pvpython" --version >/dev/null 2>&1 || fail "the unpacked pvpython does not start"
echo "$wrapper"
