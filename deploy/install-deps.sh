#!/usr/bin/env bash
# deploy/install-deps.sh [run|test] [--bench]: installs exactly the Debian packages tubeguard
# needs that are missing; a no-op when all are there.
#   run   what building the executable and serving need (deploy/run.sh)
#   test  everything the test command uses (the default): also GoogleTest and valgrind, clang
#         and its tools for the sanitizer, fuzz and lint passes, what the Debian package test
#         needs, and a single-node Slurm for the campaign test
#   --bench  also what the benchmarks compare and measure with
set -euo pipefail

set_name=test
bench=0
for arg in "$@"; do
  case $arg in
    run | test) set_name=$arg ;;
    --bench) bench=1 ;;
    *)
      echo "usage: deploy/install-deps.sh [run|test] [--bench]" >&2
      exit 2
      ;;
  esac
done

packages=(
  build-essential cmake pkg-config
  coinor-libipopt-dev libsuitesparse-dev libeigen3-dev nlohmann-json3-dev libboost-dev libsqlite3-dev
  libgoogle-perftools-dev libosmesa6-dev libfreetype-dev libpng-dev zlib1g-dev fonts-dejavu-core
  libmodbus-dev
  curl
)
if [ "$set_name" = test ]; then
  packages+=(
    libgtest-dev valgrind python3 clang libclang-rt-14-dev clang-tidy clang-format
    dpkg-dev file adduser systemd lintian
    slurmctld slurmd slurm-client munge
  )
fi
# The render benchmark compares against matplotlib, the campaign benchmark measures with time and
# bc.
[ "$bench" = 1 ] && packages+=(python3-matplotlib python3-numpy time bc)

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
