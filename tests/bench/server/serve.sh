# Sourced by the server benchmarks: `start_server BIN ARGS...` starts `BIN serve --listen
# 127.0.0.1:0 ARGS...` with its log in $tmp/server.log, sets $server_pid and $base (its URL) once
# it has said where it listens (at most 10 s), and kills it on exit with the scratch folder $tmp.
tmp=$(mktemp -d)
server_pid=""
cleanup() {
  [[ -n $server_pid ]] && kill -KILL "$server_pid" 2>/dev/null || true
  wait 2>/dev/null || true
  rm -rf "$tmp"
}
trap cleanup EXIT

start_server() {
  local bin=$1 port=""
  shift
  "$bin" serve --listen 127.0.0.1:0 "$@" 2>"$tmp/server.log" &
  server_pid=$!
  for _ in $(seq 1 100); do
    port=$(sed -n 's#.*listening on http://127\.0\.0\.1:\([0-9]*\).*#\1#p' "$tmp/server.log")
    [[ -n $port ]] && break
    sleep 0.1
  done
  [[ -n $port ]] || { cat "$tmp/server.log" >&2; exit 1; }
  base="http://127.0.0.1:$port"
}
