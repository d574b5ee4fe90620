#!/usr/bin/env bash
# file_length_test.sh ROOT
# CONTRIBUTING's rule of files of at most 600 lines, over the sources of the layers (the files
# deploy/tidy.sh gives clang-tidy, whose readability-function-size holds functions to 60 lines). Exit 1
# listing each file over it, 0 when there is none.
set -euo pipefail
root=$1
limit=600

# Files over the limit until their split lands, each with its length today ("server/x.cpp 640"
# a line): one may not grow. None is over it now.
allowed='
'

failed=0
while IFS= read -r -d '' file; do
  rel=${file#"$root/"}
  lines=$(wc -l <"$file")
  cap=$(awk -v f="$rel" '$1 == f { print $2 }' <<<"$allowed")
  if [ -n "$cap" ]; then
    if [ "$lines" -gt "$cap" ]; then
      echo "$rel: $lines lines, more than the $cap it is allowed until it is split" >&2
      failed=1
    fi
  elif [ "$lines" -gt "$limit" ]; then
    echo "$rel: $lines lines, more than $limit (CONTRIBUTING.md, Style)" >&2
    failed=1
  fi
done < <(for layer in engine api campaign render report server app; do
  [ -d "$root/$layer" ] || continue
  find "$root/$layer" \( -name '*.cpp' -o -name '*.hpp' -o -name '*.in' \) -print0
done)
exit "$failed"
