#!/usr/bin/env bash
# One shard of a tubeguard campaign per array task: task I of N runs the campaign's runs of shard
# I/N into OUT/shard-I (campaign.json and runs/ only; `campaign-merge.sbatch` makes the rest).
#   sbatch --array=0-3 [--cpus-per-task=C] campaign-array.sbatch CAMPAIGN.json OUT
# submit.sh submits this and the merge together. The binary is $TUBEGUARD (default: tubeguard on
# PATH); sbatch passes the submitting shell's environment on. A task's solves run on
# --cpus-per-task threads (1 without it). --resume: a task Slurm requeues (node failure,
# preemption) keeps the runs its shard already recorded, and a fresh shard folder is simply made.
#SBATCH --job-name=tubeguard-campaign
#SBATCH --ntasks=1
set -euo pipefail

if [ $# -ne 2 ]; then
  echo "usage: sbatch --array=0-(N-1) campaign-array.sbatch CAMPAIGN.json OUT" >&2
  exit 2
fi
if [ -z "${SLURM_ARRAY_TASK_ID:-}" ] || [ -z "${SLURM_ARRAY_TASK_COUNT:-}" ]; then
  echo "campaign-array.sbatch: not an array task (submit with sbatch --array=0-(N-1))" >&2
  exit 2
fi
campaign=$1
out=$2
exec "${TUBEGUARD:-tubeguard}" campaign "$campaign" \
  --shard "$SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT" \
  --out "$out/shard-$SLURM_ARRAY_TASK_ID" --jobs "${SLURM_CPUS_PER_TASK:-1}" --resume --quiet
