#!/usr/bin/env bash
# fuzz-one.sh FUZZER SEEDS WORKDIR SECONDS [DICT]
# Fuzzes for SECONDS from a fresh copy of the seed corpus in WORKDIR (the seeds themselves are
# never written), with crash inputs kept in WORKDIR/artifacts. Fails on any crash, leak,
# timeout or out-of-memory, as libFuzzer's exit status says.
set -euo pipefail
fuzzer=$1 seeds=$2 work=$3 seconds=$4 dict=${5:-}
rm -rf "$work"
mkdir -p "$work/corpus" "$work/artifacts"
[ -d "$seeds" ] && cp -r "$seeds"/. "$work/corpus/"
args=(-max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 -print_funcs=0
  -artifact_prefix="$work/artifacts/")
[ -n "$dict" ] && args+=(-dict="$dict")
status=0
"$fuzzer" "${args[@]}" "$work/corpus" || status=$?
if [ "$status" -ne 0 ]; then
  for f in "$work"/artifacts/*; do
    [ -e "$f" ] && echo "reproduce: $fuzzer $f" >&2
  done
fi
exit "$status"
