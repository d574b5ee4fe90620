#!/usr/bin/env bash
# Campaign throughput and memory: runs per second with --jobs 1 and 2, with two shard processes
# side by side (then merged), for each solver method (controller.solver.method: Ipopt, then the
# stage-wise method on a copy of the document), and the peak resident memory of a campaign
# against one four times as long, which stays flat when nothing but each run's record is kept.
# Prints figures; asserts only that every way gives the same bytes.
# usage: tests/bench/campaign/campaign_bench.sh [build/tubeguard]
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
bin=${1:-$here/../../../build/tubeguard}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
runs=24

# seconds and peak RSS (KiB) of a command, as "S KIB"
measure() {
  /usr/bin/time -f '%e %M' -o "$work/time" "$@" >/dev/null 2>&1
  cat "$work/time"
}

# The runs per second of one document with --jobs 1, --jobs 2 and two shards; leaves the
# --jobs 2 peak in m2.
throughput() {
  local method=$1 doc=$2 t1 m1 t2 start ts d f
  read -r t1 m1 < <(measure "$bin" campaign "$doc" --out "$work/$method-j1" --jobs 1 --quiet)
  read -r t2 m2 < <(measure "$bin" campaign "$doc" --out "$work/$method-j2" --jobs 2 --quiet)
  start=$(date +%s.%N)
  "$bin" campaign "$doc" --out "$work/$method-s0" --shard 0/2 --jobs 1 --quiet &
  "$bin" campaign "$doc" --out "$work/$method-s1" --shard 1/2 --jobs 1 --quiet &
  wait
  "$bin" campaign merge "$work/$method-s0" "$work/$method-s1" --out "$work/$method-m" >/dev/null
  ts=$(echo "$(date +%s.%N) - $start" | bc)
  for d in j2 m; do
    for f in runs.csv summary.csv summary.json; do cmp "$work/$method-j1/$f" "$work/$method-$d/$f"; done
  done
  printf '%-9s jobs 1:            %5.1f s  %5.2f runs/s  peak %6d KiB\n' "$method" "$t1" \
    "$(echo "$runs / $t1" | bc -l)" "$m1"
  printf '%-9s jobs 2:            %5.1f s  %5.2f runs/s  peak %6d KiB  (x%.2f)\n' "$method" "$t2" \
    "$(echo "$runs / $t2" | bc -l)" "$m2" "$(echo "$t1 / $t2" | bc -l)"
  printf '%-9s 2 shards + merge:  %5.1f s  %5.2f runs/s                (x%.2f)\n' "$method" "$ts" \
    "$(echo "$runs / $ts" | bc -l)" "$(echo "$t1 / $ts" | bc -l)"
  # What does not run in parallel: the process's start (most of it the dynamic linker and the
  # static constructors of OSMesa's LLVM), the summary and the figures, measured as the same
  # campaign with every run cut to one step; the runs' own scaling is what is left.
  local f1 f2
  sed 's/"duration": [0-9.]*/"duration": 0.1/' "$doc" >"$work/$method-fixed.json"
  read -r f1 _ < <(measure "$bin" campaign "$work/$method-fixed.json" --out "$work/$method-f1" \
    --jobs 1 --quiet)
  read -r f2 _ < <(measure "$bin" campaign "$work/$method-fixed.json" --out "$work/$method-f2" \
    --jobs 2 --quiet)
  printf '%-9s fixed part:        %5.2f s (jobs 1), %5.2f s (jobs 2); the runs alone x%.2f\n' \
    "$method" "$f1" "$f2" "$(echo "($t1 - $f1) / ($t2 - $f2)" | bc -l)"
}

doc=$here/scaling.json
throughput ipopt "$doc"
m2_ipopt=$m2
# The same document solved by the stage-wise method: the one change is the controller's solver.
sed 's/"controller": {/"controller": {"solver": {"method": "stagewise"}, /' "$doc" >"$work/stagewise.json"
grep -q '"method": "stagewise"' "$work/stagewise.json"
throughput stagewise "$work/stagewise.json"

# Memory: the same campaign with four times the seeds.
sed 's/"count": 12/"count": 48/' "$doc" >"$work/long.json"
read -r t4 m4 < <(measure "$bin" campaign "$work/long.json" --out "$work/long" --jobs 2 --quiet)
printf 'memory: %d runs peak %d KiB, %d runs peak %d KiB (%.0f s)\n' "$runs" "$m2_ipopt" $((runs * 4)) "$m4" "$t4"
