// A Figure laid out and drawn on a Canvas: panels stacked on one x axis, each with its grid,
// spans, reference lines, series and markers, then the inset and the legends. Internal to
// render/; plot.cpp holds the panels, overlay.cpp the legends and the inset.
#pragma once

#include <array>
#include <cmath>
#include <cstddef>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "render/canvas.hpp"
#include "render/figure.hpp"
#include "render/layout.hpp"

namespace tubeguard::render {

struct Palette {
  Color background, plot, grid, frame, text, muted, span, alarm, change, legend_bg;
  std::array<Color, kPaletteSize> series;
};
Palette palette(Theme theme);

// lo and hi are in the axis's own terms: log10 of the data's on a log axis. map() and holds()
// take data values, inv() gives them.
struct Axis {
  double lo, hi;
  float p0, p1;  // pixels of lo and hi
  bool log = false;
  double a() const { return (p1 - p0) / (hi - lo); }
  double b() const { return p0 - a() * lo; }
  double t(double v) const { return log ? std::log10(v) : v; }
  float map(double v) const { return static_cast<float>(a() * t(v) + b()); }
  double inv(double px) const {
    const double u = (px - b()) / a();
    return log ? std::pow(10.0, u) : u;
  }
  bool holds(double v) const { return t(v) >= lo - 1e-12 && t(v) <= hi + 1e-12; }
};

// The y range that shows a panel's data over [x0, x1], padded; `sources` (when not empty)
// names the panels whose series count instead of the panel's own.
std::pair<double, double> data_range(const Panel& panel, const std::vector<int>& sources,
                                     const std::vector<Panel>& panels, double x0, double x1,
                                     bool with_hlines);
// The same for a log10 y axis, in log10 terms: its positive values and reference lines.
std::pair<double, double> log_data_range(const Panel& panel, double x0, double x1);

struct Style {
  float s;  // scale
  float title = 21, label = 15, tick = 13, legend = 13, note = 12;
  float pad() const { return 12 * s; }
};

class Plotter {
 public:
  Plotter(const Figure& f, Canvas& c);
  void draw();

 private:
  struct Layout {
    std::vector<Axis> ys;  // one a panel
    std::vector<Ticks> yt;
    Axis xa{};
    Ticks xt;
  };
  struct Entry {
    std::string label;
    Color color;
    float width;
    Dash dash;
    Shape marker = Shape::none;
    float marker_size = 0;
    bool line = true;
    bool hollow = false;
  };

  // plot.cpp
  Layout layout();
  void panel(const Panel& p, const Rect& a, const Axis& xa, const Axis& ya, const Ticks& xt,
             const Ticks& yt, bool bottom, bool top);
  void spans(const Rect& a, const Axis& xa, double x0, double x1);
  void grid(const Rect& a, const Axis& xa, const Axis& ya, const Ticks& xt, const Ticks& yt,
            float fw);
  void marker_lines(const Rect& a, const Axis& xa);
  void tick_labels(const Rect& a, const Axis& xa, const Axis& ya, const Ticks& xt, const Ticks& yt,
                   bool bottom, float fw);
  std::pair<std::string, float> fit(const std::string& text, float size, float room);
  void marker_labels(const Rect& a, const Axis& xa);
  void series(const Series& se, const Axis& xa, const Axis& ya, float width_factor);
  void line(const std::vector<double>& x, const std::vector<double>& y, const Axis& xa,
            const Axis& ya, Color c, float w, Dash dash);
  void error_bars(const Series& se, const Axis& xa, const Axis& ya, float width_factor);
  void point_markers(const Series& se, const Axis& xa, const Axis& ya, float width_factor);
  Color color(int index) const;

  // overlay.cpp
  std::vector<Entry> entries(const Panel& p) const;
  int crowding(const Panel& p, const Rect& box, const Axis& xa, const Axis& ya) const;
  std::array<Rect, 4> corners(const Rect& a, float w, float h) const;
  std::optional<Rect> title_box(const Panel& p, const Rect& a);
  void panel_title(const Panel& p, const Rect& a);
  void legend(const Panel& p, const Rect& a, const Axis& xa, const Axis& ya);
  void inset(const Inset& in, const Rect& host, const Axis& xa, const std::vector<Axis>& ys);
  void inset_window(const Rect& host, const Axis& xa, const Axis& hy, const Axis& ix,
                    const Axis& iy);
  void inset_plot(const Inset& in, const Rect& a, const Axis& ix, const Axis& iy);

  const Figure& f_;
  Canvas& c_;
  Palette pal_;
  Style st_;
  double x0_ = 0, x1_ = 1;
  std::optional<Rect> inset_box_;
};

}  // namespace tubeguard::render
