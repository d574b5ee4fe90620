#!/usr/bin/env bash
# deploy/tidy.sh BUILD_DIR: clang-tidy (.clang-tidy at the root) over every source of the
# layers, with the compile commands of BUILD_DIR (any configured build). Fails on any finding.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build=$(cd "${1:-$root/build}" && pwd)
jobs=${JOBS:-$(nproc)}
[ -f "$build/compile_commands.json" ] || { echo "no compile_commands.json in $build" >&2; exit 2; }
# gcc's options that clang does not know are not findings.
run-clang-tidy -quiet -p "$build" -j "$jobs" -extra-arg=-Wno-unknown-warning-option \
  "^$root/(engine|api|campaign|render|report|server|app)/" >"$build/clang-tidy.log" 2>&1 || {
  grep -E "(warning|error):" "$build/clang-tidy.log" | sort -u >&2
  echo "clang-tidy: findings above (whole output in $build/clang-tidy.log)" >&2
  exit 1
}
echo "clang-tidy: clean"
