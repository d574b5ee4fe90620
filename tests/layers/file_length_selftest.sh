#!/usr/bin/env bash
# file_length_selftest.sh FILE_LENGTH_TEST: the check must refuse a file over 600 lines and a
# listed file grown past its length, in a tree made for the purpose, and pass them at the limit.
set -euo pipefail
check=$1
tree=$(mktemp -d)
trap 'rm -rf "$tree"' EXIT
lines() { seq "$2" | sed 's|^|// |' >"$tree/$1"; }
mkdir -p "$tree/render"
lines render/a.cpp 600
# The first file the check lists, if it lists one, at its length.
read -r listed cap < <(sed -n "/^allowed='/,/^'/p" "$check" | grep -E '^[a-z]+/[^ ]+ [0-9]+$' |
  head -1) || true
if [ -n "${listed:-}" ]; then
  mkdir -p "$tree/$(dirname "$listed")"
  lines "$listed" "$cap"
fi
bash "$check" "$tree" || { echo "files at their limits were refused" >&2; exit 1; }
echo '//' >>"$tree/render/a.cpp"
if bash "$check" "$tree" 2>/dev/null; then echo "a 601-line file passed" >&2; exit 1; fi
sed -i '$d' "$tree/render/a.cpp"
if [ -n "${listed:-}" ]; then
  echo '//' >>"$tree/$listed"
  if bash "$check" "$tree" 2>/dev/null; then echo "$listed past its $cap lines passed" >&2; exit 1; fi
fi
echo "caught"
