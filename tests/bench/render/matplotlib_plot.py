#!/usr/bin/python3
"""The report figure of tubeguard (report::report_figure, default panels levels, residual,
cusum) drawn with matplotlib's Agg backend from the same samples CSV, and timed, as the
reference for bench_render (tests/bench/render/run.sh runs both).

    matplotlib_plot.py SAMPLES.csv [--repeat N] [--out FIG.png] [--title TEXT] [--loc LOC] [--once]

--once draws one image and prints nothing, for timing the whole process (interpreter start,
imports, CSV read, one figure, PNG file) as tests/bench/render/run.sh does.

Same content as tubeguard's figure: three stacked panels with a shared x axis; levels (h1, h2
true, y_i measured dashed where sensor i is attacked, the setpoint, the brim at 1.0), residual
(with the delta and radius lines), CUSUM (with the threshold), attack spans shaded, a line and
label for the first alarm of each episode (alarms more than 5 s apart) and a short tick at each
panel's top edge for the others (one NaN-separated Line2D per kind and panel), legends, title and axis labels; 1600x1200 pixels (16x12 in at
100 dpi). Sizes (line widths, fonts) are tubeguard's pixel sizes converted to points.

Fairness: matplotlib's defaults otherwise: path simplification on (path.simplify, threshold
1/9 px, which is what keeps a 1e6-point line affordable), no rasterization tricks, legend
placement "best" (as tubeguard picks the least crowded corner), the alarm lines and ticks as one
artist per panel (not one each, which would be unfair to matplotlib). The CSV read and the imports are not timed;
each repeat builds a new Figure and saves it as PNG into memory (draw + encode), as bench_render
builds a new render::Figure and encodes it. The first image is reported on its own as "cold".
The last line, starting "summary", is one key=value list for scripts.
"""

import argparse
import io
import statistics
import sys
import time

import numpy as np
import matplotlib

matplotlib.use("Agg")
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402

PX = 72.0 / 100.0  # points per pixel at 100 dpi

# tubeguard's light theme (render/renderer.cpp): Okabe-Ito, index 7 is the muted grey.
SERIES = ["#0072B2", "#E69F00", "#009E73", "#D55E00", "#CC79A7", "#56B4E9", "#F0E442", "#5A5A5A"]
TEXT, MUTED, GRID, FRAME = "#1A1A1A", "#5A5A5A", "#E6E6E6", "#4D4D4D"
SPAN, SPAN_ALPHA, ALARM, CHANGE = "#D55E00", 0.11, "#C0392B", "#7F7F7F"
DASH = {"solid": "-", "dashed": "--", "dotted": ":"}
EPISODE_GAP = 5.0  # seconds without an alarm that end an episode (server/report.cpp)


def read_csv(path):
    """The columns the figure needs, by name (not timed)."""
    with open(path) as f:
        header = f.readline().strip().split(",")
    wanted = [i for i, name in enumerate(header) if name != "solver_status"]
    data = np.loadtxt(path, delimiter=",", skiprows=1, usecols=wanted, ndmin=2)
    return {header[i]: data[:, k] for k, i in enumerate(wanted)}


def family(cols, stem):
    out, i = [], 1
    while f"{stem}{i}" in cols:
        out.append(cols[f"{stem}{i}"])
        i += 1
    return out


def parameter(ax, t, c, label, color, dash):
    """A constant parameter as a reference line, a changing one as a stepped series."""
    if c is None or len(c) == 0:
        return
    if np.all(c == c[0]):
        ax.axhline(c[0], color=SERIES[color], ls=DASH[dash], lw=1.5 * PX, label=label)
    else:
        ax.step(t, c, where="post", color=SERIES[color], ls=DASH[dash], lw=1.5 * PX, label=label)


def vlines(ax, xs, y0, y1, color, width_px, ls):
    """Vertical lines at xs from y0 to y1 (axes fractions) as one Line2D broken by NaN: one
    artist however many there are (500,000 alarm ticks in a long attacked run), and x only
    in the autoscale, as axvline does."""
    xs = np.asarray(xs, float)
    if len(xs) == 0:
        return
    x = np.repeat(xs, 3)
    x[2::3] = np.nan
    y = np.tile([y0, y1, np.nan], len(xs))
    ax.add_line(Line2D(x, y, transform=ax.get_xaxis_transform(), color=color,
                       lw=width_px * PX, ls=ls))


def runs(mask):
    """(begin, end) index pairs of the True runs of a boolean array, end exclusive."""
    d = np.diff(np.concatenate(([0], mask.astype(np.int8), [0])))
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)))


def draw(cols, title, loc):
    t = cols["t"]
    t0, t1 = float(t[0]), float(t[-1])
    dt = float(t[1] - t[0]) if len(t) > 1 else 0.0
    x, y, ya = family(cols, "x"), family(cols, "y"), family(cols, "ya")
    setpoints = family(cols, "setpoint")

    fig = Figure(figsize=(16, 12), dpi=100)
    FigureCanvasAgg(fig)
    fig.subplots_adjust(left=0.062, right=0.989, top=0.948, bottom=0.055, hspace=0.058)
    axes = fig.subplots(3, 1, sharex=True)
    fig.suptitle(title, fontsize=21 * PX, color=TEXT, y=0.992)

    # levels
    ax = axes[0]
    deceived = any(np.any((c != 0) & ~np.isnan(c)) for c in ya)
    for i, xi in enumerate(x):
        ax.plot(t, xi, color=SERIES[i], lw=2 * PX, label=f"h{i + 1} true")
        if deceived and i < len(y) and i < len(ya) and np.any(ya[i] != 0):
            ax.plot(t, y[i], color=SERIES[i], lw=1.5 * PX, ls="--", label=f"y{i + 1} measured")
    same = all(np.array_equal(c, setpoints[0]) for c in setpoints)
    for i, c in enumerate(setpoints):
        if same and i > 0:
            break
        parameter(ax, t, c, "setpoint" if same else f"setpoint {i + 1}", 7 if same else i,
                  "dotted")
    ax.axhline(1.0, color=MUTED, lw=1.5 * PX, label="brim")
    ax.set_ylabel("level [m]")

    # residual
    ax = axes[1]
    ax.plot(t, cols["residual"], color=SERIES[0], lw=2 * PX, label="residual")
    parameter(ax, t, cols.get("delta"), "\u03b4 (drift)", 1, "dashed")
    parameter(ax, t, cols.get("radius"), "\u03b5 (tube radius)", 2, "dotted")
    ax.set_ylabel("residual \u2016y \u2212 ref\u2016")

    # cusum
    ax = axes[2]
    ax.plot(t, cols["cusum"], color=SERIES[2], lw=2 * PX, label="S")
    parameter(ax, t, cols.get("threshold"), "\u03b3 (threshold)", 3, "dashed")
    ax.set_ylabel("CUSUM S")
    ax.set_xlabel("time [s]")
    ax.set_xlim(t0, t1)

    # Attack spans, alarms (first of an episode: a line and a label; the others: a tick),
    # parameter changes: in every panel, labelled above the top one.
    spans = [(t[b], t[e - 1] + dt) for b, e in runs(cols["attacks"] > 0)] if "attacks" in cols \
        else []
    alarm_t = t[cols["alarm"] != 0] if "alarm" in cols else t[:0]
    first = np.diff(np.concatenate(([-1e300], alarm_t))) > EPISODE_GAP
    changes = []
    for name, what in (("radius", "\u03b5 = "), ("delta", "\u03b4 = "),
                       ("threshold", "\u03b3 = ")):
        if name in cols:
            c = cols[name]
            for k in np.flatnonzero(c[1:] != c[:-1]) + 1:
                changes.append((t[k], f"{what}{c[k]:.4g}"))
    for ax in axes:
        for s0, s1 in spans:
            ax.axvspan(s0, s1, color=SPAN, alpha=SPAN_ALPHA, lw=0)
        trans = ax.get_xaxis_transform()  # x in data, y in axes fractions
        tick = 7.0 / (ax.get_position().height * 1200)
        vlines(ax, alarm_t[first], 0, 1, ALARM, 1.5, "-")
        vlines(ax, alarm_t[~first], 1 - tick, 1, ALARM, 1.25, "-")
        vlines(ax, [c[0] for c in changes], 0, 1, CHANGE, 1.25, "--")
        ax.grid(True, color=GRID, lw=1 * PX)
        ax.set_axisbelow(True)
        ax.legend(loc=loc, fontsize=13 * PX, framealpha=0.88)
        for side in ax.spines.values():
            side.set_color(FRAME)

    top = axes[0]
    trans = top.get_xaxis_transform()
    for s0, s1 in spans:
        top.annotate("attack", (max(s0, t0), 1), xycoords=trans, xytext=(4, -4),
                     textcoords="offset pixels", fontsize=12 * PX, color=MUTED, ha="left",
                     va="top")
    # Labels left to right, skipping one that would overlap the previous (tubeguard does the
    # same with measured text; here about 7 px a character).
    width_px = top.get_position().width * 1600
    free_from = -1e9
    labels = [(a, f"alarm {a:.4g} s", ALARM) for a in alarm_t[first]]
    labels += [(c[0], c[1], MUTED) for c in changes]
    for at, label, color in sorted(labels):
        px = (at - t0) / (t1 - t0) * width_px
        w = 7.0 * len(label)
        lx = min(px - w / 2, width_px - w)
        if lx < free_from:
            continue
        top.annotate(label, (at, 1), xycoords=trans, xytext=(0, 5), textcoords="offset pixels",
                     fontsize=12 * PX, color=color, ha="center", va="bottom")
        free_from = lx + w + 10
    return fig


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("csv")
    ap.add_argument("--repeat", type=int, default=20)
    ap.add_argument("--out")
    ap.add_argument("--title", default="paper Fig. 4: tube MPC, sensor attack, noise")
    ap.add_argument("--loc", default="best", help="legend placement (matplotlib's default: best)")
    ap.add_argument("--once", action="store_true",
                    help="draw one image to --out and print nothing: a whole process to time")
    args = ap.parse_args()

    r0 = time.perf_counter()
    cols = read_csv(args.csv)
    read_ms = (time.perf_counter() - r0) * 1e3
    if args.once:
        draw(cols, args.title, args.loc).savefig(args.out or io.BytesIO(), format="png", dpi=100)
        return 0

    def once():
        c0 = time.process_time()
        a = time.perf_counter()
        fig = draw(cols, args.title, args.loc)
        b = time.perf_counter()
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=100)
        c = time.perf_counter()
        cpu = (time.process_time() - c0) * 1e3
        return (c - a) * 1e3, (b - a) * 1e3, (c - b) * 1e3, cpu, buf.getvalue()

    cold, _, _, _, png = once()
    total, build, save, cpu = [], [], [], []
    for _ in range(args.repeat):
        tt, bb, ss, cc, png = once()
        cpu.append(cc)
        total.append(tt)
        build.append(bb)
        save.append(ss)
    med = statistics.median
    print(f"input           {args.csv}: {len(cols['t'])} samples (read {read_ms:.0f} ms, "
          f"not timed)")
    print(f"matplotlib      {matplotlib.__version__}, backend {matplotlib.get_backend()}, "
          f"path.simplify {matplotlib.rcParams['path.simplify']} "
          f"(threshold {matplotlib.rcParams['path.simplify_threshold']:.3f}), legend loc {args.loc}")
    print(f"cold image      total {cold:.1f} ms")
    print(f"warm images     {args.repeat} repeats, ms per image:")
    print(f"  total         median {med(total):8.1f}  min {min(total):8.1f}")
    print(f"  total cpu     median {med(cpu):8.1f}  min {min(cpu):8.1f}  (process CPU time)")
    print(f"  build         median {med(build):8.1f}  (Figure and artists)")
    print(f"  savefig       median {med(save):8.1f}  (draw + PNG encode)")
    print(f"png             {len(png)} bytes")
    print(f"summary samples={len(cols['t'])} repeat={args.repeat} total_median_ms={med(total):.3f} "
          f"total_min_ms={min(total):.3f} cpu_median_ms={med(cpu):.3f} build_ms={med(build):.3f} savefig_ms={med(save):.3f} "
          f"cold_ms={cold:.3f} png_bytes={len(png)}")
    if args.out:
        with open(args.out, "wb") as f:
            f.write(png)


if __name__ == "__main__":
    sys.exit(main())
