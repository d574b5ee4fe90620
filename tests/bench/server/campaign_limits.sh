#!/usr/bin/env bash
# What hostile campaign documents cost the service: each vector's answer, the server's memory
# high-water mark (VmHWM) after it, and the slowest /v1/health answer seen while it was checked
# and run (polled every 50 ms). The vectors put every campaign bound at its limit at once, on
# several connections.
#
#   tests/bench/server/campaign_limits.sh [TUBEGUARD_BINARY]     (default build/tubeguard)
#
# Needs python3 (to write the documents). Loopback only; the server is killed on exit.
set -euo pipefail

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/../../.." && pwd)
bin=${1:-$root/build/tubeguard}
[[ -x $bin ]] || { echo "campaign_limits.sh: no executable at $bin" >&2; exit 2; }

# shellcheck source=serve.sh
source "$root/tests/bench/server/serve.sh"
start_server "$bin" --state-dir "$tmp/state" --campaign-nice 0
hwm() { awk '/VmHWM/ {printf "%.0f MB", $2 / 1024}' "/proc/$server_pid/status"; }
rss() { awk '/VmRSS/ {printf "%.0f MB", $2 / 1024}' "/proc/$server_pid/status"; }

python3 - "$root/tests/campaigns/small.json" "$tmp" <<'PY'
import json, sys
small = json.load(open(sys.argv[1]))
out = sys.argv[2]
base = small["base"]
one_step = dict(base, duration=0.1)
def write(name, doc):
    json.dump(doc, open(f"{out}/{name}.json", "w"))
# The issue's vector: two 200 KB descriptions x 1000 radii, 255 swept thresholds, 1-step runs.
write("huge-values", {"name": "huge-values", "base": one_step,
      "grid": {"description": ["x" * 200000, "y" * 200000],
               "controller.tube.radius": [0.001 * (i + 1) for i in range(1000)]},
      "seeds": [1], "sweeps": {"primary": {"threshold": [0.01 * (i + 1) for i in range(255)]}}})
# 2000 points x 256 settings of 1-step runs.
write("wide", {"name": "wide", "base": one_step,
      "grid": {"controller.tube.radius": [0.0001 * (i + 1) for i in range(1000)],
               "detector.delta": [0.01, 0.02]},
      "seeds": [1], "sweeps": {"primary": {"threshold": [0.01 * (i + 1) for i in range(127)]},
                               "chi2": {"threshold": [float(i + 1) for i in range(127)]}}})
# At the limits: 2000 runs, 1 KiB grid values, as many settings as the output bound takes.
write("at-limits", {"name": "é" * 200, "base": one_step,
      "grid": {"description": ["d%04d" % i + "z" * 1010 for i in range(2)],
               "controller.tube.radius": [0.0001 * (i + 1) for i in range(1000)]},
      "seeds": [1], "sweeps": {"primary": {"threshold": [0.05, 0.2]}}})
# A base holding a 100,000-value series, over 2000 points; and the largest base the validation
# bound takes over 2000 points (~32 KB).
series = dict(base)
series["attacks"] = [dict(base["attacks"][0], profile={"type": "series", "values": [0.001] * 100000})]
points = {"controller.tube.radius": [0.0001 * (i + 1) for i in range(1000)],
          "detector.delta": [0.01, 0.02]}
write("series", {"name": "series", "base": series, "grid": points, "seeds": [1]})
mid = dict(one_step)
mid["attacks"] = [dict(base["attacks"][0], profile={"type": "series", "values": [0.001] * 5000})]
write("series-at-limit", {"name": "series-at-limit", "base": mid, "grid": points, "seeds": [1]})
PY

# Polls /v1/health every 50 ms in the background; the slowest answer goes to $tmp/health.
watch_health() {
  : >"$tmp/health.times"
  while [[ -f $tmp/watching ]]; do
    curl -sS -o /dev/null --max-time 30 -w '%{time_total}\n' "$base/v1/health" >>"$tmp/health.times" || true
    sleep 0.05
  done
}
vector() {  # vector NAME COPIES: COPIES concurrent POSTs of NAME, then the campaigns run out
  local name=$1 copies=$2 i
  touch "$tmp/watching"
  watch_health &
  local watcher=$!
  local posts=()
  for ((i = 0; i < copies; i++)); do
    curl -sS -o "$tmp/$name.$i.out" -w '%{http_code}\n' --max-time 600 \
      -H 'Content-Type: application/json' --data-binary "@$tmp/$name.json" "$base/v1/campaigns" \
      >"$tmp/$name.$i.code" &
    posts+=($!)
  done
  wait "${posts[@]}" 2>/dev/null || true
  # Until every campaign has ended (a guard of 10 minutes).
  for _ in $(seq 1 1200); do
    curl -sS "$base/v1/campaigns" | grep -q '"state":"\(queued\|running\)"' || break
    sleep 0.5
  done
  rm -f "$tmp/watching"
  wait "$watcher" 2>/dev/null || true
  local codes slowest bytes
  codes=$(cat "$tmp/$name".*.code | sort | uniq -c | awk '{printf "%s x%s ", $2, $1}')
  slowest=$(sort -g "$tmp/health.times" | tail -1)
  bytes=$( (du -sm "$tmp/state/campaigns" 2>/dev/null || echo 0) | cut -f1)
  printf '%-16s %-10s answers: %s| slowest health %.3f s | RSS %s, high-water %s | campaigns on disk %s MB\n' \
    "$name" "($copies)" "$codes" "${slowest:-0}" "$(rss)" "$(hwm)" "${bytes:-0}"
  head -c 300 "$tmp/$name.0.out"; echo
  for id in $(curl -sS "$base/v1/campaigns" | grep -o '"id":"c[0-9a-f]*"' | cut -d'"' -f4); do
    curl -sS -X DELETE "$base/v1/campaigns/$id" >/dev/null
  done
}

echo "== $bin on $(nproc) CPUs; at start: RSS $(rss)"
vector huge-values 2
vector wide 2
vector series 2
vector series-at-limit 4
vector at-limits 4
