#!/usr/bin/env bash
# The main job: builds tubeguard and runs the paper's demo (the sensor attack on tank 1,
# tube MPC + CUSUM), printing its result. Extra arguments go to `tubeguard run`.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
"$root/deploy/build.sh" "$root/build" >&2
exec "$root/build/server/tubeguard" run "$root/tests/scenarios/paper-fig4-tube-sensor-attack-noise.json" "$@"
