#!/usr/bin/env bash
# Regenerates the README's figure from the paper's Fig. 3 scenario: deploy/readme-figure.sh [BINARY]
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
bin=${1:-"$root/build/tubeguard"}
"$bin" run "$root/tests/scenarios/paper-fig3-tube-sensor-attack.json" --quiet --inset 0:5.6 \
  --width 1400 --height 1000 --png "$root/render/doc/paper-fig3-tube-sensor-attack.png" >/dev/null
