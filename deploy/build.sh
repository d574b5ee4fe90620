#!/usr/bin/env bash
# Configures and builds tubeguard into a build folder: deploy/build.sh [DIR] [CMAKE ARGS...]
# The prefix is /usr, as for the Debian package (`cpack -G DEB` in DIR).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
dir=${1:-"$root/build"}
shift || true
"$root/deploy/install-deps.sh"
cmake -S "$root" -B "$dir" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_INSTALL_PREFIX=/usr "$@" >/dev/null
cmake --build "$dir" -j"$(nproc)"
