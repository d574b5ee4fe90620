#!/usr/bin/env bash
# The report figure (levels, residual, cusum at 1600x1200) from a 10,000-sample and a
# 1,000,000-sample run, drawn by tubeguard (bench_render) and by matplotlib (Agg) in the same
# run, timed per image with the CSV read excluded, side by side.
#
#   tests/bench/render/run.sh TUBEGUARD BENCH_RENDER OUT_DIR [SAMPLES_10K.csv]
#
# The 10,000 samples come from `tubeguard run` on the paper's Fig. 4 scenario lengthened to
# 1000 s (about 60-90 s of solver time), unless a samples CSV is given. The 1,000,000 samples
# extend that run: the CSV as is, then its steady attacked stretch (t >= 500 s) repeated with t
# shifted on, a 27.8-hour run under a sustained sensor attack (the solver is far too slow to
# simulate 1e6 steps). OUT_DIR keeps the CSVs, the programs' output and the images
# (tubeguard-10k.png, matplotlib-10k.png, tubeguard-1m.png, matplotlib-1m.png; the
# matplotlib-fixedloc-*.png differ only in where the legends sit). The ">= 10x" verdict is
# against the faster of the two matplotlib variants.
#
# Then the whole processes, which is what a user waits for: `tubeguard plot CSV -o FIG.png`
# against `python3 matplotlib_plot.py CSV --once` (interpreter start, imports, CSV read, one
# figure, the PNG file), each run PROC_REPEAT times, wall and CPU time (of the child, all its
# threads) per run, median; tubeguard's with Mesa's shader cache warm (what a second plot has)
# and cold (a new empty cache each run). Beside them the warm, server-style figure:
# bench_render's repeated images from one renderer, as the server's render thread draws
# `plot.png`.
#
# Environment: REPEAT (bench_render repeats, 20), MPL_REPEAT (matplotlib, 10k: 10),
# MPL_REPEAT_1M (matplotlib, 1M: 5), PROC_REPEAT (whole processes, 10; matplotlib's 1M process
# half as often), PYTHON (an interpreter with numpy and matplotlib; by default the first of
# python3 and /usr/bin/python3 that has them).
set -euo pipefail
if [ $# -lt 3 ]; then
  echo "usage: $0 TUBEGUARD BENCH_RENDER OUT_DIR [SAMPLES_10K.csv]" >&2
  exit 2
fi
tubeguard=$(realpath "$1")
bench=$(realpath "$2")
out=$3
given=${4:-}
here=$(cd "$(dirname "$0")" && pwd)
"$here/../../../deploy/install-deps.sh" --bench
scenario_src="$here/../../scenarios/paper-fig4-tube-sensor-attack-noise.json"
repeat=${REPEAT:-20}
mpl_repeat=${MPL_REPEAT:-10}
mpl_repeat_1m=${MPL_REPEAT_1M:-5}
proc_repeat=${PROC_REPEAT:-10}
mkdir -p "$out"

python=${PYTHON:-}
if [ -z "$python" ]; then
  for p in python3 /usr/bin/python3; do
    if "$p" -c 'import numpy, matplotlib' 2>/dev/null; then python=$p; break; fi
  done
fi
if [ -z "$python" ]; then
  echo "$0: no python3 with numpy and matplotlib (apt-get install python3-matplotlib)" >&2
  exit 2
fi

csv10k="$out/samples-10k.csv"
csv1m="$out/samples-1m.csv"
if [ -n "$given" ]; then
  [ "$(realpath "$given")" = "$(realpath -m "$csv10k")" ] || cp "$given" "$csv10k"
else
  # Paper Fig. 4 (tube MPC, ramp attack on sensor 1 from 50 s, sensor noise), 1000 s at dt 0.1.
  "$python" - "$scenario_src" "$out/scenario-10k.json" <<'EOF'
import json, sys
s = json.load(open(sys.argv[1]))
s["name"] = s["name"] + "-1000s"
s["duration"] = 1000.0
json.dump(s, open(sys.argv[2], "w"), indent=2)
EOF
  echo "== tubeguard run: 10,000 steps of $(basename "$scenario_src" .json), 1000 s"
  start=$(date +%s)
  # Exit status 1 only says an expectation failed; the samples are what is wanted here.
  status=0
  "$tubeguard" run "$out/scenario-10k.json" --samples "$csv10k" --result "$out/result-10k.json" \
    --quiet >/dev/null || status=$?
  if [ "$status" -gt 1 ] || [ ! -s "$csv10k" ]; then
    echo "$0: tubeguard run failed (status $status)" >&2
    exit 1
  fi
  echo "   $(( $(date +%s) - start )) s of solver time"
fi

# 1e6 samples: the run, then its steady stretch from t = 500 s on repeated with t shifted, so the
# series stays continuous (same columns, same format, t on the same 0.1 s grid).
"$python" - "$csv10k" "$csv1m" 1000000 500.0 <<'EOF'
import sys
src, dst, n, from_t = sys.argv[1], sys.argv[2], int(sys.argv[3]), float(sys.argv[4])
with open(src) as f:
    header = f.readline()
    rows = [line.rstrip("\n").split(",", 1) for line in f if line.strip()]
t = [float(r[0]) for r in rows]
dt = t[1] - t[0]
loop = [r[1] for r, ti in zip(rows, t) if ti >= from_t - 1e-9]
if not loop:
    sys.exit(f"{src}: no samples after t = {from_t}")
with open(dst, "w") as f:
    f.write(header)
    k0 = round(t[0] / dt)
    for k in range(n):
        rest = rows[k][1] if k < len(rows) else loop[(k - len(rows)) % len(loop)]
        f.write(f"{round((k0 + k) * dt, 6):.10g},{rest}\n")
EOF

run_set() {  # run_set TAG CSV MPL_REPEAT
  local tag=$1 csv=$2 mrep=$3
  echo "== $tag: bench_render"
  "$bench" "$csv" --repeat "$repeat" --out "$out/tubeguard-$tag.png" | tee "$out/bench_render-$tag.txt"
  echo "== $tag: matplotlib (legend loc best, its default)"
  "$python" "$here/matplotlib_plot.py" "$csv" --repeat "$mrep" --out "$out/matplotlib-$tag.png" \
    | tee "$out/matplotlib-$tag.txt"
  # "best" scans every vertex of every line for each candidate spot: with 1e6 samples that is
  # about half of matplotlib's time, so also time it with the legends at a fixed corner.
  echo "== $tag: matplotlib (legend loc upper right)"
  "$python" "$here/matplotlib_plot.py" "$csv" --repeat "$mrep" --loc "upper right" \
    --out "$out/matplotlib-fixedloc-$tag.png" | tee "$out/matplotlib-fixedloc-$tag.txt"
}
# cpu=children's CPU seconds so far (user + system), from this shell's `times` (not in a
# subshell, whose counts start at zero).
child_cpu() {
  times >"$out/.times"
  cpu=$(tail -1 "$out/.times" | tr 'ms' '  ' | awk '{ printf "%.6f", $1 * 60 + $2 + $3 * 60 + $4 }')
}
# proc_time FILE N CACHE CMD...: CMD run N times; FILE gets "wall_ms cpu_ms" per run. CACHE is
# Mesa's shader cache for the runs: "cold" (a new empty one each run), a directory (kept
# between runs), or "-" (the environment's, for matplotlib, which has none).
proc_time() {
  local file=$1 n=$2 cache=$3 i t0 t1 c0 c1 dir
  shift 3
  : >"$file"
  for ((i = 0; i < n; i++)); do
    dir=$cache
    if [ "$cache" = cold ]; then
      dir="$out/mesa-cache-cold"
      rm -rf "$dir"
      mkdir -p "$dir"
    fi
    child_cpu
    c0=$cpu
    t0=$(date +%s%N)
    if [ "$dir" = - ]; then
      "$@" >/dev/null
    else
      MESA_SHADER_CACHE_DIR=$dir "$@" >/dev/null
    fi
    t1=$(date +%s%N)
    child_cpu
    c1=$cpu
    awk -v t0="$t0" -v t1="$t1" -v c0="$c0" -v c1="$c1" \
      'BEGIN { printf "%.1f %.1f\n", (t1 - t0) / 1e6, (c1 - c0) * 1e3 }' >>"$file"
  done
}
median() {  # median FILE COLUMN
  sort -n -k"$2" "$1" | awk -v c="$2" '{ v[NR] = $c } END { print v[int((NR + 1) / 2)] }'
}
title="paper Fig. 4: tube MPC, sensor attack, noise"
proc_set() {  # proc_set TAG CSV
  local tag=$1 csv=$2 mrep=$proc_repeat
  [ "$tag" = 1m ] && mrep=$(( (proc_repeat + 1) / 2 ))
  echo "== $tag: whole processes ($proc_repeat x tubeguard plot, $mrep x python3 matplotlib --once)"
  # Warm: Mesa's shader cache holds what the first run compiled, as it does for a user's
  # second plot (~/.cache/mesa_shader_cache) and the service's (CacheDirectory=); cold: empty.
  local warm="$out/mesa-cache-warm"
  mkdir -p "$warm"
  MESA_SHADER_CACHE_DIR=$warm "$tubeguard" plot "$csv" -o "$out/proc-tubeguard-$tag.png" \
    --title "$title"
  proc_time "$out/proc-tubeguard-$tag.txt" "$proc_repeat" "$warm" \
    "$tubeguard" plot "$csv" -o "$out/proc-tubeguard-$tag.png" --title "$title"
  proc_time "$out/proc-tubeguard-cold-$tag.txt" "$proc_repeat" cold \
    "$tubeguard" plot "$csv" -o "$out/proc-tubeguard-$tag.png" --title "$title"
  proc_time "$out/proc-matplotlib-$tag.txt" "$mrep" - \
    "$python" "$here/matplotlib_plot.py" "$csv" --once --out "$out/proc-matplotlib-$tag.png"
}
load0=$(cut -d' ' -f1-3 /proc/loadavg)
run_set 10k "$csv10k" "$mpl_repeat"
run_set 1m "$csv1m" "$mpl_repeat_1m"
proc_set 10k "$csv10k"
proc_set 1m "$csv1m"

# The tables: ms per image end to end (CSV read excluded), warm repeats. Wall time suffers from
# other load on shared cores; process CPU time (all threads) much less, so both are given.
field() { grep '^summary' "$1" | tr ' ' '\n' | sed -n "s/^$2=//p"; }
ratio() { awk -v a="$1" -v b="$2" 'BEGIN { printf "%.1fx", a / b }'; }
echo
echo "== ms per image, 1600x1200, levels+residual+cusum (warm; median, and min)"
printf '%-8s %-30s %9s %9s %9s %10s %11s %10s\n' samples program "wall med" "wall min" \
  "cpu med" "PNG bytes" "x tg wall" "x tg cpu"
for tag in 10k 1m; do
  b="$out/bench_render-$tag.txt"
  tw=$(field "$b" total_median_ms) tc=$(field "$b" cpu_median_ms)
  printf '%-8s %-30s %9.1f %9.1f %9.1f %10s\n' "$(field "$b" samples)" tubeguard "$tw" \
    "$(field "$b" total_min_ms)" "$tc" "$(field "$b" png_bytes)"
  for m in matplotlib matplotlib-fixedloc; do
    f="$out/$m-$tag.txt"
    label="matplotlib (legend best)"
    [ "$m" = matplotlib-fixedloc ] && label="matplotlib (legend upper right)"
    mw=$(field "$f" total_median_ms) mc=$(field "$f" cpu_median_ms)
    printf '%-8s %-30s %9.1f %9.1f %9.1f %10s %11s %10s\n' "" "$label" "$mw" \
      "$(field "$f" total_min_ms)" "$mc" "$(field "$f" png_bytes)" "$(ratio "$mw" "$tw")" \
      "$(ratio "$mc" "$tc")"
  done
done
echo
echo "== tubeguard breakdown, median ms (build = report::report_figure; then render::RenderTimings)"
printf '%-8s %8s %8s %8s %9s %8s %9s\n' samples build layout draw readback encode "cold"
for tag in 10k 1m; do
  b="$out/bench_render-$tag.txt"
  printf '%-8s %8.1f %8.1f %8.1f %9.1f %8.1f %9.1f\n' "$(field "$b" samples)" \
    "$(field "$b" build_ms)" "$(field "$b" layout_ms)" "$(field "$b" draw_ms)" \
    "$(field "$b" readback_ms)" "$(field "$b" encode_ms)" "$(field "$b" cold_ms)"
done
echo
echo "== whole process vs warm renderer, ms (median): what \`tubeguard plot\` and the server's plot.png cost"
printf '%-8s %-34s %9s %9s %11s %10s\n' samples program "wall" "cpu" "x tg wall" "x tg cpu"
for tag in 10k 1m; do
  t="$out/proc-tubeguard-$tag.txt" m="$out/proc-matplotlib-$tag.txt" b="$out/bench_render-$tag.txt"
  k="$out/proc-tubeguard-cold-$tag.txt"
  tw=$(median "$t" 1) tc=$(median "$t" 2) mw=$(median "$m" 1) mc=$(median "$m" 2)
  printf '%-8s %-34s %9.1f %9.1f\n' "$(field "$b" samples)" "tubeguard plot (process)" "$tw" "$tc"
  printf '%-8s %-34s %9.1f %9.1f\n' "" "  the same, shader cache cold" "$(median "$k" 1)" \
    "$(median "$k" 2)"
  printf '%-8s %-34s %9.1f %9.1f %11s %10s\n' "" "python3 + matplotlib (process)" "$mw" "$mc" \
    "$(ratio "$mw" "$tw")" "$(ratio "$mc" "$tc")"
  printf '%-8s %-34s %9.1f %9.1f\n' "" "warm renderer, one image (server)" \
    "$(field "$b" total_median_ms)" "$(field "$b" cpu_median_ms)"
done
echo
t="$out/proc-tubeguard-10k.txt" m="$out/proc-matplotlib-10k.txt"
echo "target: tubeguard plot process, 10k, <= 150 ms: $(awk -v a="$(median "$t" 1)" \
  'BEGIN { print (a <= 150 ? "met" : "MISSED") }') (wall median $(median "$t" 1) ms, cpu $(median "$t" 2) ms;" \
  "shader cache cold: wall $(median "$out/proc-tubeguard-cold-10k.txt" 1) ms)"
echo "target: >= 10x the python3 + matplotlib process, 10k: $(awk -v a="$(median "$m" 1)" \
  -v b="$(median "$t" 1)" 'BEGIN { printf "%s (%.1fx)", (a / b >= 10 ? "met" : "MISSED"), a / b }')"
tg10=$(field "$out/bench_render-10k.txt" total_median_ms)
echo "target: warm plot.png, 10k, <= 50 ms: $(awk -v a="$tg10" 'BEGIN { print (a <= 50 ? "met" : "MISSED") }')" \
  "(wall median $tg10 ms, cpu $(field "$out/bench_render-10k.txt" cpu_median_ms) ms)"
for tag in 10k 1m; do
  echo "warm images >= 10x matplotlib's warm images, $tag: $(awk \
    -v a="$(field "$out/matplotlib-$tag.txt" total_median_ms)" \
    -v c="$(field "$out/matplotlib-fixedloc-$tag.txt" total_median_ms)" \
    -v b="$(field "$out/bench_render-$tag.txt" total_median_ms)" \
    'BEGIN { m = a < c ? a : c; printf "%s (%.1fx against the faster matplotlib)", (m / b >= 10 ? "met" : "MISSED"), m / b }')"
done
echo "load average (1, 5, 15 min) at the start: $load0; at the end: $(cut -d' ' -f1-3 /proc/loadavg)" \
  "on $(nproc) cores (wall times are only comparable on an otherwise idle machine)"
echo "images and outputs in $out"
