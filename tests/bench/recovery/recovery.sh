#!/usr/bin/env bash
# How long a restart takes to bring back 256 sessions that are a day old (864,000 steps at 10 Hz
# each): the time to the "listening on" line, the time until the health check counts no session
# still recovering, and the state database's size. The state folder is made once by
# make_recovery_state (tests/bench/recovery/make_state.cpp; minutes: two sessions are really
# stepped for a day) and kept in CACHE; each measurement starts from a copy of it.
#
#   tests/bench/recovery/recovery.sh [BUILD_DIR] [CACHE]   (default build, BUILD_DIR/recovery-state)
#
# SESSIONS, STEPS and STEPPERS (default 256, 864000, one per core) change the figures' scale.
# Loopback only; the server is killed on exit.
set -euo pipefail

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/../../.." && pwd)
build=$(cd "${1:-$root/build}" && pwd)
cache=${2:-$build/recovery-state}
sessions=${SESSIONS:-256}
steps=${STEPS:-864000}
bin=$build/tubeguard
make_state=$build/tests/bench/make_recovery_state
for b in "$bin" "$make_state"; do
  [[ -x $b ]] || { echo "recovery.sh: no executable at $b (build tubeguard and make_recovery_state)" >&2; exit 2; }
done

if [[ ! -f $cache/tubeguard.db || $(cat "$cache/made" 2>/dev/null) != "$sessions $steps" ]]; then
  rm -rf "$cache"
  echo "making the state of $sessions sessions at step $steps in $cache ..." >&2
  "$make_state" "$cache" --sessions "$sessions" --steps "$steps" >&2
  echo "$sessions $steps" >"$cache/made"
fi

# The scratch folder and the server's cleanup (its start is timed here, so not start_server).
# shellcheck source=../server/serve.sh
source "$root/tests/bench/server/serve.sh"
cp -r "$cache" "$tmp/state"
db_bytes=$(stat -c %s "$tmp/state/tubeguard.db")
sync

steppers=()
[[ -n ${STEPPERS:-} ]] && steppers=(--steppers "$STEPPERS")
t0=$(date +%s.%N)
"$bin" serve --listen 127.0.0.1:0 --state-dir "$tmp/state" --log-format json "${steppers[@]}" \
  2>"$tmp/server.log" &
server_pid=$!
port=""
while [[ -z $port ]]; do
  kill -0 "$server_pid" 2>/dev/null || { cat "$tmp/server.log" >&2; exit 1; }
  port=$(sed -n 's#.*listening on http://127\.0\.0\.1:\([0-9]*\).*#\1#p' "$tmp/server.log")
  sleep 0.05
done
t_listen=$(date +%s.%N)
while :; do
  left=$(curl -s "http://127.0.0.1:$port/v1/health" |
    python3 -c 'import json, sys; print(json.load(sys.stdin)["recovering"])')
  [[ $left == 0 ]] && break
  sleep 0.1
done
t_back=$(date +%s.%N)
hwm=$(awk '/VmHWM/ {printf "%.0f", $2 / 1024}' "/proc/$server_pid/status")
summary=$(grep '"sessions recovered"' "$tmp/server.log")

python3 - "$t0" "$t_listen" "$t_back" "$db_bytes" "$hwm" "$summary" <<'PY'
import json, sys
t0, listen, back, db, hwm = (float(v) for v in sys.argv[1:6])
s = json.loads(sys.argv[6])
print(f"sessions:            {s['running']} running ({s['from_checkpoints']} from a checkpoint)")
print(f"listening after:     {listen - t0:.1f} s")
print(f"all back after:      {back - t0:.1f} s (the log's replay_ms: {s['replay_ms'] / 1000:.1f} s)")
print(f"steps replayed:      {s['replayed_steps']}")
print(f"state database:      {db / 1e6:.0f} MB ({db / 1e6 / max(s['running'], 1):.1f} MB a session)")
print(f"server memory (HWM): {hwm:.0f} MB")
PY
