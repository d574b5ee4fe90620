#include "render/plot.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace tubeguard::render {
namespace {

constexpr Color rgb(unsigned hex, float a = 1.0f) {
  return {((hex >> 16) & 0xff) / 255.0f, ((hex >> 8) & 0xff) / 255.0f, (hex & 0xff) / 255.0f, a};
}

// `over` composited on `under`: fills are opaque, so overlapping ones do not show through
// each other.
constexpr Color over(Color c, Color under) {
  return {c.r * c.a + under.r * (1 - c.a), c.g * c.a + under.g * (1 - c.a),
          c.b * c.a + under.b * (1 - c.a), 1.0f};
}

// Widens [lo, hi] to a series' x. A line's x is ascending: its first and last finite values
// bound it. Markers-only series may be in any order, and on a log axis only positive values
// count.
void x_extent_of(const Series& s, bool xlog, double& lo, double& hi) {
  const std::size_t n = std::min(s.x.size(), s.y.size());
  if (!s.line || xlog) {
    for (std::size_t i = 0; i < n; ++i)
      if (std::isfinite(s.x[i]) && (!xlog || s.x[i] > 0))
        lo = std::min(lo, s.x[i]), hi = std::max(hi, s.x[i]);
    return;
  }
  for (std::size_t i = 0; i < n; ++i)
    if (std::isfinite(s.x[i])) {
      lo = std::min(lo, s.x[i]);
      break;
    }
  for (std::size_t i = n; i-- > 0;)
    if (std::isfinite(s.x[i])) {
      hi = std::max(hi, s.x[i]);
      break;
    }
}

std::pair<double, double> x_extent(const Figure& f) {
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (const Panel& p : f.panels)
    for (const Series& s : p.series) x_extent_of(s, f.xlog, lo, hi);
  if (f.xlog) {
    if (!std::isfinite(lo)) return {1.0, 10.0};
    if (hi <= lo) return {lo / 10, hi * 10};
    return {lo, hi};
  }
  if (!std::isfinite(lo)) return {0.0, 1.0};
  if (hi <= lo) return {lo - 1.0, hi + 1.0};
  return {lo, hi};
}

// Calls put(v) for every y value of the panel's series over [x0, x1]: the points, and the ends
// of their error bars.
template <class Put>
void each_y(const Panel& p, double x0, double x1, Put put) {
  for (const Series& s : p.series) {
    const std::size_t n = std::min(s.x.size(), s.y.size());
    const bool bars = s.y_lo.size() == n && s.y_hi.size() == n;
    auto at = [&](std::size_t i) {
      put(s.y[i]);
      if (bars) put(s.y_lo[i]), put(s.y_hi[i]);
    };
    if (!s.line) {
      for (std::size_t i = 0; i < n; ++i)
        if (s.x[i] >= x0 && s.x[i] <= x1) at(i);
      continue;
    }
    const std::size_t i0 = std::lower_bound(s.x.begin(), s.x.begin() + n, x0) - s.x.begin();
    for (std::size_t i = i0; i < n && s.x[i] <= x1; ++i) at(i);
  }
}

}  // namespace

Palette palette(Theme theme) {
  // Okabe-Ito, ordered so the first few are distinct for every kind of colour vision.
  std::array<Color, kPaletteSize> s = {rgb(0x0072B2), rgb(0xE69F00), rgb(0x009E73), rgb(0xD55E00),
                                       rgb(0xCC79A7), rgb(0x56B4E9), rgb(0xF0E442), rgb(0x666666)};
  if (theme == Theme::dark) {
    s[0] = rgb(0x4EA5E0);  // the dark blue vanishes on a dark background
    s[7] = rgb(0xAAAAAA);
    return {rgb(0x16181C),
            rgb(0x1D2026),
            rgb(0x30343C),
            rgb(0x7A808A),
            rgb(0xE4E6EA),
            rgb(0xA0A6B0),
            over(rgb(0xD55E00, 0.14f), rgb(0x1D2026)),
            rgb(0xFF6A3D),
            rgb(0xA0A6B0),
            rgb(0x1D2026),
            s};
  }
  return {rgb(0xFFFFFF),
          rgb(0xFFFFFF),
          rgb(0xE6E6E6),
          rgb(0x4D4D4D),
          rgb(0x1A1A1A),
          rgb(0x5A5A5A),
          over(rgb(0xD55E00, 0.11f), rgb(0xFFFFFF)),
          rgb(0xC0392B),
          rgb(0x7F7F7F),
          rgb(0xFFFFFF),
          s};
}

std::pair<double, double> data_range(const Panel& panel, const std::vector<int>& sources,
                                     const std::vector<Panel>& panels, double x0, double x1,
                                     bool with_hlines) {
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  auto put = [&](double y) {
    if (std::isfinite(y)) lo = std::min(lo, y), hi = std::max(hi, y);
  };
  if (sources.empty()) {
    each_y(panel, x0, x1, put);
  } else {
    for (int i : sources) each_y(panels[i], x0, x1, put);
  }
  if (with_hlines)
    for (const HLine& h : panel.hlines)
      if (std::isfinite(h.y)) lo = std::min(lo, h.y), hi = std::max(hi, h.y);
  if (!std::isfinite(lo)) return {0.0, 1.0};
  if (hi - lo < 1e-12 * std::max(1.0, std::fabs(hi))) {
    const double d = std::max(std::fabs(hi) * 0.1, 0.5);
    return {lo - d, hi + d};
  }
  const double pad = 0.05 * (hi - lo);
  return {lo - pad, hi + pad};
}

std::pair<double, double> log_data_range(const Panel& panel, double x0, double x1) {
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  auto put = [&](double y) {
    if (std::isfinite(y) && y > 0)
      lo = std::min(lo, std::log10(y)), hi = std::max(hi, std::log10(y));
  };
  each_y(panel, x0, x1, put);
  for (const HLine& h : panel.hlines) put(h.y);
  if (!std::isfinite(lo)) return {0.0, 1.0};
  if (hi - lo < 1e-9) return {lo - 0.5, hi + 0.5};
  const double pad = 0.05 * (hi - lo);
  return {lo - pad, hi + pad};
}

Plotter::Plotter(const Figure& f, Canvas& c) : f_(f), c_(c), pal_(palette(f.theme)) {
  st_.s = static_cast<float>(f.scale);
}

void Plotter::draw() {
  // The background is the clear colour: llvmpipe clears far faster than it fills.
  const Layout l = layout();
  const float W = float(f_.width), H = float(f_.height);
  const int n = static_cast<int>(f_.panels.size());
  if (!f_.title.empty())
    c_.text(W / 2, st_.pad(), f_.title, st_.title, pal_.text, Align::center, VAlign::top);
  if (!f_.caption.empty()) {
    const float y = st_.pad() + (f_.title.empty() ? 0 : st_.title * st_.s * 1.5f);
    const auto [caption, size] = fit(f_.caption, st_.note, W - 2 * st_.pad());
    c_.text(W / 2, y, caption, size, pal_.muted, Align::center, VAlign::top);
  }

  std::vector<Rect> areas(n);
  for (int i = 0; i < n; ++i) {
    areas[i] = {l.xa.p0, l.ys[i].p1, l.xa.p1, l.ys[i].p0};
    panel(f_.panels[i], areas[i], l.xa, l.ys[i], l.xt, l.yt[i], i == n - 1, i == 0);
  }
  if (f_.inset && f_.inset->host < n) inset(*f_.inset, areas[f_.inset->host], l.xa, l.ys);
  for (int i = 0; i < n; ++i) {
    panel_title(f_.panels[i], areas[i]);
    legend(f_.panels[i], areas[i], l.xa, l.ys[i]);
  }
  c_.text(l.xa.p0 + (l.xa.p1 - l.xa.p0) / 2, H - st_.pad(), f_.xlabel, st_.label, pal_.text,
          Align::center, VAlign::bottom);
}

// Vertical layout first (y ticks depend on panel height), then the left margin from the
// widest y tick label of any panel so that all panels line up.
Plotter::Layout Plotter::layout() {
  const float s = st_.s, W = float(f_.width), H = float(f_.height);
  const auto [x0, x1] = f_.xlim ? *f_.xlim : x_extent(f_);
  x0_ = x0, x1_ = x1;
  const int n = static_cast<int>(f_.panels.size());
  float top = st_.pad() + (f_.title.empty() ? 0 : st_.title * s * 1.5f);
  if (!f_.caption.empty()) top += st_.note * s * 1.6f;
  const float marker_row = f_.markers.empty() ? 0 : st_.note * s * 1.5f;
  top += marker_row;
  const float bottom = H - st_.pad() - st_.tick * s * 1.5f - st_.label * s * 1.6f;
  const float gap = 20 * s;
  const float ph = std::max(8.0f, (bottom - top - gap * (n - 1)) / n);
  Layout l;
  l.ys.resize(n);
  l.yt.resize(n);
  float label_w = 0;
  for (int i = 0; i < n; ++i) {
    const Panel& p = f_.panels[i];
    const float py0 = top + i * (ph + gap);
    const int target = std::clamp(int(ph / (42 * s)), 2, 8);
    if (p.ylog) {
      const auto r = p.ylim ? std::pair{std::log10(p.ylim->first), std::log10(p.ylim->second)}
                            : log_data_range(p, x0, x1);
      l.ys[i] = {r.first, r.second, py0 + ph, py0, true};
      l.yt[i] = log_ticks(std::pow(10.0, r.first), std::pow(10.0, r.second), target);
    } else {
      const auto r = p.ylim ? *p.ylim : data_range(p, {}, f_.panels, x0, x1, true);
      l.ys[i] = {r.first, r.second, py0 + ph, py0};
      l.yt[i] = nice_ticks(r.first, r.second, target);
    }
    for (double v : l.yt[i].values)
      if (l.ys[i].holds(v))
        label_w = std::max(label_w, c_.text_width(axis_label(v, l.yt[i]), st_.tick));
  }
  const float left = st_.pad() + st_.label * s * 1.6f + label_w + 8 * s;
  const float right = W - 18 * s;
  const int target = std::clamp(int((right - left) / (110 * s)), 2, 12);
  if (f_.xlog) {
    l.xa = {std::log10(x0), std::log10(x1), left, std::max(left + 8, right), true};
    l.xt = log_ticks(x0, x1, target);
  } else {
    l.xa = {x0, x1, left, std::max(left + 8, right)};
    l.xt = nice_ticks(x0, x1, target);
  }
  return l;
}

void Plotter::panel(const Panel& p, const Rect& a, const Axis& xa, const Axis& ya, const Ticks& xt,
                    const Ticks& yt, bool bottom, bool top) {
  const float s = st_.s, fw = std::max(1.0f, std::round(1.0f * s));
  if (pal_.plot != pal_.background) c_.rect(a, pal_.plot);
  c_.clip(a);
  spans(a, xa, x0_, x1_);
  grid(a, xa, ya, xt, yt, fw);
  for (const HLine& h : p.hlines) {
    if (!std::isfinite(h.y)) continue;
    c_.hline(a.x0, a.x1, ya.map(h.y), color(h.color), h.width * s, h.dash);
  }
  for (const Series& se : p.series) series(se, xa, ya, 1.0f);
  marker_lines(a, xa);
  c_.unclip();
  c_.frame(a, pal_.frame, fw);
  tick_labels(a, xa, ya, xt, yt, bottom, fw);
  const auto [ylabel, ysize] = fit(p.ylabel, st_.label, a.h() - 4 * s);
  c_.text(st_.pad(), a.y0 + a.h() / 2, ylabel, ysize, pal_.text, Align::center, VAlign::top, true);
  if (top) marker_labels(a, xa);
}

// The figure's spans shaded over the part of [x0, x1] they cover.
void Plotter::spans(const Rect& a, const Axis& xa, double x0, double x1) {
  for (const Span& sp : f_.spans) {
    const float sx0 = xa.map(std::max(sp.x0, x0)), sx1 = xa.map(std::min(sp.x1, x1));
    if (sx1 > sx0) c_.rect({sx0, a.y0, sx1, a.y1}, pal_.span);
  }
}

void Plotter::grid(const Rect& a, const Axis& xa, const Axis& ya, const Ticks& xt, const Ticks& yt,
                   float fw) {
  for (double v : yt.values) {
    const float y = std::round(ya.map(v)) + 0.5f;
    if (y > a.y0 && y < a.y1) c_.hline(a.x0, a.x1, y, pal_.grid, fw, Dash::solid);
  }
  for (double v : xt.values) {
    const float x = std::round(xa.map(v)) + 0.5f;
    if (x > a.x0 && x < a.x1) c_.vline(x, a.y0, a.y1, pal_.grid, fw, Dash::solid);
  }
}

// Alarm and change lines across the panel, repeated alarms as ticks on its top edge.
void Plotter::marker_lines(const Rect& a, const Axis& xa) {
  const float s = st_.s;
  // Ticks that touch merge into one mark: thousands of alarms cost a few rectangles.
  std::vector<float> ticks;
  for (const Marker& m : f_.markers)
    if (m.kind == Marker::Kind::tick && m.x >= x0_ && m.x <= x1_) ticks.push_back(xa.map(m.x));
  std::sort(ticks.begin(), ticks.end());
  const float tw = 0.625f * s;
  for (std::size_t i = 0; i < ticks.size();) {
    const float from = ticks[i];
    float to = from;
    while (++i < ticks.size() && ticks[i] - to <= 2 * tw + 1.0f) to = ticks[i];
    c_.rect({from - tw, a.y0, to + tw, a.y0 + 7 * s}, pal_.alarm);
  }
  for (const Marker& m : f_.markers) {
    if (m.x < x0_ || m.x > x1_ || m.kind == Marker::Kind::tick) continue;
    const bool alarm = m.kind == Marker::Kind::alarm;
    c_.vline(xa.map(m.x), a.y0, a.y1, alarm ? pal_.alarm : pal_.change, (alarm ? 1.5f : 1.25f) * s,
             alarm ? Dash::solid : Dash::dashed);
  }
}

// Ticks and their labels outside the frame; x labels on the bottom panel only.
void Plotter::tick_labels(const Rect& a, const Axis& xa, const Axis& ya, const Ticks& xt,
                          const Ticks& yt, bool bottom, float fw) {
  const float s = st_.s;
  for (double v : yt.values) {
    if (!ya.holds(v)) continue;
    const float y = std::round(ya.map(v)) + 0.5f;
    c_.hline(a.x0 - 5 * s, a.x0, y, pal_.frame, fw, Dash::solid);
    c_.text(a.x0 - 8 * s, y, axis_label(v, yt), st_.tick, pal_.text, Align::right, VAlign::middle);
  }
  for (double v : xt.values) {
    if (!xa.holds(v)) continue;
    const float x = std::round(xa.map(v)) + 0.5f;
    c_.vline(x, a.y1, a.y1 + 5 * s, pal_.frame, fw, Dash::solid);
    if (bottom)
      c_.text(x, a.y1 + 8 * s, axis_label(v, xt), st_.tick, pal_.text, Align::center, VAlign::top);
  }
}

// The text at `size`, or smaller (down to 8 pt), or cut short with an ellipsis, so that it
// spans at most `room` pixels: an axis label never runs beside its neighbour panel.
std::pair<std::string, float> Plotter::fit(const std::string& text, float size, float room) {
  const float w = c_.text_width(text, size);
  if (w <= room) return {text, size};
  const float smaller = std::max(8.0f, size * room / w);
  if (c_.text_width(text, smaller) <= room) return {text, smaller};
  // Cut whole code points off the end (UTF-8 continuation bytes are 10xxxxxx).
  std::string cut = text;
  while (!cut.empty()) {
    while (!cut.empty() && (static_cast<unsigned char>(cut.back()) & 0xC0) == 0x80) cut.pop_back();
    if (!cut.empty()) cut.pop_back();  // the lead byte, or the ASCII character
    if (c_.text_width(cut + "\u2026", smaller) <= room) return {cut + "\u2026", smaller};
  }
  return {"", smaller};
}

// Labels above the top panel, left to right, skipping any that would overlap the previous.
void Plotter::marker_labels(const Rect& a, const Axis& xa) {
  float free_from = -1e9f;
  for (const Span& sp : f_.spans) {
    if (sp.label.empty() || sp.x1 <= x0_ || sp.x0 >= x1_) continue;
    const float x = xa.map(std::max(sp.x0, x0_)) + 4 * st_.s;
    if (c_.text_width(sp.label, st_.note) + 8 * st_.s < xa.map(std::min(sp.x1, x1_)) - x + 4)
      c_.text(x, a.y0 + 4 * st_.s, sp.label, st_.note, pal_.muted, Align::left, VAlign::top);
  }
  for (const Marker& m : f_.markers) {
    if (m.x < x0_ || m.x > x1_ || m.label.empty() || m.kind == Marker::Kind::tick) continue;
    const float x = xa.map(m.x), w = c_.text_width(m.label, st_.note);
    const float lx = std::min(x - w / 2, xa.p1 - w);
    if (lx < free_from) continue;
    const bool alarm = m.kind == Marker::Kind::alarm;
    c_.text(std::max(lx, 0.0f), a.y0 - 5 * st_.s, m.label, st_.note,
            alarm ? pal_.alarm : pal_.muted, Align::left, VAlign::bottom);
    free_from = lx + w + 10 * st_.s;
  }
}

// The line (stepped and on log axes through copies of its values in the axes' terms), the
// error bars, then the markers over both.
void Plotter::series(const Series& se, const Axis& xa, const Axis& ya, float width_factor) {
  const float w = se.width * st_.s * width_factor;
  if (se.line && !se.step && !xa.log && !ya.log) {
    line(se.x, se.y, xa, ya, color(se.color), w, se.dash);
  } else if (se.line) {
    const std::size_t n = std::min(se.x.size(), se.y.size());
    std::vector<double> x, y;
    x.reserve(se.step ? 2 * n : n);
    y.reserve(x.capacity());
    for (std::size_t i = 0; i < n; ++i) {
      x.push_back(xa.t(se.x[i]));
      y.push_back(ya.t(se.y[i]));
      if (se.step && i + 1 < n && std::isfinite(se.y[i]))
        x.push_back(xa.t(se.x[i + 1])), y.push_back(y.back());
    }
    const Axis lx{xa.lo, xa.hi, xa.p0, xa.p1}, ly{ya.lo, ya.hi, ya.p0, ya.p1};
    line(x, y, lx, ly, color(se.color), w, se.dash);
  }
  error_bars(se, xa, ya, width_factor);
  point_markers(se, xa, ya, width_factor);
}

// A polyline through (x, y) on linear axes, as bands where it is much denser than the pixels.
void Plotter::line(const std::vector<double>& x, const std::vector<double>& y, const Axis& xa,
                   const Axis& ya, Color c, float w, Dash dash) {
  // Dense: more than two samples a pixel column, where a band is the same picture for a
  // fraction of the triangles (llvmpipe's cost is per triangle).
  if (count_in(x, xa.lo, xa.hi) > 2 * static_cast<std::size_t>(std::fabs(xa.p1 - xa.p0))) {
    const Bands b = bands(x, y, xa.lo, xa.hi, xa.a(), xa.b(), ya.a(), ya.b());
    for (std::size_t r = 0; r < b.starts.size(); ++r) {
      const std::size_t first = b.starts[r];
      const std::size_t end = r + 1 < b.starts.size() ? b.starts[r + 1] : b.columns.size();
      c_.band(b.columns.data() + first, end - first, c, w, dash);
    }
    return;
  }
  const Runs runs = envelope(x, y, xa.lo, xa.hi, xa.a(), xa.b(), ya.a(), ya.b());
  for (std::size_t r = 0; r < runs.starts.size(); ++r) {
    const std::size_t b = runs.starts[r];
    const std::size_t e = r + 1 < runs.starts.size() ? runs.starts[r + 1] : runs.points.size();
    if (e > b) c_.polyline(runs.points.data() + b, e - b, c, w, dash);
  }
}

namespace {

// Whether pixel p is within `margin` of the axis's pixel range: what lies further is never seen.
bool near_axis(float p, const Axis& a, float margin) {
  return std::isfinite(p) && p >= std::min(a.p0, a.p1) - margin &&
         p <= std::max(a.p0, a.p1) + margin;
}

}  // namespace

// A vertical stroke from y_lo to y_hi at each point, capped at either end as wide as the marker.
void Plotter::error_bars(const Series& se, const Axis& xa, const Axis& ya, float width_factor) {
  const std::size_t n = std::min(se.x.size(), se.y.size());
  if (se.y_lo.size() != n || se.y_hi.size() != n) return;
  const float s = st_.s * width_factor, w = std::max(1.0f, 0.6f * se.width * s);
  const float cap = 0.5f * (se.marker == Shape::none ? 7.0f : se.marker_size) * s;
  const Color c = color(se.color);
  for (std::size_t i = 0; i < n; ++i) {
    if (!std::isfinite(se.x[i]) || !std::isfinite(se.y_lo[i]) || !std::isfinite(se.y_hi[i]))
      continue;
    const float x = xa.map(se.x[i]);
    if (!near_axis(x, xa, cap)) continue;
    const float lo = std::clamp(ya.map(se.y_lo[i]), -1e6f, 1e6f);
    const float hi = std::clamp(ya.map(se.y_hi[i]), -1e6f, 1e6f);
    c_.vline(x, lo, hi, c, w, Dash::solid);
    c_.hline(x - cap, x + cap, lo, c, w, Dash::solid);
    c_.hline(x - cap, x + cap, hi, c, w, Dash::solid);
  }
}

void Plotter::point_markers(const Series& se, const Axis& xa, const Axis& ya, float width_factor) {
  if (se.marker == Shape::none) return;
  const float half = 0.5f * se.marker_size * st_.s * width_factor;
  const Color c = color(se.color);
  const std::size_t n = std::min(se.x.size(), se.y.size());
  for (std::size_t i = 0; i < n; ++i) {
    if (!std::isfinite(se.x[i]) || !std::isfinite(se.y[i])) continue;
    const Point p{xa.map(se.x[i]), ya.map(se.y[i])};
    if (!near_axis(p.x, xa, half) || !near_axis(p.y, ya, half)) continue;
    c_.mark(p, half, se.marker, c);
    if (se.hollow) c_.mark(p, 0.55f * half, se.marker, pal_.plot);
  }
}

Color Plotter::color(int index) const {
  const int i = ((index % kPaletteSize) + kPaletteSize) % kPaletteSize;
  return i == 7 ? pal_.muted : pal_.series[i];
}

}  // namespace tubeguard::render
