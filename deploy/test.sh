#!/usr/bin/env bash
# All tests, as CI runs them (.ci/run), through CMakePresets.json's builds: the clang-format
# check; the `default` build (gcc) and its tests; the `asan` build (clang, AddressSanitizer +
# UBSan), which runs the same tests and the fuzz targets (libFuzzer) for a bounded time each; the
# `tsan` build: the server and its tests, and the engine's threaded test, under ThreadSanitizer;
# clang-tidy over every layer. Each phase prints its start time.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
jobs=$(nproc)
start=$SECONDS
phase() { echo "== test.sh: $1 (at $((SECONDS - start)) s)"; }
# Configures and builds one preset; extra arguments go to the configure step.
build() {
  local preset=$1
  shift
  cmake --preset "$preset" "$@" >/dev/null
  cmake --build --preset "$preset" -j"$jobs"
}

"$root/deploy/install-deps.sh" test
phase "clang-format"
"$root/deploy/format-check.sh"

# `default`: -O2 -g1, line tables and function names, enough for a backtrace; full -g costs a
# third more time.
phase "normal build"
build default
phase "normal tests"
ctest --preset default -j"$jobs"

# `asan` and `tsan`: -O1 and line tables only, as these builds are for finding faults, and
# compile far faster than -O2 -g. MUMPS and the Fortran runtime keep some allocations until exit;
# only our code is judged (tests/lsan.supp, in the preset).
phase "ASan + UBSan and fuzz build"
build asan -DTUBEGUARD_FUZZ_SECONDS="${TUBEGUARD_FUZZ_SECONDS:-20}"
phase "ASan + UBSan tests and fuzzing"
ctest --preset asan -j"$jobs"

# The server is where the threads are: it and the programs that test it, and the engine's test
# of sessions stepped on several threads (label `threads`).
phase "ThreadSanitizer build"
build tsan
phase "ThreadSanitizer server tests"
# The preset sends every report to a file as well, so that a race in a server process fails the
# run even when the test that drove it passed.
tsan_logs="$root/build-tsan/tsan-reports"
rm -rf "$tsan_logs" && mkdir -p "$tsan_logs"
ctest --preset tsan -j"$jobs"
if compgen -G "$tsan_logs/report*" >/dev/null; then
  cat "$tsan_logs"/report* >&2
  echo "ThreadSanitizer reported the races above" >&2
  exit 1
fi
# Last: it reads the normal build's compile commands, and finds style, not faults.
phase "clang-tidy"
JOBS=$jobs "$root/deploy/tidy.sh" "$root/build"
phase "done"
