#!/usr/bin/env bash
# Fails, listing the files, when a tracked C++ source differs from what clang-format makes of it
# (.clang-format at the root). `deploy/format-check.sh --fix` rewrites them instead.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
mapfile -t files < <(git ls-files '*.cpp' '*.hpp' | grep -v '^tests/fuzz/\(corpus\|regressions\)/')
if [ "${1:-}" = --fix ]; then
  clang-format -i "${files[@]}"
  exit 0
fi
bad=()
for f in "${files[@]}"; do
  clang-format --dry-run -Werror "$f" >/dev/null 2>&1 || bad+=("$f")
done
if [ ${#bad[@]} -gt 0 ]; then
  printf 'not clang-formatted: %s\n' "${bad[@]}" >&2
  echo "run deploy/format-check.sh --fix" >&2
  exit 1
fi
echo "clang-format: ${#files[@]} files clean"
