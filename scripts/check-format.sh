#!/usr/bin/env bash
# SPDX-License-Identifier: MIT
# Fails when a tracked C++ file differs from what clang-format (the tree's .clang-format) makes of
# it, or when a tracked source, header, CMake, shell or Python file has no SPDX licence line in
# its first three lines. The test script runs it first; `scripts/check-format.sh --fix` rewrites
# the C++ files in place instead of failing on them.
set -euo pipefail
cd "$(dirname "$0")/.."
fix=0
if [[ "${1:-}" == "--fix" ]]; then fix=1; fi
if ! command -v clang-format >/dev/null; then
  echo "check-format: clang-format is missing (scripts/install-deps.sh installs it)" >&2
  exit 2
fi

mapfile -t cxx < <(git ls-files '*.cpp' '*.hpp' '*.h' '*.cc' '*.hpp.in')
if ((fix)); then
  clang-format -i "${cxx[@]}"
else
  bad=()
  for f in "${cxx[@]}"; do
    if ! clang-format --dry-run --Werror "$f" >/dev/null 2>&1; then bad+=("$f"); fi
  done
  if ((${#bad[@]})); then
    echo "check-format: ${#bad[@]} file(s) differ from .clang-format (scripts/check-format.sh --fix):" >&2
    printf '  %s\n' "${bad[@]}" >&2
    exit 1
  fi
fi

missing=()
while IFS= read -r f; do
  case "$f" in tests/fuzz/corpus/* | tests/fuzz/regressions/*) continue ;; esac
  if ! head -n 3 "$f" | grep -q 'SPDX-License-Identifier: MIT'; then missing+=("$f"); fi
done < <(git ls-files '*.cpp' '*.hpp' '*.h' '*.cc' '*.in' '*.cmake' '*CMakeLists.txt' '*.sh' '*.py' .ci/run)
if ((${#missing[@]})); then
  echo "check-format: ${#missing[@]} file(s) without an SPDX-License-Identifier line in their first three lines:" >&2
  printf '  %s\n' "${missing[@]}" >&2
  exit 1
fi
echo "check-format: ${#cxx[@]} C++ files formatted, SPDX lines present"
