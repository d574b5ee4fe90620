#!/usr/bin/env bash
# `tubeguard campaign FILE --samples`: the shipped dataset recipe's output is consistent with
# itself (dataset_check.py), a gzip'd dataset holds the same CSV bytes in the same gzip bytes for
# any --jobs and after a resume, a campaign over its size bound is refused before it runs.
# usage: dataset_test.sh TUBEGUARD PYTHON RECIPE SMALL_CAMPAIGN
set -u
bin=$1 python=$2 recipe=$3 small=$4
here=$(cd "$(dirname "$0")" && pwd)
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
failures=0

fail() {
  echo "FAIL $1"
  failures=$((failures + 1))
}

runs=$("$python" -c 'import json,sys
c = json.load(open(sys.argv[1])); n = len(c["seeds"]) if isinstance(c.get("seeds"), list) else c.get("seeds", {}).get("count", 1)
for v in c.get("grid", {}).values(): n *= len(v)
print(n)' "$recipe")

if "$bin" campaign "$recipe" --samples --quiet --out "$work/recipe" 2>"$work/err"; then
  "$python" "$here/dataset_check.py" "$work/recipe" "$runs" || fail "the recipe's dataset is not consistent"
else
  fail "the recipe did not run:"
  sed 's/^/    /' "$work/err"
fi

# gzip: the same bytes for one job and two, the CSV text that of the plain dataset.
"$bin" campaign "$small" --samples --quiet --out "$work/plain" || fail "small --samples"
"$bin" campaign "$small" --samples --samples-gzip --quiet --jobs 1 --out "$work/gz1" || fail "gz1"
"$bin" campaign "$small" --samples --samples-gzip --quiet --jobs 2 --out "$work/gz2" || fail "gz2"
for f in $(cd "$work/gz1" && ls samples/* labels.csv DATASET.md); do
  cmp -s "$work/gz1/$f" "$work/gz2/$f" || fail "$f differs between --jobs 1 and 2"
done
for f in $(cd "$work/plain/samples" && ls); do
  "$python" -c 'import gzip,sys; sys.stdout.buffer.write(gzip.open(sys.argv[1]).read())' \
    "$work/gz1/samples/$f.gz" | cmp -s - "$work/plain/samples/$f" || fail "samples/$f.gz is not $f"
done
cmp -s "$work/plain/labels.csv" "$work/gz1/labels.csv" || fail "labels.csv differs with gzip"
"$python" "$here/dataset_check.py" "$work/gz1" 6 || fail "the gzip'd dataset is not consistent"

# A resumed dataset writes a run's missing samples file again, the same bytes.
cp "$work/gz1/samples/00000003.csv.gz" "$work/kept"
rm "$work/gz1/samples/00000003.csv.gz" "$work/gz1/DATASET.md"
"$bin" campaign "$small" --samples --samples-gzip --quiet --resume --out "$work/gz1" || fail "resume"
cmp -s "$work/kept" "$work/gz1/samples/00000003.csv.gz" || fail "a resumed run's samples differ"
cmp -s "$work/gz1/DATASET.md" "$work/gz2/DATASET.md" || fail "a resumed dataset's DATASET.md differs"

# Shards merged: the same dataset.
"$bin" campaign "$small" --samples --quiet --shard 0/2 --out "$work/s0" || fail "shard 0"
"$bin" campaign "$small" --samples --quiet --shard 1/2 --out "$work/s1" || fail "shard 1"
"$bin" campaign merge "$work/s0" "$work/s1" --out "$work/merged" || fail "merge"
for f in $(cd "$work/plain" && ls samples/* labels.csv DATASET.md runs.csv); do
  cmp -s "$work/plain/$f" "$work/merged/$f" || fail "$f differs after a merge"
done

# Over the bound: refused before anything is written.
"$bin" campaign "$small" --samples --samples-limit 1000 --quiet --out "$work/big" 2>"$work/err"
status=$?
[ "$status" = 2 ] || fail "over --samples-limit: exit $status, expected 2"
grep -qF -- "--samples-limit" "$work/err" || fail "over --samples-limit: stderr says $(cat "$work/err")"
[ ! -e "$work/big" ] || fail "over --samples-limit: the folder was made"

# The dataset's options without --samples: a mistake, said so.
"$bin" campaign "$small" --samples-gzip --quiet --out "$work/nosamples" 2>"$work/err"
status=$?
[ "$status" = 2 ] || fail "--samples-gzip without --samples: exit $status, expected 2"
grep -qF -- "need --samples" "$work/err" || fail "--samples-gzip alone: stderr says $(cat "$work/err")"

if [ "$failures" -gt 0 ]; then
  echo "$failures failure(s)"
  exit 1
fi
echo "dataset: all passed"
