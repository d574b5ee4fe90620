#!/usr/bin/env bash
# All tests, as CI runs them (.ci/run): the clang-format check; a normal build (gcc) and its
# tests; one clang build under AddressSanitizer + UBSan that runs
# the same tests and the fuzz targets (libFuzzer) for a bounded time each; and the server and
# its tests under ThreadSanitizer; clang-tidy over every layer. Each phase prints its start time.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
jobs=$(nproc)
start=$SECONDS
phase() { echo "== test.sh: $1 (at $((SECONDS - start)) s)"; }

"$root/deploy/install-deps.sh"
phase "clang-format"
"$root/deploy/format-check.sh"

phase "normal build"
# -g1: line tables and function names, enough for a backtrace; full -g costs a third more time.
"$root/deploy/build.sh" "$root/build" "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=-O2 -g1 -DNDEBUG"
phase "normal tests"
(cd "$root/build" && ctest --output-on-failure -j"$jobs")

# -O1 and line tables only: these builds are for finding faults, and compile far faster than
# -O2 -g.
sanitized=(-DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ -DTUBEGUARD_BUILD_BENCH=OFF
  "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=-O1 -gline-tables-only")
phase "ASan + UBSan and fuzz build"
"$root/deploy/build.sh" "$root/build-asan" "${sanitized[@]}" -DTUBEGUARD_SANITIZE=ON \
  -DTUBEGUARD_FUZZ=ON -DTUBEGUARD_FUZZ_SECONDS="${TUBEGUARD_FUZZ_SECONDS:-20}"
phase "ASan + UBSan tests and fuzzing"
# MUMPS and the Fortran runtime keep some allocations until exit; only our code is judged.
(
  export LSAN_OPTIONS="suppressions=$root/tests/lsan.supp:print_suppressions=0"
  export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
  cd "$root/build-asan" && ctest --output-on-failure -j"$jobs"
)

# The server is where the threads are: it and the programs that test it, and the engine's
# test of sessions stepped on several threads.
phase "ThreadSanitizer build"
cmake -S "$root" -B "$root/build-tsan" -DCMAKE_BUILD_TYPE=RelWithDebInfo "${sanitized[@]}" \
  -DTUBEGUARD_TSAN=ON >/dev/null
cmake --build "$root/build-tsan" -j"$jobs" --target tubeguard server_tests state_tests recovery_tests \
  engine_tests
phase "ThreadSanitizer server tests"
# Every report goes to a file as well, so that a race in a server process fails the run even
# when the test that drove it passed.
tsan_logs="$root/build-tsan/tsan-reports"
rm -rf "$tsan_logs" && mkdir -p "$tsan_logs"
(
  export TSAN_OPTIONS="suppressions=$root/tests/tsan.supp:halt_on_error=1:second_deadlock_stack=1:log_path=$tsan_logs/report"
  cd "$root/build-tsan" && ctest --output-on-failure -j"$jobs" -L server
  # The engine's threaded test (sessions on four threads against their solo runs): Ipopt itself
  # is not instrumented, everything of ours around it (the KKT solver included) is.
  tests/engine_tests --gtest_filter='*SeveralThreads*' --gtest_brief=1
)
if compgen -G "$tsan_logs/report*" >/dev/null; then
  cat "$tsan_logs"/report* >&2
  echo "ThreadSanitizer reported the races above" >&2
  exit 1
fi
# Last: it reads the normal build's compile commands, and finds style, not faults.
phase "clang-tidy"
JOBS=$jobs "$root/deploy/tidy.sh" "$root/build"
phase "done"
