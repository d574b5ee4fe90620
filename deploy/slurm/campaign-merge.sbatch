#!/usr/bin/env bash
# Merges the shards campaign-array.sbatch wrote under OUT into OUT/merged: campaign.json, runs/,
# runs.csv, summary.csv, summary.json, figures/ and timings.csv, the same bytes (but for the
# wall-clock timings and the runs/ files' solve times) as one local `tubeguard campaign` run.
#   sbatch --dependency=afterok:ARRAYJOBID campaign-merge.sbatch OUT
# submit.sh submits it that way. The binary is $TUBEGUARD (default: tubeguard on PATH).
#SBATCH --job-name=tubeguard-campaign-merge
#SBATCH --ntasks=1
set -euo pipefail

if [ $# -ne 1 ]; then
  echo "usage: sbatch campaign-merge.sbatch OUT" >&2
  exit 2
fi
out=$1
shopt -s nullglob
shards=("$out"/shard-*)
if [ ${#shards[@]} -eq 0 ]; then
  echo "campaign-merge.sbatch: no shard-* directories in $out" >&2
  exit 2
fi
exec "${TUBEGUARD:-tubeguard}" campaign merge "${shards[@]}" --out "$out/merged"
