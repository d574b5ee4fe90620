#!/usr/bin/env bash
# deploy/slurm/ on a real single-node Slurm cluster: munged, slurmctld and slurmd run as this
# test's own processes (own key, socket, ports and state in a scratch folder; no systemd), the
# small campaign goes through submit.sh as a 3-task array job and its dependent merge, and the
# merged output must be byte-identical to a local `tubeguard campaign` of the same document
# (campaign.json, runs.csv, summary.csv, summary.json, every figure). The shards must split the
# runs between them, each run in exactly one, and a second submission to the same folder must
# redo no run and merge the same bytes. Needs root (slurmd runs the jobs as root here).
#   slurm_test.sh TUBEGUARD [SOURCE_DIR]
set -euo pipefail
export LC_ALL=C
bin=$(realpath "$1")
root=$(realpath "${2:-$(dirname "$0")/../..}")
campaign=$root/tests/campaigns/slurm-small.json
tasks=3

fail() {
  echo "FAIL: $*" >&2
  exit 1
}

if [ "$(id -u)" -ne 0 ]; then
  echo "SKIP: slurmd runs the jobs as root here; run as root" >&2
  exit 77
fi
for tool in munged munge unmunge slurmctld slurmd sbatch scontrol sinfo squeue scancel; do
  command -v "$tool" >/dev/null ||
    fail "$tool not found: run deploy/install-deps.sh (slurmctld slurmd slurm-client munge)"
done

work=$(mktemp -d /tmp/tubeguard-slurm.XXXXXX)
pids=()   # the daemons, in start order
submitted=()   # the job ids, until they are done
passed=0
stop_all() {
  local status=$? i
  if [ ${#submitted[@]} -gt 0 ]; then
    scancel "${submitted[@]}" 2>/dev/null || true
    # Let slurmd reap the jobs' steps before it goes.
    for ((i = 0; i < 50; i++)); do
      [ -z "$(squeue -h -o %i 2>/dev/null)" ] && break
      sleep 0.2
    done
  fi
  for ((i = ${#pids[@]} - 1; i >= 0; i--)); do kill "${pids[i]}" 2>/dev/null || true; done
  for pid in "${pids[@]}"; do wait "$pid" 2>/dev/null || true; done
  if [ "$status" -ne 0 ] && [ "$status" -ne 77 ]; then
    for log in "$work"/log/*.stderr.log "$work"/out/logs/*.out; do
      [ -f "$log" ] || continue
      echo "--- $log (last lines)" >&2
      tail -n 25 "$log" >&2
    done
  fi
  rm -rf "$work"
  exit "$status"
}
trap stop_all EXIT

mkdir -p "$work/munge" "$work/socket" "$work/log" "$work/state" "$work/spool" "$work/run"
# munged wants its key private and its socket's folders searchable by all.
chmod 0755 "$work" "$work/socket"
chmod 0700 "$work/munge"

# --- munge: its own key and socket, so a system munged (if any) is left alone.
if command -v mungekey >/dev/null; then
  mungekey --create --keyfile="$work/munge/munge.key"
else
  dd if=/dev/urandom of="$work/munge/munge.key" bs=1024 count=1 status=none
fi
chmod 0600 "$work/munge/munge.key"
socket=$work/socket/munge.socket
munged --foreground --key-file="$work/munge/munge.key" --socket="$socket" \
  --pid-file="$work/munge/munged.pid" --log-file="$work/log/munged.log" \
  --seed-file="$work/munge/munged.seed" 2>"$work/log/munged.stderr.log" &
pids+=($!)
for ((i = 0; i < 100; i++)); do
  munge -n -S "$socket" 2>/dev/null | unmunge -S "$socket" >/dev/null 2>&1 && break
  sleep 0.1
done
[ "$i" -lt 100 ] || fail "munged did not answer on $socket"
passed=$((passed + 1))

# --- two TCP ports no socket holds, below the ephemeral range.
used=" "
for f in /proc/net/tcp /proc/net/tcp6; do
  [ -r "$f" ] || continue
  while read -r _ local _; do
    [[ $local == *:* ]] && used+="$((16#${local##*:})) "
  done <"$f"
done
ports=()
for ((port = 20000 + $$ % 10000; ${#ports[@]} < 2 && port < 32000; port++)); do
  [[ $used == *" $port "* ]] || ports+=("$port")
done
[ ${#ports[@]} -eq 2 ] || fail "no free TCP ports found"

host=$(hostname -s)
export SLURM_CONF=$work/slurm.conf
cat >"$SLURM_CONF" <<EOF
ClusterName=tubeguard-test
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=${ports[0]}
SlurmdPort=${ports[1]}
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$socket
SlurmUser=root
SlurmdUser=root
StateSaveLocation=$work/state
SlurmdSpoolDir=$work/spool
SlurmctldPidFile=$work/run/slurmctld.pid
SlurmdPidFile=$work/run/slurmd.pid
SlurmctldLogFile=$work/log/slurmctld.log
SlurmdLogFile=$work/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
MpiDefault=none
MailProg=/bin/true
ReturnToService=2
MinJobAge=3600
NodeName=$host NodeAddr=127.0.0.1 CPUs=$(nproc) State=UNKNOWN
PartitionName=test Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF

# --- the cluster: the controller, then the node, both in the foreground as our children.
slurmctld -D -c -f "$SLURM_CONF" >"$work/log/slurmctld.stderr.log" 2>&1 &
pids+=($!)
slurmd -D -f "$SLURM_CONF" >"$work/log/slurmd.stderr.log" 2>&1 &
pids+=($!)
state=
for ((polls = 1; polls <= 300; polls++)); do
  state=$(sinfo -h -N -o %t 2>/dev/null || true)
  [ "$state" = idle ] && break
  for pid in "${pids[@]}"; do kill -0 "$pid" 2>/dev/null || fail "a daemon (pid $pid) exited"; done
  sleep 0.2
done
[ "$state" = idle ] || fail "node $host not idle after $((polls - 1)) polls (state '$state')"
echo "node $host idle after $polls sinfo polls"
passed=$((passed + 1))

# --- the campaign through submit.sh: the array, then the merge on afterok.
submit_and_wait() {
  local array merge merge_state last_end merge_start polls
  TUBEGUARD=$bin "$root/deploy/slurm/submit.sh" "$campaign" "$work/out" "$tasks" \
    >"$work/submitted" || fail "submit.sh failed"
  cat "$work/submitted"
  array=$(awk '$1 == "array" { print $2 }' "$work/submitted")
  merge=$(awk '$1 == "merge" { print $2 }' "$work/submitted")
  [[ $array =~ ^[0-9]+$ && $merge =~ ^[0-9]+$ ]] || fail "submit.sh printed no job ids"
  submitted=("$array" "$merge")
  for ((polls = 1; polls <= 6000; polls++)); do
    merge_state=$(scontrol show job -o "$merge" | grep -o 'JobState=[A-Z_]*' || true)
    case "$merge_state" in
      JobState=PENDING | JobState=CONFIGURING | JobState=RUNNING | JobState=COMPLETING) sleep 0.2 ;;
      *) break ;;
    esac
  done
  echo "merge job $merge: $merge_state after $polls scontrol polls"
  [ "$merge_state" = JobState=COMPLETED ] || fail "merge job $merge ended $merge_state"
  scontrol show job -o "$array" >"$work/array.txt"
  [ "$(grep -c . "$work/array.txt")" = "$tasks" ] || fail "array job $array has not $tasks tasks"
  [ "$(grep -c 'JobState=COMPLETED .*ExitCode=0:0' "$work/array.txt")" = "$tasks" ] ||
    fail "not every array task completed with status 0: $(cat "$work/array.txt")"
  # The dependency held: the merge started no earlier than the last shard ended (ISO times sort).
  last_end=$(grep -o 'EndTime=[0-9T:-]*' "$work/array.txt" | cut -d= -f2 | sort | tail -n1)
  merge_start=$(scontrol show job -o "$merge" | grep -o 'StartTime=[0-9T:-]*' | cut -d= -f2)
  [[ ! $merge_start < $last_end ]] || fail "merge started at $merge_start, a shard ended at $last_end"
  submitted=()
  passed=$((passed + 1))
}

same_as_local() {  # every deterministic byte of the merge against the local run
  local f png
  for f in campaign.json runs.csv summary.csv summary.json; do
    [ -s "$work/local/$f" ] || fail "local run wrote no $f"
    cmp "$work/local/$f" "$merged/$f" || fail "$f differs between the local run and the merge"
    passed=$((passed + 1))
  done
  [ -f "$merged/timings.csv" ] || fail "merge wrote no timings.csv"
  [[ -d $work/local/figures && -d $merged/figures ]] || fail "no figures/ folder"
  (cd "$work/local" && find figures -name '*.png' | sort) >"$work/figures.local"
  (cd "$merged" && find figures -name '*.png' | sort) >"$work/figures.merged"
  cmp "$work/figures.local" "$work/figures.merged" || fail "the figures differ in name"
  while read -r png; do
    cmp "$work/local/$png" "$merged/$png" || fail "$png differs between the local run and the merge"
    passed=$((passed + 1))
  done <"$work/figures.local"
}

submit_and_wait
"$bin" campaign "$campaign" --out "$work/local" --quiet || fail "local campaign run failed"
merged=$work/out/merged
same_as_local

# Submitted again to the same folder (what one does after a shard failed): the shards resume,
# find every run recorded and redo none; the merge writes the same bytes again.
(cd "$work/out" && cksum shard-*/runs/*.json) >"$work/records.first"
submit_and_wait
(cd "$work/out" && cksum shard-*/runs/*.json) >"$work/records.again"
cmp "$work/records.first" "$work/records.again" || fail "the second submission redid runs"
passed=$((passed + 1))
same_as_local

# Every run in exactly one shard, and the merge holding each.
(cd "$work/local/runs" && ls) >"$work/runs.local"
(cd "$merged/runs" && ls) >"$work/runs.merged"
for ((i = 0; i < tasks; i++)); do
  [ -d "$work/out/shard-$i/runs" ] || fail "shard $i wrote no runs/"
  (cd "$work/out/shard-$i/runs" && ls)
done | sort >"$work/runs.shards"
[ -s "$work/runs.local" ] || fail "local run wrote no runs/"
cmp "$work/runs.local" "$work/runs.merged" || fail "the merged runs/ differ in name from the local"
cmp "$work/runs.local" "$work/runs.shards" || fail "the shards' runs are not a split of the runs"
passed=$((passed + 1))

echo "slurm: $passed checks passed ($(grep -c . "$work/runs.local") runs in $tasks shards," \
  "$(grep -c . "$work/figures.local") figures)"
