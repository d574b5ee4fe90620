#!/usr/bin/env bash
# Load benchmark of `tubeguard serve`: HTTP throughput with many real-time sessions, and the
# largest number of real-time (pace 1) sessions the machine steps without missing its pace.
#
#   tests/bench/server/load.sh [TUBEGUARD_BINARY]        (default build/tubeguard)
#
# Environment (all optional):
#   SESSIONS=50        sessions for the HTTP load phase
#   WRK_SECONDS=20     length of the wrk run
#   WRK_THREADS=2 WRK_CONNECTIONS=50
#   SETTLE_SECONDS=5   wait after creating sessions, before measuring
#   RAMP_START=25 RAMP_STEP=25 RAMP_MAX=400   coarse ramp of session counts
#   RAMP_SECONDS=20    measuring window of each ramp stage
#   REFINE_STEP=5      after the coarse ramp, refine between the last good and first bad count
#   RETRIES=1          a stage that misses steps is run again (up to this many times) before it
#                      counts as failed: other load on the machine must not decide the figure
#   ATTACK_START=50    start of the paper's sensor ramp attack on tank 1 (plant seconds)
#   X0="0,0"           the sessions' initial levels: empty tanks (the default) puts every stage
#                      in the filling transient, 3 to 4 Ipopt iterations a step; "0.8,0.8" starts
#                      them at the setpoint, the steady state (1 iteration) a long-lived session
#                      spends most of its life in
#   METHOD=            controller.solver.method of the sessions: ipopt (the default) or stagewise
#   SERVER_THREADS=2   --threads of the server (HTTP I/O threads)
#   STEPPERS=          --steppers of the server (threads that run the solves; default: the
#                      server's own, one per core)
#
# Everything talks to 127.0.0.1 only. The server listens on an ephemeral port and is killed on
# exit. Every loop is bounded in count and in time.
set -euo pipefail

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/../../.." && pwd)
bin=${1:-$root/build/tubeguard}
SESSIONS=${SESSIONS:-50}
WRK_SECONDS=${WRK_SECONDS:-20}
WRK_THREADS=${WRK_THREADS:-2}
WRK_CONNECTIONS=${WRK_CONNECTIONS:-50}
SETTLE_SECONDS=${SETTLE_SECONDS:-5}
RAMP_START=${RAMP_START:-25}
RAMP_STEP=${RAMP_STEP:-25}
RAMP_MAX=${RAMP_MAX:-400}
RAMP_SECONDS=${RAMP_SECONDS:-20}
REFINE_STEP=${REFINE_STEP:-5}
RETRIES=${RETRIES:-1}
ATTACK_START=${ATTACK_START:-50}
X0=${X0:-0,0}
METHOD=${METHOD:-}
[[ -z $METHOD || $METHOD =~ ^(ipopt|stagewise)$ ]] || { echo "load.sh: METHOD is ipopt or stagewise" >&2; exit 2; }
[[ $X0 =~ ^[0-9.]+,[0-9.]+$ ]] || { echo "load.sh: X0 must be two levels, e.g. 0.8,0.8" >&2; exit 2; }
SERVER_THREADS=${SERVER_THREADS:-2}
STEPPERS=${STEPPERS:-}
MAX_STAGES=24  # hard bound on ramp + refine stages, whatever the settings

[[ -x $bin ]] || { echo "load.sh: no executable at $bin (build it first)" >&2; exit 2; }
for tool in curl awk; do
  command -v "$tool" >/dev/null || { echo "load.sh: $tool is required" >&2; exit 2; }
done

# (a) wrk, from Debian's package if missing.
if ! command -v wrk >/dev/null; then
  echo "== installing wrk (apt-get)"
  sudo_=""
  [[ $(id -u) -eq 0 ]] || sudo_="sudo"
  $sudo_ apt-get install -y wrk >/dev/null 2>&1 ||
    { $sudo_ apt-get update >/dev/null && $sudo_ apt-get install -y wrk >/dev/null; }
  command -v wrk >/dev/null || { echo "load.sh: could not install wrk" >&2; exit 2; }
fi

tmp=$(mktemp -d)
server_pid=""
cleanup() {
  if [[ -n $server_pid ]] && kill -0 "$server_pid" 2>/dev/null; then
    kill -TERM "$server_pid" 2>/dev/null || true
    for _ in $(seq 1 50); do kill -0 "$server_pid" 2>/dev/null || break; sleep 0.1; done
    kill -KILL "$server_pid" 2>/dev/null || true
    wait "$server_pid" 2>/dev/null || true
  fi
  rm -rf "$tmp"
}
trap cleanup EXIT
trap 'exit 130' INT TERM

# (b) The server, on an ephemeral loopback port, read back from its start-up line.
max_sessions=$(( (RAMP_MAX > SESSIONS ? RAMP_MAX : SESSIONS) + 16 ))
stepper_args=()
[[ -n $STEPPERS ]] && stepper_args=(--steppers "$STEPPERS")
"$bin" serve --listen 127.0.0.1:0 --threads "$SERVER_THREADS" --max-sessions "$max_sessions" \
  "${stepper_args[@]}" 2>"$tmp/server.log" &
server_pid=$!
port=""
for _ in $(seq 1 100); do  # at most 10 s
  port=$(sed -n 's#.*listening on http://127\.0\.0\.1:\([0-9]*\).*#\1#p' "$tmp/server.log")
  [[ -n $port ]] && break
  kill -0 "$server_pid" 2>/dev/null || break
  sleep 0.1
done
if [[ -z $port ]]; then
  echo "load.sh: the server did not start:" >&2
  cat "$tmp/server.log" >&2
  exit 1
fi
base="http://127.0.0.1:$port"
curl_() { curl -sS --max-time 10 "$@"; }
curl_ -f "$base/v1/health" >/dev/null
steppers=$(sed -n 's#.*listening on .* steppers=\([0-9]*\).*#\1#p' "$tmp/server.log")
echo "== server $bin (pid $server_pid) on $base, $SERVER_THREADS HTTP threads, ${steppers:-?} steppers, $(nproc) CPUs"

# The coupled tanks with their defaults, sensor noise, the paper's sensor attack on tank 1;
# real time, open-ended (no duration). Each session has its own noise seed.
scenario() {
  printf '{"name":"bench-%s","noise":{"sensor_std":[0.002,0.002],"seed":%s},' "$1" "$1"
  printf '"plant":{"model":"coupled_tanks","x0":[%s]},' "$X0"
  [[ -z $METHOD ]] || printf '"controller":{"solver":{"method":"%s"}},' "$METHOD"
  printf '"attacks":[{"channel":"sensor","index":0,"start":%s,"end":null,' "$ATTACK_START"
  printf '"profile":{"type":"ramp","slope":-0.02,"limit":-0.3}}],"pace":1}'
}

ids=()
create_sessions() {  # create_sessions N: appends N new session ids to ids[]
  local n=$1 i out id
  for ((i = 1; i <= n; i++)); do
    out=$(curl_ -H 'Content-Type: application/json' --data "$(scenario "$(( ${#ids[@]} + 1 ))")" \
      -w '\n%{http_code}' "$base/v1/sessions")
    if [[ ${out##*$'\n'} != 201 ]]; then
      echo "load.sh: creating a session failed: $out" >&2
      exit 1
    fi
    id=$(grep -o '"id":"[0-9a-f]*"' <<<"$out" | head -1 | cut -d'"' -f4)
    ids+=("$id")
  done
}
delete_sessions() {
  local id
  for id in "${ids[@]}"; do curl_ -X DELETE "$base/v1/sessions/$id" >/dev/null || true; done
  ids=()
}

metric() {  # metric NAME: a sample of /metrics (0 if absent)
  curl_ "$base/metrics" | awk -v n="$1" '$1 == n { v = $2 } END { print v == "" ? 0 : v }'
}
snapshot() {  # snapshot: "missed steps solve_sum solve_count" now
  curl_ "$base/metrics" | awk '
    $1 == "tubeguard_missed_steps_total" { m = $2 }
    $1 == "tubeguard_steps_total" { s = $2 }
    $1 == "tubeguard_solve_seconds_sum" { ss = $2 }
    $1 == "tubeguard_solve_seconds_count" { sc = $2 }
    END { printf "%d %d %.9f %d\n", m, s, ss, sc }'
}
now() { date +%s.%N; }

# measure N SECONDS: fills stage_* with missed steps, steps/s, expected steps/s and mean solve.
measure() {
  local n=$1 secs=$2 t0 t1 m0 s0 ss0 sc0 m1 s1 ss1 sc1
  read -r m0 s0 ss0 sc0 < <(snapshot)
  t0=$(now)
  sleep "$secs"
  read -r m1 s1 ss1 sc1 < <(snapshot)
  t1=$(now)
  stage_missed=$(( m1 - m0 ))
  stage_rate=$(awk -v a="$s0" -v b="$s1" -v t0="$t0" -v t1="$t1" 'BEGIN { printf "%.1f", (b - a) / (t1 - t0) }')
  stage_expected=$(( n * 10 ))  # dt = 0.1 s, pace 1
  stage_solve_ms=$(awk -v a="$ss0" -v b="$ss1" -v c="$sc0" -v d="$sc1" \
    'BEGIN { printf "%.2f", ((d > c) ? 1000 * (b - a) / (d - c) : 0) }')
}

# (c) SESSIONS real-time sessions.
echo "== creating $SESSIONS real-time sessions (pace 1, dt 0.1 s, attack from t = $ATTACK_START s)"
create_sessions "$SESSIONS"
first=${ids[0]}
sleep "$SETTLE_SECONDS"
measure "$SESSIONS" 5
pre_missed=$stage_missed pre_rate=$stage_rate pre_solve=$stage_solve_ms
echo "   before wrk (5 s): steps/s $pre_rate of $stage_expected needed, missed $pre_missed, mean solve $pre_solve ms"

# (d) HTTP load on one session's resource.
echo "== wrk -t$WRK_THREADS -c$WRK_CONNECTIONS -d${WRK_SECONDS}s --latency GET /v1/sessions/$first"
read -r m0 s0 _ _ < <(snapshot)
timeout $(( WRK_SECONDS + 30 )) wrk -t"$WRK_THREADS" -c"$WRK_CONNECTIONS" -d"${WRK_SECONDS}s" \
  --latency "$base/v1/sessions/$first" >"$tmp/wrk.txt" 2>&1 || true
read -r m1 s1 _ _ < <(snapshot)
sed 's/^/   /' "$tmp/wrk.txt"
rps=$(awk '$1 == "Requests/sec:" { print $2 }' "$tmp/wrk.txt")
p50=$(awk '$1 == "50%" { print $2 }' "$tmp/wrk.txt")
p99=$(awk '$1 == "99%" { print $2 }' "$tmp/wrk.txt")
errors=$(awk '/Non-2xx|Socket errors/ { print }' "$tmp/wrk.txt" | tr '\n' ' ')
wrk_missed=$(( m1 - m0 ))
wrk_rate=$(awk -v a="$s0" -v b="$s1" -v t="$WRK_SECONDS" 'BEGIN { printf "%.1f", (b - a) / t }')

# (e) Did any session miss its pace?
missed_total=$(metric tubeguard_missed_steps_total)
steps_total=$(metric tubeguard_steps_total)
echo "== /metrics after the HTTP load: tubeguard_missed_steps_total $missed_total," \
  "tubeguard_steps_total $steps_total"
echo "   during wrk: steps/s $wrk_rate of $(( SESSIONS * 10 )) needed, missed $wrk_missed"
delete_sessions
sleep 2

# (f) Ramp: the largest count of real-time sessions with no missed step over RAMP_SECONDS.
saturated=""  # the largest steps/s of a stage that could not keep up: the stepper's throughput
stage_once() {  # stage_once N: prints one line, sets stage_ok
  local n=$1
  create_sessions "$n"
  sleep 3  # first steps and start-up transients out of the window
  measure "$n" "$RAMP_SECONDS"
  delete_sessions
  stage_ok=0
  [[ $stage_missed -eq 0 ]] && stage_ok=1
  printf '   %4d sessions: steps/s %7s of %5d needed, missed %6d, mean solve %6s ms  %s\n' \
    "$n" "$stage_rate" "$stage_expected" "$stage_missed" "$stage_solve_ms" \
    "$([[ $stage_ok -eq 1 ]] && echo ok || echo MISSED)"
  stage_log+=("$n $stage_rate $stage_expected $stage_missed $stage_solve_ms")
  if [[ $stage_ok -eq 0 ]]; then
    saturated=$(awk -v a="${saturated:-0}" -v b="$stage_rate" 'BEGIN { print (b > a) ? b : a }')
  fi
  sleep 2
}
stage() {  # stage N: stage_once, run again up to RETRIES times while it misses steps
  local try
  stage_once "$1"
  for ((try = 1; try <= RETRIES && stage_ok == 0; try++)); do
    echo "        (again, to tell overload from other load on the machine)"
    stage_once "$1"
  done
}
echo "== ramp: $RAMP_START, $((RAMP_START + RAMP_STEP)), ... up to $RAMP_MAX sessions," \
  "${RAMP_SECONDS}s each"
stage_log=()
stages=0
good=0
bad=""
for ((n = RAMP_START; n <= RAMP_MAX && stages < MAX_STAGES; n += RAMP_STEP)); do
  stage "$n"
  stages=$((stages + 1))
  if [[ $stage_ok -eq 1 ]]; then good=$n; else bad=$n; break; fi
done
if [[ -n $bad && $REFINE_STEP -gt 0 ]]; then
  echo "== refining between $good and $bad"
  for ((n = good + REFINE_STEP; n < bad && stages < MAX_STAGES; n += REFINE_STEP)); do
    stage "$n"
    stages=$((stages + 1))
    if [[ $stage_ok -eq 1 ]]; then good=$n; else bad=$n; break; fi
  done
fi

cat <<SUMMARY

==================== tubeguard server load summary ====================
machine                 $(nproc) CPUs, $(uname -sr)
server                  $bin, --threads $SERVER_THREADS, ${steppers:-?} stepper threads
scenario                coupled tanks from x0 = (${X0}), noise 0.002, sensor ramp on tank 1 from t = ${ATTACK_START} s,
                        pace 1 (dt 0.1 s: 10 steps/s per session), open-ended, solver ${METHOD:-ipopt}
HTTP load               wrk -t$WRK_THREADS -c$WRK_CONNECTIONS -d${WRK_SECONDS}s GET /v1/sessions/{id}
                        with $SESSIONS sessions live
  requests/s            ${rps:-?}
  latency p50 / p99     ${p50:-?} / ${p99:-?}
  errors                ${errors:-none}
pace at $SESSIONS sessions
  steps/s (needed $(( SESSIONS * 10 )))  ${pre_rate} before wrk, ${wrk_rate} during wrk
  missed steps          ${pre_missed} in 5 s before wrk, ${wrk_missed} during wrk
  /metrics totals       tubeguard_missed_steps_total ${missed_total}, tubeguard_steps_total ${steps_total}
  verdict               $( [[ $((pre_missed + wrk_missed)) -eq 0 ]] && echo "no session missed its pace" || echo "sessions missed their pace" )
real-time capacity      ${good} sessions with no missed step over ${RAMP_SECONDS}s$( [[ -n $bad ]] && echo ", ${bad} missed" || echo " (the largest tried)")
  steppers' throughput  ${saturated:-not reached} steps/s when overloaded$( [[ -n $saturated ]] && awk -v r="$saturated" 'BEGIN { printf " (= %d sessions at 10 steps/s)", r / 10 }')
  mean solve by stage   $(for l in "${stage_log[@]}"; do read -r a _ _ _ e <<<"$l"; printf '%s:%sms ' "$a" "$e"; done)
========================================================================
SUMMARY
