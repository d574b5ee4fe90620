#!/usr/bin/env bash
# The main job: builds tubeguard and serves the JSON API on 127.0.0.1:8080 with the paper's
# demo session running (the sensor attack on tank 1, tube MPC + CUSUM, in real time).
# Extra arguments go to `tubeguard serve` (e.g. --listen 127.0.0.1:9000).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
"$root/deploy/build.sh" "$root/build" >&2
exec "$root/build/tubeguard" serve --demo "$@"
