#!/usr/bin/env bash
# layers_test.sh ROOT
# The layers as the build sees them: every #include of every source under ROOT against the
# folders its layer may use (app -> server -> campaign -> api -> engine; report -> render,
# campaign). A quoted include without a folder ("harness.hpp") is the file's own neighbour and
# always allowed.
# Exit 1 listing each include across a layer, 0 when there is none.
set -euo pipefail
root=$1

# folder | project folders it may include | system headers it must not include (regex)
rules=$(
  cat <<'RULES'
engine|engine|^(nlohmann/|boost/|GL/|sys/|sqlite3|png\.h|ft2build|thread>|mutex>|chrono>|fstream>|iostream>|ctime>|random>|modbus)
api|engine api|^(boost/|GL/|sys/|sqlite3|png\.h|ft2build|thread>|mutex>|chrono>|fstream>|ctime>|random>|modbus)
campaign|campaign api engine|^(boost/|GL/|sqlite3|png\.h|ft2build|Ip[A-Z]|modbus)
render|render|^(nlohmann/|boost/|Eigen/|Ip[A-Z]|sqlite3|modbus)
report|report render campaign api engine|^(boost/|GL/|sqlite3|Ip[A-Z]|modbus)
server|server campaign api engine report render|^$
app|app server campaign api engine report render|^$
tests/engine|engine tests|^$
tests/api|engine api tests|^$
tests/campaign|campaign api engine tests|^$
tests/render|render tests|^$
tests/report|report render campaign api engine tests|^$
tests/server|server campaign api engine report render tests|^$
tests/app|app server campaign api engine report render tests|^$
RULES
)

# The only system headers a layer takes against its rule, file by file, and why:
# engine/controller.cpp <mutex>: Debian's MUMPS is not reentrant, and the engine promises that
# sessions may be stepped on any threads at once; the lock around its calls keeps that promise.
exceptions='engine/controller.cpp:<mutex>'

failed=0
while IFS='|' read -r folder allowed denied; do
  [ -d "$root/$folder" ] || continue
  while IFS= read -r -d '' file; do
    rel=${file#"$root/"}
    while IFS= read -r line; do
      inc=$(sed -E 's/^[[:space:]]*#[[:space:]]*include[[:space:]]*//' <<<"$line")
      case $inc in
        \"*/*\")
          dir=${inc#\"}
          dir=${dir%%/*}
          ok=0
          for a in $allowed; do [ "$dir" = "$a" ] && ok=1; done
          if [ "$ok" = 0 ]; then
            echo "$rel: $inc: $folder/ may include only ${allowed// /, }" >&2
            failed=1
          fi
          ;;
        \<*\>)
          name=${inc#<}
          [ "$rel:$inc" = "$exceptions" ] && continue
          if [ "$denied" != '^$' ] && grep -Eq "$denied" <<<"$name"; then
            echo "$rel: $inc: not in $folder/ (see ARCHITECTURE.md)" >&2
            failed=1
          fi
          ;;
      esac
    done < <(grep -E '^[[:space:]]*#[[:space:]]*include' "$file" || true)
  done < <(find "$root/$folder" -maxdepth 2 \( -name '*.cpp' -o -name '*.hpp' -o -name '*.in' \) -print0)
done <<<"$rules"
exit "$failed"
