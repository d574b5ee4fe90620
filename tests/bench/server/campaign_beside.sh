#!/usr/bin/env bash
# Do live sessions keep real time beside a campaign? Steps that start more than a period late
# (tubeguard_missed_steps_total) over a window without a campaign, then over a window while a
# long campaign runs at the service's defaults (nice 19, giving way while a stepper steps).
#
#   tests/bench/server/campaign_beside.sh [TUBEGUARD_BINARY]     (default build/tubeguard)
#
# Environment: WINDOW=20 (seconds per window), FAST=1 sessions at pace 10, SLOW=20 at pace 1,
# WINDOWS=2 (window pairs). Prints one line per window. Loopback only; the server is killed on exit.
set -euo pipefail

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/../../.." && pwd)
bin=${1:-$root/build/tubeguard}
WINDOW=${WINDOW:-20}
FAST=${FAST:-1}
SLOW=${SLOW:-20}
WINDOWS=${WINDOWS:-2}
[[ -x $bin ]] || { echo "campaign_beside.sh: no executable at $bin" >&2; exit 2; }

# shellcheck source=serve.sh
source "$root/tests/bench/server/serve.sh"
start_server "$bin" --no-state
post() { curl -sS --max-time 30 -H 'Content-Type: application/json' --data "$2" "$base$1"; }
missed() { curl -sS --max-time 10 "$base/metrics" | awk '/^tubeguard_missed_steps_total/ {print $2}'; }

session() {  # session SEED PACE: the paper's sensor attack, open-ended
  printf '{"name":"beside-%s","plant":{"model":"coupled_tanks","x0":[0.8,0.8]},' "$1"
  printf '"noise":{"sensor_std":[0.002,0.002],"seed":%s},' "$1"
  printf '"attacks":[{"channel":"sensor","index":0,"start":50,"end":null,'
  printf '"profile":{"type":"ramp","slope":-0.02,"limit":-0.3}}],"pace":%s}' "$2"
}
for i in $(seq 1 "$FAST"); do post /v1/sessions "$(session "$i" 10)" >/dev/null; done
for i in $(seq 1 "$SLOW"); do post /v1/sessions "$(session "$((100 + i))" 1)" >/dev/null; done
sleep 5  # past the first solves

campaign=$(sed 's/"count": 3/"count": 2000/' "$root/tests/campaigns/small.json" |
  sed 's/"controller.tube.radius": \[0.01, 0.02\]/"controller.tube.radius": [0.01]/')
echo "== $FAST session(s) at pace 10 and $SLOW at pace 1 on $(nproc) CPUs, windows of $WINDOW s"
for w in $(seq 1 "$WINDOWS"); do
  a=$(missed); sleep "$WINDOW"; b=$(missed)
  echo "window $w without a campaign: missed steps $((b - a))"
  id=$(post /v1/campaigns "$campaign" | sed -n 's/.*"id":"\([^"]*\)".*/\1/p')
  [[ -n $id ]] || { echo "campaign_beside.sh: the campaign was refused" >&2; exit 1; }
  sleep 2
  a=$(missed); sleep "$WINDOW"; b=$(missed)
  done_runs=$(curl -sS "$base/v1/campaigns/$id" | sed -n 's/.*"runs_done":\([0-9]*\).*/\1/p')
  echo "window $w with a campaign:    missed steps $((b - a)) (campaign runs done: $done_runs)"
  curl -sS -X DELETE "$base/v1/campaigns/$id" >/dev/null
  sleep 2
done
