#!/usr/bin/env bash
# Installs exactly the Debian packages tubeguard needs that are missing; a no-op when all are there.
set -euo pipefail

packages=(
  build-essential cmake pkg-config
  coinor-libipopt-dev libsuitesparse-dev libeigen3-dev nlohmann-json3-dev libboost-dev libsqlite3-dev
  libgoogle-perftools-dev libosmesa6-dev libfreetype-dev libpng-dev zlib1g-dev fonts-dejavu-core
  libgtest-dev valgrind curl clang libclang-rt-14-dev clang-tidy clang-format
  dpkg-dev file adduser systemd lintian
  slurmctld slurmd slurm-client munge
)

# The render benchmark compares against matplotlib, the campaign benchmark measures with time and
# bc: deploy/install-deps.sh --bench
[ "${1:-}" = "--bench" ] && packages+=(python3-matplotlib python3-numpy time bc)

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q '^install ok installed$' || missing+=("$p")
done
[ ${#missing[@]} -eq 0 ] && exit 0

sudo=()
[ "$(id -u)" -eq 0 ] || sudo=(sudo)
echo "installing: ${missing[*]}" >&2
export DEBIAN_FRONTEND=noninteractive
"${sudo[@]}" apt-get update -qq
"${sudo[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}" >&2
