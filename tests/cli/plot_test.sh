#!/usr/bin/env bash
# `tubeguard plot` and `tubeguard run --png` as commands: a real run's samples plotted to a PNG
# (signature, size, dimensions, identical bytes for identical input), and bad options or files
# refused with exit status 2 and a message on stderr that names what is wrong.
# Usage: plot_test.sh TUBEGUARD SCENARIO_DIR OUT_DIR (OUT_DIR keeps the images as artifacts).
set -euo pipefail
if [ $# -ne 3 ]; then
  echo "usage: $0 TUBEGUARD SCENARIO_DIR OUT_DIR" >&2
  exit 2
fi
bin=$1
scenarios=$2
out=$3
mkdir -p "$out"
rm -f "$out"/*.png "$out"/*.csv "$out"/*.err "$out"/*.out
failures=0
passed=0

fail() {
  echo "FAIL $*"
  failures=$((failures + 1))
}

# check NAME WANT_STATUS PATTERN... -- COMMAND...: runs COMMAND, then checks its exit status and
# that its stderr holds every PATTERN (fixed strings).
check() {
  local name=$1 want=$2
  shift 2
  local patterns=()
  while [ "$1" != "--" ]; do
    patterns+=("$1")
    shift
  done
  shift
  local status=0
  "$@" >"$out/$name.out" 2>"$out/$name.err" || status=$?
  if [ "$status" != "$want" ]; then
    fail "$name: exit status $status, expected $want"
    sed 's/^/    stderr: /' "$out/$name.err"
    return 0
  fi
  local p
  for p in ${patterns[@]+"${patterns[@]}"}; do
    if ! grep -qF -- "$p" "$out/$name.err"; then
      fail "$name: stderr lacks '$p'; it was:"
      sed 's/^/    /' "$out/$name.err"
      return 0
    fi
  done
  passed=$((passed + 1))
}

# 32-bit big-endian integer at byte offset $2 of file $1.
be32() { od -An -tu1 -j "$2" -N4 "$1" | awk '{ print (($1 * 256 + $2) * 256 + $3) * 256 + $4 }'; }

# check_png NAME FILE MIN_BYTES [WIDTH HEIGHT]
check_png() {
  local name=$1 file=$2 min=$3
  if [ ! -f "$file" ]; then
    fail "$name: $file was not written"
    return 0
  fi
  local signature size
  signature=$(od -An -tx1 -N8 "$file" | tr -d ' \n')
  if [ "$signature" != "89504e470d0a1a0a" ]; then
    fail "$name: $file does not start with the PNG signature (got $signature)"
    return 0
  fi
  size=$(wc -c <"$file")
  if [ "$size" -le "$min" ]; then
    fail "$name: $file has $size bytes, expected more than $min"
    return 0
  fi
  if [ $# -ge 5 ]; then
    local w h
    w=$(be32 "$file" 16)
    h=$(be32 "$file" 20)
    if [ "$w" != "$4" ] || [ "$h" != "$5" ]; then
      fail "$name: $file is ${w}x${h}, expected ${4}x${5}"
      return 0
    fi
  fi
  passed=$((passed + 1))
}

# The quickest scenario to run (about 4 s: noise-free, no attack, cheap solves; the paper's
# shorter attack runs take longer), so the samples are real but the test stays short.
scenario=$scenarios/nominal-tube-holds.json
if [ ! -f "$scenario" ]; then
  echo "FAIL no scenario $scenario"
  exit 1
fi
csv=$out/samples.csv

# A run writes the samples and, with --png, the report figure.
check run 0 -- "$bin" run "$scenario" --quiet --samples "$csv" --png "$out/run.png" --width 640 \
  --height 480
check_png run-png "$out/run.png" 10000 640 480
[ -s "$csv" ] || { fail "run: no samples written to $csv"; }

# The samples plotted with the defaults: 1600 x 1200, levels, residual, cusum.
check plot-default 0 -- "$bin" plot "$csv" -o "$out/default.png"
check_png plot-default-png "$out/default.png" 10000 1600 1200
[ -s "$out/plot-default.out" ] && fail "plot-default: printed to stdout"

# Every panel, the dark theme, a size and an inset.
check plot-options 0 -- "$bin" plot "$csv" -o "$out/options.png" --panels \
  levels,input,residual,cusum,attack --theme dark --width 800 --height 600 --inset 0:5
check_png plot-options-png "$out/options.png" 10000 800 600
if cmp -s "$out/default.png" "$out/options.png"; then fail "plot-options: same image as the defaults"; fi

# Same samples, same options: same bytes.
check plot-again-a 0 -- "$bin" plot "$csv" -o "$out/again-a.png" --width 320 --height 240 \
  --title "same bytes"
check plot-again-b 0 -- "$bin" plot "$csv" -o "$out/again-b.png" --width 320 --height 240 \
  --title "same bytes"
if cmp -s "$out/again-a.png" "$out/again-b.png"; then
  passed=$((passed + 1))
else
  fail "determinism: two plots of the same samples differ"
fi

# Bad options: exit 2, the option named on stderr, no image written.
check width-too-small 2 "--width" "64" -- "$bin" plot "$csv" -o "$out/bad.png" --width 10
check unknown-panel 2 "--panels" "foo" -- "$bin" plot "$csv" -o "$out/bad.png" --panels foo
check inset-reversed 2 "--inset" -- "$bin" plot "$csv" -o "$out/bad.png" --inset 5:1
check theme-unknown 2 "--theme" "light or dark" -- "$bin" plot "$csv" -o "$out/bad.png" --theme blue
check value-missing 2 "--height" -- "$bin" plot "$csv" -o "$out/bad.png" --height
check option-unknown 2 "unknown option --colour" -- "$bin" plot "$csv" -o "$out/bad.png" \
  --colour red
check output-missing 2 "-o" -- "$bin" plot "$csv"
check output-value-missing 2 "-o needs a file name" -- "$bin" plot "$csv" -o
check input-missing 2 "no samples file" -- "$bin" plot -o "$out/bad.png"
[ -e "$out/bad.png" ] && fail "bad options: an image was written anyway"

# Bad samples files: the file, and for a bad cell its line and column, named.
check csv-nonexistent 2 "cannot open" "$out/missing.csv" -- "$bin" plot "$out/missing.csv" \
  -o "$out/bad.png"
awk -F, -v OFS=, 'NR == 5 { $10 = "1.2.3" } { print }' "$csv" >"$out/bad-number.csv" ||
  fail "csv-bad-number: cannot derive a bad file from $csv"
check csv-bad-number 2 "bad-number.csv" "line 5" "column 'residual'" "1.2.3" -- "$bin" plot \
  "$out/bad-number.csv" -o "$out/bad.png"
printf 't,residual\n0,0.1\n0.1,0.2\n' >"$out/residual-only.csv"
check csv-lacks-columns 2 "levels" "x1" -- "$bin" plot "$out/residual-only.csv" -o "$out/bad.png"
check window-without-samples 2 "from" "no samples" -- "$bin" plot "$csv" -o "$out/bad.png" \
  --from 500 --to 600
check csv-residual-only 0 -- "$bin" plot "$out/residual-only.csv" -o "$out/residual-only.png" \
  --panels residual --width 320 --height 240
check_png csv-residual-only-png "$out/residual-only.png" 1000 320 240

# Plot options of `run` need --png; refused before the scenario runs.
check run-plot-flag-without-png 2 "--png" -- "$bin" run "$scenario" --panels levels
check run-bad-plot-flag 2 "--width" -- "$bin" run "$scenario" --png "$out/bad.png" --width 10

echo "cli.plot: $passed passed, $failures failed"
[ "$failures" -eq 0 ]
