#!/usr/bin/env bash
# Campaign throughput and memory: runs per second with --jobs 1 and 2, with two shard processes
# side by side (then merged), and the peak resident memory of a campaign against one four times
# as long, which stays flat when nothing but each run's record is kept. Prints figures; asserts
# only that every way gives the same bytes.
# usage: tests/bench/campaign/campaign_bench.sh [build/tubeguard]
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
bin=${1:-$here/../../../build/tubeguard}
doc=$here/scaling.json
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
runs=24

# seconds and peak RSS (KiB) of a command, as "S KIB"
measure() {
  /usr/bin/time -f '%e %M' -o "$work/time" "$@" >/dev/null 2>&1
  cat "$work/time"
}

read -r t1 m1 < <(measure "$bin" campaign "$doc" --out "$work/j1" --jobs 1 --quiet)
read -r t2 m2 < <(measure "$bin" campaign "$doc" --out "$work/j2" --jobs 2 --quiet)
start=$(date +%s.%N)
"$bin" campaign "$doc" --out "$work/s0" --shard 0/2 --jobs 1 --quiet &
"$bin" campaign "$doc" --out "$work/s1" --shard 1/2 --jobs 1 --quiet &
wait
"$bin" campaign merge "$work/s0" "$work/s1" --out "$work/m" >/dev/null
ts=$(echo "$(date +%s.%N) - $start" | bc)
for d in j2 m; do
  for f in runs.csv summary.csv summary.json; do cmp "$work/j1/$f" "$work/$d/$f"; done
done
printf 'jobs 1:            %5.1f s  %5.2f runs/s  peak %6d KiB\n' "$t1" "$(echo "$runs / $t1" | bc -l)" "$m1"
printf 'jobs 2:            %5.1f s  %5.2f runs/s  peak %6d KiB  (x%.2f)\n' "$t2" \
  "$(echo "$runs / $t2" | bc -l)" "$m2" "$(echo "$t1 / $t2" | bc -l)"
printf '2 shards + merge:  %5.1f s  %5.2f runs/s                (x%.2f)\n' "$ts" \
  "$(echo "$runs / $ts" | bc -l)" "$(echo "$t1 / $ts" | bc -l)"

# Memory: the same campaign with four times the seeds.
sed 's/"count": 12/"count": 48/' "$doc" >"$work/long.json"
read -r t4 m4 < <(measure "$bin" campaign "$work/long.json" --out "$work/long" --jobs 2 --quiet)
printf 'memory: %d runs peak %d KiB, %d runs peak %d KiB (%.0f s)\n' "$runs" "$m2" $((runs * 4)) "$m4" "$t4"
