#!/usr/bin/env bash
# `tubeguard campaign` as a command: the same output bytes for any --jobs, for shards merged and
# for a campaign killed part-way and resumed; a run is what `tubeguard run` runs; bad documents,
# folders and merges exit 2 with the reason.
set -u
bin=$(cd "$(dirname "$1")" && pwd)/$(basename "$1")
campaign=$(cd "$(dirname "$2")" && pwd)/$(basename "$2")  # tests/campaigns/small.json
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
failures=0
passed=0
outputs=(campaign.json runs.csv summary.csv summary.json)

fail() {
  echo "FAIL $1"
  failures=$((failures + 1))
}
ok() { passed=$((passed + 1)); }

same_outputs() {  # same_outputs NAME DIR_A DIR_B: every deterministic file, byte for byte
  local f
  for f in "${outputs[@]}" $(cd "$2" && ls figures/*.png 2>/dev/null); do
    if ! cmp -s "$2/$f" "$3/$f"; then
      fail "$1: $f differs between $2 and $3"
      return
    fi
  done
  ok
}

expect_status() {  # expect_status NAME WANT PATTERN -- COMMAND...
  local name=$1 want=$2 pattern=$3
  shift 4
  "$@" >"$work/out" 2>"$work/err"
  local got=$?
  if [ "$got" != "$want" ]; then
    fail "$name: exit $got, expected $want"
    sed 's/^/    /' "$work/err"
  elif ! grep -qF -- "$pattern" "$work/err"; then
    fail "$name: stderr lacks '$pattern':"
    sed 's/^/    /' "$work/err"
  else
    ok
  fi
}

"$bin" campaign "$campaign" --out "$work/j1" --jobs 1 --quiet || fail "jobs 1: exit $?"
"$bin" campaign "$campaign" --out "$work/j2" --jobs 2 --quiet || fail "jobs 2: exit $?"
same_outputs "--jobs 1 and 2" "$work/j1" "$work/j2"
runs=$(($(wc -l <"$work/j1/runs.csv") - 1))
[ "$runs" = 6 ] && ok || fail "runs.csv has $runs rows, expected 6"
[ "$(ls "$work/j1/runs" | wc -l)" = 6 ] && ok || fail "runs/ lacks records"

# Three shards, merged, and the merge again from a folder it already filled.
for i in 0 1 2; do
  "$bin" campaign "$campaign" --out "$work/s$i" --shard "$i/3" --quiet || fail "shard $i: exit $?"
done
[ ! -e "$work/s0/runs.csv" ] && ok || fail "a shard wrote the summary"
[ "$(ls "$work/s1/runs" | wc -l)" = 2 ] && ok || fail "shard 1 does not hold 2 runs"
"$bin" campaign merge "$work/s0" "$work/s1" "$work/s2" --out "$work/m" || fail "merge: exit $?"
same_outputs "shards merged" "$work/j1" "$work/m"
expect_status "merge of two shards of three" 2 "is missing (run 2 of 6" -- \
  "$bin" campaign merge "$work/s0" "$work/s1" --out "$work/m2"

# Killed part-way (SIGKILL once two records are written), then resumed: the records written
# are kept, the rest run, the output is the same.
"$bin" campaign "$campaign" --out "$work/k" --jobs 1 --quiet &
pid=$!
for _ in $(seq 1 6000); do
  [ "$(ls "$work/k/runs" 2>/dev/null | grep -c '\.json$')" -ge 2 ] && break
  kill -0 "$pid" 2>/dev/null || break
  sleep 0.01
done
kill -9 "$pid" 2>/dev/null
wait "$pid" 2>/dev/null
kept=$(ls "$work/k/runs" | grep -c '\.json$')
first=$(cksum <"$work/k/runs/00000000.json")
expect_status "the same folder again without --resume" 2 "--resume" -- \
  "$bin" campaign "$campaign" --out "$work/k" --quiet
"$bin" campaign "$campaign" --out "$work/k" --resume --quiet || fail "resume: exit $?"
same_outputs "killed after $kept runs and resumed" "$work/j1" "$work/k"
[ "$(cksum <"$work/k/runs/00000000.json")" = "$first" ] && ok || fail "resume redid run 0"

# A run is the scenario `tubeguard run` runs: a random run's result against its runs.csv row.
k=$((RANDOM % runs))
"$bin" campaign "$campaign" --print-run "$k" >"$work/run.json" || fail "--print-run: exit $?"
"$bin" run "$work/run.json" --quiet >"$work/result.json" 2>/dev/null
row=$(awk -F, -v k="$k" 'NR == k + 2' "$work/j1/runs.csv")
want_first=$(echo "$row" | cut -d, -f4)
got_first=$(grep -m1 '^  "first_alarm"' "$work/result.json" | sed 's/.*: *\([^,]*\),*/\1/')
# As numbers: the result writes 26.0 where the CSV writes 26.
[ -n "$want_first" ] && awk -v a="$want_first" -v b="$got_first" 'BEGIN { exit !(a + 0 == b + 0) }' && ok ||
  fail "run $k: first alarm $got_first from tubeguard run, $want_first in runs.csv"

# Bad documents name their field; bad folders and options say why.
printf '{"name": "x", "base": {"name": "b", "duration": 1}, "seeds": {"from": 1, "count": 0}}' \
  >"$work/bad.json"
expect_status "bad seeds" 2 "seeds.count" -- "$bin" campaign "$work/bad.json" --out "$work/b"
printf '{"name": "x", "base": "nowhere.json"}' >"$work/nobase.json"
expect_status "missing base file" 2 "base: cannot open" -- \
  "$bin" campaign "$work/nobase.json" --out "$work/b"
printf '{"name": "x", "base": {"name": "b", "duration": 1}, "grid": {"controller.tube.radius": [0]}}' \
  >"$work/badgrid.json"
expect_status "bad grid value" 2 'grid["controller.tube.radius"][0]' -- \
  "$bin" campaign "$work/badgrid.json" --out "$work/b"
expect_status "bad shard" 2 "--shard needs I/N" -- \
  "$bin" campaign "$campaign" --out "$work/b" --shard 3/3
# Without --out: the file's name without .json, in the current folder.
(cd "$work" && "$bin" campaign "$campaign" --quiet --jobs 2) || fail "no --out: exit $?"
same_outputs "the default folder" "$work/j1" "$work/$(basename "$campaign" .json)"
expect_status "the default folder again" 2 "--resume" -- \
  bash -c 'cd "$1" && "$2" campaign "$3" --quiet' _ "$work" "$bin" "$campaign"
sed -i 's/"small"/"other"/' "$work/j2/campaign.json"
expect_status "merge of another campaign" 2 "another campaign" -- \
  "$bin" campaign merge "$work/j2" "$work/s0" --out "$work/m3"

echo "$passed passed, $failures failed"
[ "$failures" = 0 ]
