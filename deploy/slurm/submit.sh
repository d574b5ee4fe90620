#!/usr/bin/env bash
# Runs a tubeguard campaign on a Slurm cluster: an array job of TASKS shards (default 4), then the
# merge, which starts only once every shard has succeeded (afterok; a failed shard cancels it).
#   deploy/slurm/submit.sh CAMPAIGN.json OUT [TASKS]
# After a failure, the same command again: the shards resume (--resume), so the runs already
# recorded are kept and only the missing ones run. (Resubmitting one task by hand with
# --array=I would make it shard I of 1: keep TASKS and the whole array.)
# OUT must be on a file system every node sees; the result is OUT/merged, the shards'
# logs OUT/logs/. Prints "array ID" and "merge ID", one a line (follow them with squeue or
# scontrol show job ID). Environment: TUBEGUARD, the binary as the nodes find it (default
# tubeguard on PATH); CPUS_PER_TASK, the threads per shard (default 1); SBATCH_PARTITION,
# SBATCH_TIMELIMIT and sbatch's other input variables apply to both jobs.
set -euo pipefail

if [ $# -lt 2 ] || [ $# -gt 3 ]; then
  echo "usage: $0 CAMPAIGN.json OUT [TASKS]" >&2
  exit 2
fi
here=$(cd "$(dirname "$0")" && pwd)
# The jobs may start in another directory: absolute paths.
campaign=$(realpath "$1")
mkdir -p "$2/logs"
out=$(realpath "$2")
tasks=${3:-4}
cpus=${CPUS_PER_TASK:-1}
case "$tasks$cpus" in
  *[!0-9]*) echo "$0: TASKS and CPUS_PER_TASK must be positive integers" >&2; exit 2 ;;
esac
if [ "$tasks" -lt 1 ] || [ "$cpus" -lt 1 ]; then
  echo "$0: TASKS and CPUS_PER_TASK must be positive integers" >&2
  exit 2
fi
[ -r "$campaign" ] || { echo "$0: cannot read $1" >&2; exit 2; }
export TUBEGUARD=${TUBEGUARD:-tubeguard}

# --parsable prints "ID" or "ID;CLUSTER".
array=$(sbatch --parsable --array="0-$((tasks - 1))" --cpus-per-task="$cpus" \
  --output="$out/logs/shard-%a.out" "$here/campaign-array.sbatch" "$campaign" "$out")
array=${array%%;*}
merge=$(sbatch --parsable --dependency="afterok:$array" --kill-on-invalid-dep=yes \
  --output="$out/logs/merge.out" "$here/campaign-merge.sbatch" "$out")
merge=${merge%%;*}
echo "array $array"
echo "merge $merge"
