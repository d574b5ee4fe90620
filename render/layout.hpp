// The geometry side of plotting, free of OpenGL so that it can be tested on its own: axis
// ticks, the per-column envelope that keeps long series cheap, and the tick label format.
#pragma once

#include <string>
#include <vector>

namespace tubeguard::render {

// Ticks at 1-2-5 steps covering [lo, hi], about `target` of them.
struct Ticks {
  double step = 1.0;
  std::vector<double> values;
  int decimals = 0;
  bool log = false;  // values are decades (or 1-2-5 of them), labelled by log_tick_label
};
Ticks nice_ticks(double lo, double hi, int target);
// "0.25", "−1.5" (a real minus sign), never "-0".
std::string tick_label(double v, int decimals);

// Ticks of a log10 axis over [lo, hi] (0 < lo < hi, data units): every decade inside when there
// are two or more (every k-th when there are many more than `target`), else 1, 2 and 5 of each
// decade, else (less than a factor of 2.5) nice_ticks' linear ones.
Ticks log_ticks(double lo, double hi, int target);
// "0.01", "0.2", "1", "50", "100" from 10^-2 to 10^2, "1e3", "2e−3" beyond.
std::string log_tick_label(double v);
// The label of one of `t`'s values, as its kind of ticks writes it.
std::string axis_label(double v, const Ticks& t);

struct Point {
  float x, y;
};

// Points of a series in pixel space, reduced to at most four per pixel column (first, min, max,
// last in the order they occur), which draws the same line as every point would. NaN in the
// input ends a run: the output is a list of runs to draw as separate polylines.
// `to_px`/`to_py` map data to pixels; only samples with x in [x0, x1] and one on either side
// are kept.
struct Runs {
  std::vector<Point> points;
  std::vector<std::size_t> starts;  // index in points of each run's first point
};
Runs envelope(const std::vector<double>& x, const std::vector<double>& y, double x0, double x1,
              double ax, double bx, double ay, double by);

// For series much denser than the pixels: per pixel column, the vertical extent [lo, hi] that
// the polyline's strokes cover there (including the segment arriving from the previous
// column). Drawn as one band, it is the same picture as the polyline at two triangles a column
// instead of eight. NaN ends a run, as in envelope().
struct Column {
  float x, lo, hi;
};
struct Bands {
  std::vector<Column> columns;
  std::vector<std::size_t> starts;
  std::size_t samples = 0;  // samples that fell in the window
};
Bands bands(const std::vector<double>& x, const std::vector<double>& y, double x0, double x1,
            double ax, double bx, double ay, double by);

// Samples of x in [x0, x1] (x ascending).
std::size_t count_in(const std::vector<double>& x, double x0, double x1);

}  // namespace tubeguard::render
