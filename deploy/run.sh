#!/usr/bin/env bash
# The main job: builds tubeguard (CMakePresets.json's `run`: the executable alone, no tests or
# benchmarks) and serves the JSON API on 127.0.0.1:8080 with the paper's demo session running
# (the sensor attack on tank 1, tube MPC + CUSUM, in real time). It installs only the packages
# that build and serve it (deploy/install-deps.sh run). Extra arguments go to `tubeguard serve`
# (e.g. --listen 127.0.0.1:9000).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
"$root/deploy/install-deps.sh" run
cmake --preset run >/dev/null
cmake --build --preset run -j"$(nproc)" >&2
exec "$root/build/tubeguard" serve --demo "$@"
