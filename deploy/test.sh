#!/usr/bin/env bash
# All tests: a normal build (gcc) and its tests; then one clang build under AddressSanitizer +
# UBSan that runs the same tests and the fuzz targets (libFuzzer) for a bounded time each.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
jobs=$(nproc)
start=$SECONDS
phase() { echo "== test.sh: $1 ($((SECONDS - start)) s)"; }

phase "normal build"
"$root/deploy/build.sh" "$root/build"
phase "normal tests"
(cd "$root/build" && ctest --output-on-failure -j"$jobs")

# -O1 and line tables only: the sanitized build is for finding faults, and it compiles in about
# half the time of -O2 -g.
phase "sanitizer + fuzz build"
CC=clang CXX=clang++ "$root/deploy/build.sh" "$root/build-asan" -DTUBEGUARD_SANITIZE=ON \
  -DTUBEGUARD_FUZZ=ON -DTUBEGUARD_BUILD_BENCH=OFF \
  "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=-O1 -gline-tables-only" \
  -DTUBEGUARD_FUZZ_SECONDS="${TUBEGUARD_FUZZ_SECONDS:-20}"
# MUMPS and the Fortran runtime keep some allocations until exit; only our code is judged.
export LSAN_OPTIONS="suppressions=$root/tests/lsan.supp:print_suppressions=0"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
phase "sanitizer tests and fuzzing"
(cd "$root/build-asan" && ctest --output-on-failure -j"$jobs")
phase "done"
