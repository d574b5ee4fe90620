#!/usr/bin/env bash
# All tests: a normal build; the fuzz targets (clang, libFuzzer) for a bounded time each; then
# the same tests under AddressSanitizer + UBSan.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
jobs=$(nproc)

"$root/deploy/build.sh" "$root/build"
(cd "$root/build" && ctest --output-on-failure -j"$jobs")

# Every parser fuzzed from its seed corpus (tests/fuzz), and past findings replayed.
JOBS=$jobs "$root/tests/fuzz/run.sh" "${TUBEGUARD_FUZZ_SECONDS:-20}"

"$root/deploy/build.sh" "$root/build-asan" -DTUBEGUARD_SANITIZE=ON -DTUBEGUARD_BUILD_BENCH=OFF
# MUMPS and the Fortran runtime keep some allocations until exit; only our code is judged.
export LSAN_OPTIONS="suppressions=$root/tests/lsan.supp:print_suppressions=0"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
(cd "$root/build-asan" && ctest --output-on-failure -j"$jobs")
