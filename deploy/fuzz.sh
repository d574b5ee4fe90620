#!/usr/bin/env bash
# deploy/fuzz.sh HOURS [CORPUS_DIR]
# Long fuzzing. Builds the fuzz targets (tests/fuzz/run.sh --build-only), then runs each target
# in turn for an equal share of HOURS, in libFuzzer's fork mode with WORKERS child processes
# (default 1; 2 uses both cores of a small machine), going on after crashes. Each target grows
# its corpus in CORPUS_DIR/<target> (default build-fuzz/long-corpus, outside the source tree,
# kept between runs; the seeds in tests/fuzz/corpus are read, never written), and crash inputs
# land in CORPUS_DIR/artifacts/<target>/. At the end it prints, per target, the executions, the
# coverage (cov, ft) of libFuzzer's last status line and the crashes, timeouts and OOMs found.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
hours=${1:?usage: deploy/fuzz.sh HOURS [CORPUS_DIR]}
build=${BUILD_DIR:-$root/build-fuzz}
out=${2:-$build/long-corpus}
workers=${WORKERS:-1}
targets=(${TARGETS:-fuzz_scenario fuzz_command fuzz_samples_csv fuzz_uri fuzz_http fuzz_ws_message fuzz_png fuzz_wal fuzz_checkpoint fuzz_model fuzz_expr fuzz_measurement fuzz_record})

BUILD_DIR=$build "$root/tests/fuzz/run.sh" --build-only
export LSAN_OPTIONS="suppressions=$root/tests/lsan.supp:print_suppressions=0"
export UBSAN_OPTIONS=print_stacktrace=1

total=$(awk -v h="$hours" 'BEGIN { printf "%d", h * 3600 }')
share=$((total / ${#targets[@]}))
[ "$share" -ge 10 ] || { echo "fuzz.sh: $hours h is too short for ${#targets[@]} targets" >&2; exit 2; }
mkdir -p "$out/logs"
touch "$out/logs/.start"
echo "fuzzing ${#targets[@]} targets for ${share} s each, $workers worker(s); corpus in $out" >&2

for t in "${targets[@]}"; do
  mkdir -p "$out/$t" "$out/artifacts/$t"
  args=(-fork="$workers" -ignore_crashes=1 -ignore_timeouts=1 -ignore_ooms=1 -print_funcs=0
    -max_total_time="$share" -timeout=10 -rss_limit_mb=2048 -artifact_prefix="$out/artifacts/$t/")
  [ -f "$build/tests/fuzz/$t.dict" ] && args+=(-dict="$build/tests/fuzz/$t.dict")
  echo "$(date +%T) $t" >&2
  # The seed corpus is the second folder: libFuzzer writes new inputs to the first only.
  "$build/tests/fuzz/$t" "${args[@]}" "$out/$t" "$root/tests/fuzz/corpus/$t" \
    >"$out/logs/$t.log" 2>&1 || echo "$t: libFuzzer exited with status $?" >&2
done

printf '\n%-18s %12s %8s %8s %8s  %s\n' target executions cov ft corpus "oom/timeout/crash"
for t in "${targets[@]}"; do
  # Fork mode's status lines: "#EXECS: cov: C ft: F corp: N exec/s E oom/timeout/crash: a/b/c ..."
  last=$(grep -E '^#[0-9]+: cov:' "$out/logs/$t.log" | tail -1 || true)
  if [ -z "$last" ]; then
    printf '%-18s %12s   (no status line; see %s)\n' "$t" - "$out/logs/$t.log"
    continue
  fi
  awk -v t="$t" '{
    execs = substr($1, 2, length($1) - 2)
    for (i = 1; i <= NF; ++i) {
      if ($i == "cov:") cov = $(i + 1); if ($i == "ft:") ft = $(i + 1)
      if ($i == "corp:") corp = $(i + 1); if ($i == "oom/timeout/crash:") bad = $(i + 1)
    }
    printf "%-18s %12s %8s %8s %8s  %s\n", t, execs, cov, ft, corp, bad
  }' <<<"$last"
done
echo
found=$(find "$out/artifacts" -type f -newer "$out/logs/.start" | wc -l)
echo "new artifacts: $found under $out/artifacts (replay one: $build/tests/fuzz/<target> FILE)"
