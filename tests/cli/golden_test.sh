#!/usr/bin/env bash
# golden_test.sh GOLDEN ARTIFACTS NAME...
# The samples CSV, result JSON and report PNG of each named scenario, as the scenario tests
# left them in ARTIFACTS, against the SHA-256 sums recorded in GOLDEN: refactoring must not
# move a byte. Solve times (the result's "*_ms" fields) are wall clock, so they are zeroed
# before hashing. After a deliberate change of output, regenerate with --update.
set -euo pipefail
update=0
if [ "${1:-}" = --update ]; then
  update=1
  shift
fi
golden=$1 artifacts=$2
shift 2
digest() {
  case $1 in
    *.json) sed -E 's/("[a-z0-9_]+_ms": *)[-+0-9.eE]+/\10/g' "$1" | sha256sum | cut -d' ' -f1 ;;
    *) sha256sum <"$1" | cut -d' ' -f1 ;;
  esac
}
if [ "$update" = 1 ]; then
  for name in "$@"; do
    for ext in csv json png; do
      echo "$(digest "$artifacts/$name.$ext")  $name.$ext"
    done
  done >"$golden"
  exit 0
fi
failed=0 checked=0
for name in "$@"; do
  for ext in csv json png; do
    file=$name.$ext
    want=$(awk -v f="$file" '$2 == f { print $1 }' "$golden")
    if [ -z "$want" ]; then
      echo "FAIL $file: no recorded sum in $golden" >&2
      failed=1
      continue
    fi
    if [ ! -f "$artifacts/$file" ]; then
      echo "FAIL $file: the scenario test left no file" >&2
      failed=1
      continue
    fi
    got=$(digest "$artifacts/$file")
    if [ "$got" != "$want" ]; then
      echo "FAIL $file: sha256 $got, recorded $want" >&2
      failed=1
    fi
    checked=$((checked + 1))
  done
done
echo "$checked files checked"
exit "$failed"
