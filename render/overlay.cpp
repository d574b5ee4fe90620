// What is drawn over a panel's data: its legend and the zoomed inset, each in the corner where
// it hides the least.
#include <algorithm>
#include <cmath>
#include <limits>

#include "render/plot.hpp"

namespace tubeguard::render {

std::vector<Plotter::Entry> Plotter::entries(const Panel& p) const {
  std::vector<Entry> e;
  for (const Series& s : p.series)
    if (!s.label.empty())
      e.push_back(
          {s.label, color(s.color), s.width, s.dash, s.marker, s.marker_size, s.line, s.hollow});
  for (const HLine& h : p.hlines)
    if (!h.label.empty()) e.push_back({h.label, color(h.color), h.width, h.dash});
  return e;
}

namespace {

// Lines are sampled every few pixels across a box (interpolated between samples), so a sparse
// series and a dense one weigh alike: by how much of their stroke would be hidden.
constexpr float kStep = 3.0f;

// The samples of a line's stroke in `box`, whose y runs over [by0, by1] in data terms.
int hidden_stroke(const Series& s, const Rect& box, const Axis& xa, double by0, double by1) {
  const std::size_t n = std::min(s.x.size(), s.y.size());
  int count = 0;
  for (float px = box.x0; px <= box.x1; px += kStep) {
    const double xv = xa.inv(px);
    const std::size_t i = std::lower_bound(s.x.begin(), s.x.begin() + n, xv) - s.x.begin();
    if (i == 0 || i >= n) continue;
    const double x0 = s.x[i - 1], x1 = s.x[i], y0 = s.y[i - 1], y1 = s.y[i];
    const double yv = x1 > x0 ? y0 + (y1 - y0) * (xv - x0) / (x1 - x0) : y1;
    if (yv >= by0 && yv <= by1) ++count;
  }
  return count;
}

// Markers-only: a marker hidden weighs as much as a few samples of stroke.
int hidden_points(const Series& s, const Rect& box, const Axis& xa, double by0, double by1) {
  const std::size_t n = std::min(s.x.size(), s.y.size());
  const double bx0 = xa.inv(box.x0), bx1 = xa.inv(box.x1);
  int count = 0;
  for (std::size_t i = 0; i < n; ++i)
    if (s.x[i] >= bx0 && s.x[i] <= bx1 && s.y[i] >= by0 && s.y[i] <= by1) count += 4;
  return count;
}

}  // namespace

// How much of the panel's data a box would hide: the corner with the least wins, as
// matplotlib's "best" legend placement does.
int Plotter::crowding(const Panel& p, const Rect& box, const Axis& xa, const Axis& ya) const {
  int count = 0;
  const double by0 = ya.inv(box.y1), by1 = ya.inv(box.y0);
  for (const Series& s : p.series) {
    if (std::min(s.x.size(), s.y.size()) == 0) continue;
    count += s.line ? hidden_stroke(s, box, xa, by0, by1) : hidden_points(s, box, xa, by0, by1);
  }
  for (const HLine& h : p.hlines)
    if (h.y >= by0 && h.y <= by1) count += static_cast<int>(box.w() / kStep);
  return count;
}

// Boxes of w x h in the corners of `a`: top right, top left, bottom right, bottom left.
std::array<Rect, 4> Plotter::corners(const Rect& a, float w, float h) const {
  const float m = 8 * st_.s;
  return {Rect{a.x1 - m - w, a.y0 + m, a.x1 - m, a.y0 + m + h},
          Rect{a.x0 + m, a.y0 + m, a.x0 + m + w, a.y0 + m + h},
          Rect{a.x1 - m - w, a.y1 - m - h, a.x1 - m, a.y1 - m},
          Rect{a.x0 + m, a.y1 - m - h, a.x0 + m + w, a.y1 - m}};
}

// The box of the panel's title in its top-left corner, when it has one that fits.
std::optional<Rect> Plotter::title_box(const Panel& p, const Rect& a) {
  if (p.title.empty()) return std::nullopt;
  const float s = st_.s, pad = 6 * s, m = 8 * s;
  const float w = c_.text_width(p.title, st_.legend) + 2 * pad, h = st_.legend * s * 1.45f + pad;
  if (w > a.w() - 2 * m || h > a.h() - 2 * m) return std::nullopt;
  return Rect{a.x0 + m, a.y0 + m, a.x0 + m + w, a.y0 + m + h};
}

void Plotter::panel_title(const Panel& p, const Rect& a) {
  const std::optional<Rect> box = title_box(p, a);
  if (!box) return;
  const float s = st_.s;
  c_.rect(*box, pal_.legend_bg);
  c_.frame(*box, pal_.grid, std::max(1.0f, std::round(s)));
  c_.text(box->x0 + 6 * s, (box->y0 + box->y1) / 2, p.title, st_.legend, pal_.text, Align::left,
          VAlign::middle);
}

void Plotter::legend(const Panel& p, const Rect& a, const Axis& xa, const Axis& ya) {
  if (!p.legend) return;
  const std::vector<Entry> es = entries(p);
  if (es.empty()) return;
  const float s = st_.s, row = st_.legend * s * 1.45f, sample = 26 * s, pad = 7 * s;
  float tw = 0;
  for (const Entry& e : es) tw = std::max(tw, c_.text_width(e.label, st_.legend));
  const float w = pad * 3 + sample + tw, h = pad * 2 + row * es.size();
  if (w > a.w() - 16 * s || h > a.h() - 16 * s) return;  // no room: a legend would hide all
  int best = 0, best_count = std::numeric_limits<int>::max();
  const auto cs = corners(a, w, h);
  const std::optional<Rect> title = title_box(p, a);
  for (int i = 0; i < 4; ++i) {
    if (inset_box_ && cs[i].intersects(*inset_box_)) continue;
    if (title && cs[i].intersects(*title)) continue;
    const int n = crowding(p, cs[i], xa, ya);
    if (n < best_count) best = i, best_count = n;
  }
  const Rect box = cs[best];
  c_.rect(box, pal_.legend_bg);
  c_.frame(box, pal_.grid, std::max(1.0f, std::round(s)));
  for (std::size_t i = 0; i < es.size(); ++i) {
    const float cy = box.y0 + pad + row * (i + 0.5f);
    if (es[i].line)
      c_.hline(box.x0 + pad, box.x0 + pad + sample, cy, es[i].color, es[i].width * s, es[i].dash);
    const Point at{box.x0 + pad + sample / 2, cy};
    c_.mark(at, 0.5f * es[i].marker_size * s, es[i].marker, es[i].color);
    if (es[i].hollow) c_.mark(at, 0.275f * es[i].marker_size * s, es[i].marker, pal_.legend_bg);
    c_.text(box.x0 + pad * 2 + sample, cy, es[i].label, st_.legend, pal_.text, Align::left,
            VAlign::middle);
  }
}

void Plotter::inset(const Inset& in, const Rect& host, const Axis& xa,
                    const std::vector<Axis>& ys) {
  const float s = st_.s;
  const Panel& hp = f_.panels[in.host];
  auto [ylo, yhi] = data_range(hp, in.panels, f_.panels, in.x0, in.x1, false);
  yhi += 0.06 * (yhi - ylo);  // headroom: a series at its maximum stays off the frame
  const float w = std::round(host.w() * 0.36f), h = std::round(host.h() * 0.52f);
  // Too small to read: left out, as a legend without room is (the panel stays whole).
  if (w < 60 * s || h < 40 * s) return;
  // Room for its own tick labels on the left and below.
  const float lm = 44 * s, bm = 18 * s;
  const auto cs = corners(host, w + lm, h + bm);
  int best = 1, best_count = std::numeric_limits<int>::max();
  for (int i : {1, 0, 3, 2}) {
    const int n = crowding(hp, cs[i], xa, ys[in.host]);
    if (n < best_count) best = i, best_count = n;
  }
  const Rect outer = cs[best];
  inset_box_ = outer;
  const Rect a{outer.x0 + lm, outer.y0, outer.x1, outer.y1 - bm};
  const Axis ix{in.x0, in.x1, a.x0, a.x1};
  const Axis iy{ylo, yhi, a.y1, a.y0};
  inset_window(host, xa, ys[in.host], ix, iy);
  c_.rect({outer.x0 - 2 * s, outer.y0 - 2 * s, outer.x1 + 2 * s, outer.y1 + 2 * s}, pal_.legend_bg);
  c_.rect(a, pal_.plot);
  inset_plot(in, a, ix, iy);
}

// The inset's window boxed on the host panel (axes hx, hy).
void Plotter::inset_window(const Rect& host, const Axis& hx, const Axis& hy, const Axis& ix,
                           const Axis& iy) {
  const float wx0 = hx.map(ix.lo), wx1 = hx.map(ix.hi);
  const float wy0 = std::max(host.y0, hy.map(iy.hi)), wy1 = std::min(host.y1, hy.map(iy.lo));
  c_.clip(host);
  const Point box[5] = {{wx0, wy0}, {wx1, wy0}, {wx1, wy1}, {wx0, wy1}, {wx0, wy0}};
  c_.polyline(box, 5, pal_.frame, 1.25f * st_.s, Dash::solid);
  c_.unclip();
}

// The inset's own plot in `a`: spans, grid, the host's reference lines, the series of its
// panels, then frame and tick labels.
void Plotter::inset_plot(const Inset& in, const Rect& a, const Axis& ix, const Axis& iy) {
  const float s = st_.s;
  const Panel& hp = f_.panels[in.host];
  const Ticks xt = nice_ticks(ix.lo, ix.hi, 4), yt = nice_ticks(iy.lo, iy.hi, 4);
  const float fw = std::max(1.0f, std::round(s));
  c_.clip(a);
  spans(a, ix, ix.lo, ix.hi);
  for (double v : yt.values)
    c_.hline(a.x0, a.x1, std::round(iy.map(v)) + 0.5f, pal_.grid, fw, Dash::solid);
  for (const HLine& hl : hp.hlines)
    if (hl.y > iy.lo && hl.y < iy.hi)
      c_.hline(a.x0, a.x1, iy.map(hl.y), color(hl.color), hl.width * s, hl.dash);
  if (in.panels.empty()) {
    for (const Series& se : hp.series) series(se, ix, iy, 0.8f);
  } else {
    for (int i : in.panels)
      for (const Series& se : f_.panels[i].series) series(se, ix, iy, 0.8f);
  }
  c_.unclip();
  c_.frame(a, pal_.frame, fw);
  for (double v : yt.values) {
    if (v < iy.lo || v > iy.hi) continue;
    c_.text(a.x0 - 5 * s, std::round(iy.map(v)) + 0.5f, tick_label(v, yt.decimals), st_.note,
            pal_.text, Align::right, VAlign::middle);
  }
  for (double v : xt.values) {
    if (v < ix.lo || v > ix.hi) continue;
    c_.text(std::round(ix.map(v)) + 0.5f, a.y1 + 4 * s, tick_label(v, xt.decimals), st_.note,
            pal_.text, Align::center, VAlign::top);
  }
}

}  // namespace tubeguard::render
