#!/usr/bin/env bash
# Instructions per closed-loop step of bench_engine, counted by callgrind (repeatable, unlike
# wall time). Start-up is removed by subtracting a 1-step run.
#   tests/bench/instructions.sh [BENCH_BINARY] [STEPS] [extra bench_engine args, e.g. --no-tube]
# One KKT solver at a time: --solver ldl (the default here) or --solver mumps.
# The cost of a step is mostly Ipopt iterations, and they depend on the phase: the default 60
# steps (the tanks filling, 4.4 iterations a step) and 200 (2.8) end long before the attack
# (step 500, 15 to 30 iterations a step); the README's attack-run figure is STEPS = 1000.
set -euo pipefail
bench=${1:-build/tests/bench/bench_engine}
steps=${2:-60}
shift $(( $# < 2 ? $# : 2 ))
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

count() {  # count STEPS [ARGS...] -> total Ir
  local n=$1
  shift
  valgrind --tool=callgrind --callgrind-out-file="$tmp/cg.out" "$bench" --steps "$n" "$@" \
    >"$tmp/out.txt" 2>"$tmp/err.txt"
  grep -o 'Collected : [0-9]*' "$tmp/err.txt" | awk '{print $3}'
}

case " $* " in *" --solver "*) ;; *) set -- "$@" --solver ldl ;; esac
total=$(count "$steps" "$@")
grep -E 'iterations|failures' "$tmp/out.txt"
base=$(count 1 "$@")
echo "instructions    total $total, start-up (1 step) $base"
echo "instructions/step $(( (total - base) / (steps - 1) ))  (over steps 1..$((steps - 1)))"
