#!/usr/bin/env bash
# tests/fuzz/run.sh [--build-only] [SECONDS_PER_TARGET]
# Builds the fuzz targets (clang, libFuzzer, ASan, UBSan; only what they need) and runs their
# ctest tests: each target fuzzes for SECONDS (default 20) from a scratch copy of its seed
# corpus, then the saved inputs of past findings are replayed. BUILD_DIR overrides the build
# folder (default build-fuzz), JOBS the parallelism (default 2).
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
build=${BUILD_DIR:-$root/build-fuzz}
jobs=${JOBS:-2}
build_only=0
if [ "${1:-}" = --build-only ]; then
  build_only=1
  shift
fi
seconds=${1:-20}

# Asserts stay on (no NDEBUG): Eigen's and nlohmann's checks are findings too.
CC=clang CXX=clang++ cmake -S "$root" -B "$build" -DTUBEGUARD_FUZZ=ON -DTUBEGUARD_BUILD_TESTS=OFF \
  -DTUBEGUARD_BUILD_BENCH=OFF -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=-O1 -gline-tables-only" \
  -DTUBEGUARD_FUZZ_SECONDS="$seconds" >/dev/null
cmake --build "$build" -j"$jobs" --target fuzzers
[ "$build_only" = 1 ] && exit 0
ctest --test-dir "$build" -L fuzz -j"$jobs" --output-on-failure
