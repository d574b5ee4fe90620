#!/usr/bin/env bash
# layers_selftest.sh LAYERS_TEST: the check must catch a violation, of either kind, in a tree
# made for the purpose, and pass the same tree without it.
set -euo pipefail
check=$1
tree=$(mktemp -d)
trap 'rm -rf "$tree"' EXIT
mkdir -p "$tree/engine" "$tree/render" "$tree/api"
printf '#include <cmath>\n#include "engine/types.hpp"\n' >"$tree/engine/a.cpp"
printf '#include "render/figure.hpp"\n' >"$tree/render/b.cpp"
printf '#include <nlohmann/json.hpp>\n#include "engine/a.hpp"\n' >"$tree/api/c.cpp"
bash "$check" "$tree" || { echo "a clean tree was refused" >&2; exit 1; }
printf '#include "api/scenario.hpp"\n' >>"$tree/render/b.cpp"
if bash "$check" "$tree" 2>/dev/null; then echo "render/ including api/ passed" >&2; exit 1; fi
sed -i '$d' "$tree/render/b.cpp"
printf '#include <thread>\n' >>"$tree/engine/a.cpp"
if bash "$check" "$tree" 2>/dev/null; then echo "engine/ including <thread> passed" >&2; exit 1; fi
echo "both violations caught"
