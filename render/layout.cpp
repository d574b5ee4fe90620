#include "render/layout.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

namespace tubeguard::render {

Ticks nice_ticks(double lo, double hi, int target) {
  Ticks t;
  if (!(hi > lo) || !std::isfinite(lo) || !std::isfinite(hi)) return t;
  target = std::max(target, 2);
  // hi - lo overflows near the largest doubles; each divided first does not.
  const double raw = hi / target - lo / target;
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  const double norm = raw / mag;
  const double m = norm <= 1.0 + 1e-9 ? 1 : norm <= 2.0 + 1e-9 ? 2 : norm <= 5.0 + 1e-9 ? 5 : 10;
  t.step = m * mag;
  if (!std::isfinite(t.step)) t.step = std::numeric_limits<double>::max();
  t.decimals = std::max(0, -static_cast<int>(std::floor(std::log10(t.step) + 1e-9)));
  // Ticks as integer multiples of the step, so 0.1 + 0.2 never prints as 0.30000000000000004.
  const double first = std::ceil(lo / t.step - 1e-9);
  const double last = std::floor(hi / t.step + 1e-9);
  for (double i = first; i <= last && t.values.size() < 200; ++i)
    if (std::isfinite(i * t.step)) t.values.push_back(i * t.step);
  return t;
}

std::string tick_label(double v, int decimals) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", std::clamp(decimals, 0, 12), std::fabs(v));
  std::string s = buf;
  bool zero = s.find_first_not_of("0.") == std::string::npos;
  if (v < 0 && !zero) s = "\u2212" + s;
  return s;
}

Ticks log_ticks(double lo, double hi, int target) {
  Ticks t;
  t.log = true;
  if (!(hi > lo) || !(lo > 0) || !std::isfinite(hi)) return t;
  target = std::max(target, 2);
  const double a = std::log10(lo), b = std::log10(hi);
  const int k0 = static_cast<int>(std::ceil(a - 1e-9)), k1 = static_cast<int>(std::floor(b + 1e-9));
  if (k1 - k0 + 1 >= 2) {
    // Every k-th decade, the multiples of k, so that zooming out keeps 1 among the ticks.
    const int every = std::max(1, (k1 - k0 + target) / target);
    t.step = every;
    for (int k = static_cast<int>(std::ceil(double(k0) / every)) * every; k <= k1; k += every)
      t.values.push_back(std::pow(10.0, k));
    return t;
  }
  for (int k = static_cast<int>(std::floor(a)) - 1; k <= k1 + 1; ++k)
    for (const double m : {1.0, 2.0, 5.0}) {
      const double v = m * std::pow(10.0, k);
      if (v >= lo * (1 - 1e-12) && v <= hi * (1 + 1e-12)) t.values.push_back(v);
    }
  if (t.values.size() >= 2) return t;
  return nice_ticks(lo, hi, target);
}

std::string log_tick_label(double v) {
  if (!(v > 0) || !std::isfinite(v)) return tick_label(v, 0);
  const int k = static_cast<int>(std::floor(std::log10(v) + 1e-9));
  if (k >= -2 && k <= 2) return tick_label(v, std::max(0, -k));
  const long m = std::lround(v / std::pow(10.0, k));
  std::string s = std::to_string(m) + "e";
  if (k < 0) s += "\u2212";
  s += std::to_string(std::abs(k));
  return s;
}

std::string axis_label(double v, const Ticks& t) {
  return t.log ? log_tick_label(v) : tick_label(v, t.decimals);
}

namespace {

// Indices [lo, hi) of the samples with x in [x0, x1], widened by one sample on each side so
// lines run to the panel's edges; `inside` is the count before widening.
struct Span {
  std::size_t lo, hi, inside;
};
Span window(const std::vector<double>& x, std::size_t n, double x0, double x1) {
  Span w{static_cast<std::size_t>(std::lower_bound(x.begin(), x.begin() + n, x0) - x.begin()),
         static_cast<std::size_t>(std::upper_bound(x.begin(), x.begin() + n, x1) - x.begin()), 0};
  w.inside = w.hi > w.lo ? w.hi - w.lo : 0;
  if (w.lo > 0) --w.lo;
  if (w.hi < n) ++w.hi;
  return w;
}

// Per pixel column of a sorted run: its first, lowest, highest and last sample, written to
// the run's points in sample order when the column ends.
class ColumnPicks {
 public:
  ColumnPicks(Runs& out, const std::vector<double>& x, double ax, double bx)
      : out_(out), x_(x), ax_(ax), bx_(bx) {}

  void add(std::size_t i, long column, float py) {
    if (have_ && column == column_) {
      if (py < mn_.py) mn_ = {i, py};
      if (py > mx_.py) mx_ = {i, py};
      last_ = {i, py};
    } else {
      flush();
      column_ = column;
      first_ = mn_ = mx_ = last_ = {i, py};
      have_ = true;
    }
  }

  void flush() {
    if (!have_) return;
    const float px = static_cast<float>(ax_ * x_[first_.i] + bx_);
    Pick picks[4] = {first_, mn_, mx_, last_};
    std::sort(picks + 1, picks + 3, [](const Pick& a, const Pick& b) { return a.i < b.i; });
    std::size_t prev = static_cast<std::size_t>(-1);
    for (const Pick& p : picks) {
      if (p.i == prev) continue;
      prev = p.i;
      // Points inside one column keep their own x: near-vertical strokes stay where they are.
      const float qx = p.i == first_.i ? px : static_cast<float>(ax_ * x_[p.i] + bx_);
      out_.points.push_back({qx, p.py});
    }
    have_ = false;
  }

 private:
  struct Pick {
    std::size_t i;
    float py;
  };
  Runs& out_;
  const std::vector<double>& x_;
  double ax_, bx_;
  long column_ = 0;
  Pick first_{}, mn_{}, mx_{}, last_{};
  bool have_ = false;
};

}  // namespace

Runs envelope(const std::vector<double>& x, const std::vector<double>& y, double x0, double x1,
              double ax, double bx, double ay, double by) {
  Runs out;
  const std::size_t n = std::min(x.size(), y.size());
  if (n == 0) return out;
  const auto [lo, hi, inside] = window(x, n, x0, x1);
  const bool sorted = std::is_sorted(x.begin() + lo, x.begin() + hi);

  ColumnPicks picks(out, x, ax, bx);
  bool in_run = false;
  for (std::size_t i = lo; i < hi; ++i) {
    const double xi = x[i], yi = y[i];
    if (!std::isfinite(xi) || !std::isfinite(yi)) {
      picks.flush();
      in_run = false;
      continue;
    }
    const double pxd = ax * xi + bx;
    const float py = static_cast<float>(std::clamp(ay * yi + by, -1e6, 1e6));
    const long c = static_cast<long>(std::floor(std::clamp(pxd, -1e7, 1e7)));
    if (!in_run) {
      picks.flush();
      out.starts.push_back(out.points.size());
      in_run = true;
    }
    if (!sorted) {
      out.points.push_back({static_cast<float>(pxd), py});
      continue;
    }
    picks.add(i, c, py);
  }
  picks.flush();
  return out;
}

std::size_t count_in(const std::vector<double>& x, double x0, double x1) {
  return std::upper_bound(x.begin(), x.end(), x1) - std::lower_bound(x.begin(), x.end(), x0);
}

Bands bands(const std::vector<double>& x, const std::vector<double>& y, double x0, double x1,
            double ax, double bx, double ay, double by) {
  Bands out;
  const std::size_t n = std::min(x.size(), y.size());
  if (n == 0) return out;
  const auto [lo, hi, inside] = window(x, n, x0, x1);
  out.samples = inside;
  bool in_run = false, have = false;
  long column = 0;
  float prev = 0;
  Column cur{};
  for (std::size_t i = lo; i < hi; ++i) {
    if (!std::isfinite(x[i]) || !std::isfinite(y[i])) {
      if (have) out.columns.push_back(cur);
      in_run = have = false;
      continue;
    }
    const double px = std::clamp(ax * x[i] + bx, -1e7, 1e7);
    const float py = static_cast<float>(std::clamp(ay * y[i] + by, -1e6, 1e6));
    const long c = static_cast<long>(std::floor(px));
    if (!in_run) {
      out.starts.push_back(out.columns.size());
      in_run = true;
    }
    if (have && c == column) {
      cur.lo = std::min(cur.lo, py);
      cur.hi = std::max(cur.hi, py);
    } else {
      if (have) out.columns.push_back(cur);
      column = c;
      cur = {static_cast<float>(c) + 0.5f, py, py};
      // The segment from the previous sample ends here: its extent belongs to this column too.
      if (have) cur.lo = std::min(cur.lo, prev), cur.hi = std::max(cur.hi, prev);
      have = true;
    }
    prev = py;
  }
  if (have) out.columns.push_back(cur);
  return out;
}

}  // namespace tubeguard::render
