#!/usr/bin/env bash
# tests/bench/external/external.sh BUILD_DIR [bench_external options]: starts `tubeguard serve`
# (one stepper per core; no state, or with STATE=1 a state folder of its own, where a measurement
# is answered once stored) on a free loopback port and runs bench_external against it.
set -euo pipefail
build=${1:?usage: external.sh BUILD_DIR [options]}
shift
log=$(mktemp)
state=$(mktemp -d)
if [ "${STATE:-0}" = 1 ]; then keep=(--state-dir "$state"); else keep=(--no-state); fi
"$build/tubeguard" serve --listen 127.0.0.1:0 "${keep[@]}" 2>"$log" &
server=$!
trap 'kill $server 2>/dev/null; wait $server 2>/dev/null; rm -rf "$log" "$state"' EXIT
port=
for _ in $(seq 1 600); do
  port=$(sed -n 's#.*listening on http://127\.0\.0\.1:\([0-9]*\).*#\1#p' "$log" | head -1)
  [ -n "$port" ] && break
  sleep 0.1
done
[ -n "$port" ] || { echo "the server did not listen" >&2; cat "$log" >&2; exit 1; }
nproc | xargs printf 'cores: %s\n'
"$build/tests/bench/bench_external" 127.0.0.1 "$port" "$@"
