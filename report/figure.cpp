#include "report/figure.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>

#include "api/version.hpp"

namespace tubeguard::report {
namespace {

using api::Trace;
using render::RenderError;

double parse_number(std::string_view key, std::string_view v) {
  double d = 0;
  const auto r = std::from_chars(v.data(), v.data() + v.size(), d);
  if (v.empty() || r.ec != std::errc() || r.ptr != v.data() + v.size() || !std::isfinite(d))
    throw RenderError(std::string(key),
                      "not a finite number: '" + std::string(v.substr(0, 40)) + "'");
  return d;
}

int parse_int(std::string_view key, std::string_view v) {
  long n = 0;
  const auto r = std::from_chars(v.data(), v.data() + v.size(), n);
  if (v.empty() || r.ec != std::errc() || r.ptr != v.data() + v.size())
    throw RenderError(std::string(key), "not an integer: '" + std::string(v.substr(0, 40)) + "'");
  if (n < render::kMinSide || n > render::kMaxSide)
    throw RenderError(std::string(key), "must be from " + std::to_string(render::kMinSide) +
                                            " to " + std::to_string(render::kMaxSide));
  return static_cast<int>(n);
}

// Up to millisecond precision without trailing zeros: "56.5", "12346.6", "0.015".
std::string fmt(double v) {
  char buf[48];
  if (std::fabs(v) >= 1e9 || (v != 0 && std::fabs(v) < 1e-3)) {
    std::snprintf(buf, sizeof buf, "%.4g", v);
    return buf;
  }
  std::snprintf(buf, sizeof buf, "%.3f", v);
  std::string s = buf;
  while (s.back() == '0') s.pop_back();
  if (s.back() == '.') s.pop_back();
  return s == "-0" ? "0" : s;
}

// The samples of [from, to] only: a zoomed plot of a long run copies no more than it shows.
struct Window {
  std::size_t lo = 0, hi = 0;
  Trace::Column slice(const Trace::Column& c) const {
    if (c.size() < hi) return {};
    return Trace::Column(c.begin() + lo, c.begin() + hi);
  }
};

bool varies(const Trace::Column& c, const Window& w) {
  for (std::size_t i = w.lo + 1; i < w.hi && i < c.size(); ++i)
    if (c[i] != c[w.lo]) return true;
  return false;
}

// A parameter as a reference line when it is constant, as a stepped series when it changes.
void parameter(render::Panel& p, const Trace::Column& t, const Trace::Column& c, const Window& w,
               const std::string& label, int color, render::Dash dash) {
  if (c.size() < w.hi || w.hi == w.lo) return;
  if (!varies(c, w)) {
    p.hlines.push_back({c[w.lo], label, color, dash, 1.5f});
    return;
  }
  render::Series s{label, {}, {}, color, 1.5f, dash};
  for (std::size_t i = w.lo; i < w.hi; ++i) {
    if (i > w.lo && c[i] != c[i - 1]) {
      s.x.push_back(t[i]);
      s.y.push_back(c[i - 1]);
    }
    s.x.push_back(t[i]);
    s.y.push_back(c[i]);
  }
  p.series.push_back(std::move(s));
}

bool any_nonzero(const Trace::Column& c, const Window& w) {
  for (std::size_t i = w.lo; i < w.hi && i < c.size(); ++i)
    if (c[i] != 0.0 && !std::isnan(c[i])) return true;
  return false;
}

void need(const Trace::Column& c, const char* panel, const char* column) {
  if (c.empty())
    throw RenderError("panels", std::string("'") + panel + "' needs the column '" + column +
                                    "', which the samples do not have");
}

std::string subscript(const char* stem, int i, int n) {
  return n > 1 ? stem + std::to_string(i + 1) : stem;
}

}  // namespace

const std::vector<std::string>& report_panels() {
  static const std::vector<std::string> names = {"levels", "input", "residual", "cusum", "attack"};
  return names;
}

void set_report_option(ReportOptions& o, std::string_view key, std::string_view value) {
  if (key == "panels") {
    o.panels.clear();
    for (std::size_t b = 0;;) {
      const std::size_t e = value.find(',', b);
      const std::string name(value.substr(b, e == std::string_view::npos ? e : e - b));
      const auto& known = report_panels();
      if (std::find(known.begin(), known.end(), name) == known.end())
        throw RenderError("panels", "unknown panel '" + name.substr(0, 40) +
                                        "' (levels, input, residual, cusum, attack)");
      if (std::find(o.panels.begin(), o.panels.end(), name) == o.panels.end())
        o.panels.push_back(name);
      if (e == std::string_view::npos) break;
      b = e + 1;
    }
  } else if (key == "from") {
    o.from = parse_number(key, value);
  } else if (key == "to") {
    o.to = parse_number(key, value);
  } else if (key == "inset") {
    const std::size_t colon = value.find(':');
    if (colon == std::string_view::npos) throw RenderError("inset", "must be T0:T1");
    const double t0 = parse_number(key, value.substr(0, colon));
    const double t1 = parse_number(key, value.substr(colon + 1));
    if (!(t0 < t1)) throw RenderError("inset", "must be T0:T1 with T0 < T1");
    o.inset = {t0, t1};
  } else if (key == "width") {
    o.width = parse_int(key, value);
  } else if (key == "height") {
    o.height = parse_int(key, value);
  } else if (key == "scale") {
    o.scale = parse_number(key, value);
    if (o.scale < render::kMinScale || o.scale > render::kMaxScale)
      throw RenderError("scale", "must be from 0.5 to 4");
  } else if (key == "theme") {
    if (value == "light") {
      o.theme = render::Theme::light;
    } else if (value == "dark") {
      o.theme = render::Theme::dark;
    } else {
      throw RenderError("theme", "must be light or dark");
    }
  } else {
    throw RenderError(std::string(key.substr(0, 40)), "unknown plot option");
  }
}

render::Figure report_figure(const api::Trace& tr, const ReportOptions& o) {
  using render::Dash;
  render::Figure f;
  f.title = o.title;
  f.width = o.width;
  f.height = o.height;
  f.scale = o.scale;
  f.theme = o.theme;
  f.text = {{"Title", o.title.empty() ? "tubeguard run" : o.title},
            {"Software", "tubeguard " TUBEGUARD_VERSION}};
  if (!o.title.empty()) f.text.emplace_back("Scenario", o.title);
  if (o.panels.empty()) throw RenderError("panels", "at least one panel is needed");
  if (tr.size() == 0) throw RenderError("samples", "there are no samples to plot");

  const Trace::Column& t = tr.t;
  const double t_first = t.front(), t_last = t.back();
  const double from = o.from.value_or(t_first), to = o.to.value_or(t_last);
  if (!(from < to) && !(from == to && t_first == t_last && !o.from && !o.to))
    throw RenderError(o.from ? "from" : "to", "the window must have from < to");
  Window w;
  // One sample either side, so lines reach the frame.
  w.lo = std::lower_bound(t.begin(), t.end(), from) - t.begin();
  w.hi = std::upper_bound(t.begin(), t.end(), to) - t.begin();
  if (w.hi <= w.lo)
    throw RenderError(o.from ? "from" : "to", "no samples between " + fmt(from) + " and " +
                                                  fmt(to) + " s (the run has " + fmt(t_first) +
                                                  " to " + fmt(t_last) + " s)");
  if (w.lo > 0) --w.lo;
  if (w.hi < t.size()) ++w.hi;
  if (w.hi <= w.lo) throw RenderError("from", "no samples between from and to");
  if (from < to) f.xlim = {from, to};
  const Trace::Column tw = w.slice(t);

  auto series = [&](const Trace::Column& c, std::string label, int color, Dash dash,
                    float width = 2.0f) {
    return render::Series{std::move(label), tw, w.slice(c), color, width, dash};
  };

  int residual_panel = -1, cusum_panel = -1;
  for (const std::string& name : o.panels) {
    render::Panel p;
    if (name == "levels") {
      p.ylabel = "level [m]";
      if (tr.x.empty() || tr.x[0].empty()) need({}, "levels", "x1");
      bool deceived = false;
      for (const auto& c : tr.ya) deceived = deceived || any_nonzero(c, w);
      for (int i = 0; i < tr.nx; ++i) {
        p.series.push_back(series(tr.x[i], "h" + std::to_string(i + 1) + " true", i, Dash::solid));
        if (deceived && i < static_cast<int>(tr.y.size()) && !tr.y[i].empty() &&
            any_nonzero(tr.ya[i], w))
          p.series.push_back(
              series(tr.y[i], "y" + std::to_string(i + 1) + " measured", i, Dash::dashed, 1.5f));
      }
      // Setpoints: one line per distinct setpoint column (the tanks track h2; h1's entry is
      // its steady state).
      bool same = true;
      for (const auto& c : tr.setpoint) same = same && c == tr.setpoint[0];
      for (int i = 0; i < static_cast<int>(tr.setpoint.size()) && !(same && i > 0); ++i)
        parameter(p, t, tr.setpoint[i], w, same ? "setpoint" : subscript("setpoint ", i, tr.nx),
                  same ? 7 : i, Dash::dotted);
      if (o.brim) p.hlines.push_back({*o.brim, "brim", 7, Dash::solid, 1.5f});
    } else if (name == "input") {
      p.ylabel = "pump rate u";
      if (tr.u.empty() || tr.u[0].empty()) need({}, "input", "u");
      for (int i = 0; i < tr.nu; ++i) {
        p.series.push_back(
            series(tr.u[i], subscript("u", i, tr.nu) + " commanded", 0, Dash::solid));
        bool differs = false;
        if (i < static_cast<int>(tr.u_applied.size()) && tr.u_applied[i].size() == t.size())
          for (std::size_t k = w.lo; k < w.hi && !differs; ++k)
            differs = tr.u_applied[i][k] != tr.u[i][k];
        if (differs)
          p.series.push_back(series(tr.u_applied[i], subscript("u", i, tr.nu) + " applied", 3,
                                    Dash::dashed, 1.5f));
      }
      for (std::size_t i = 0; i < o.u_bounds.size(); ++i) {
        p.hlines.push_back({o.u_bounds[i].lo, i == 0 ? "bounds" : "", 7, Dash::dotted, 1.25f});
        p.hlines.push_back({o.u_bounds[i].hi, "", 7, Dash::dotted, 1.25f});
      }
    } else if (name == "residual") {
      p.ylabel = "residual \u2016y \u2212 ref\u2016";
      need(tr.residual, "residual", "residual");
      residual_panel = static_cast<int>(f.panels.size());
      p.series.push_back(series(tr.residual, "residual", 0, Dash::solid));
      parameter(p, t, tr.delta, w, "\u03b4 (drift)", 1, Dash::dashed);
      parameter(p, t, tr.radius, w, "\u03b5 (tube radius)", 2, Dash::dotted);
    } else if (name == "cusum") {
      p.ylabel = "CUSUM S";
      need(tr.cusum, "cusum", "cusum");
      cusum_panel = static_cast<int>(f.panels.size());
      p.series.push_back(series(tr.cusum, "S", 2, Dash::solid));
      parameter(p, t, tr.threshold, w, "\u03b3 (threshold)", 3, Dash::dashed);
    } else if (name == "attack") {
      p.ylabel = "injected signal";
      for (int i = 0; i < static_cast<int>(tr.ya.size()); ++i)
        if (any_nonzero(tr.ya[i], w))
          p.series.push_back(series(tr.ya[i], "sensor " + std::to_string(i + 1), i, Dash::solid));
      for (int i = 0; i < static_cast<int>(tr.ua.size()); ++i)
        if (any_nonzero(tr.ua[i], w))
          p.series.push_back(series(tr.ua[i],
                                    tr.nu > 1 ? "actuator " + std::to_string(i + 1) : "actuator",
                                    3 + i, Dash::solid));
      if (p.series.empty()) p.hlines.push_back({0.0, "no attack", 7, Dash::solid, 1.5f});
    }
    f.panels.push_back(std::move(p));
  }

  // Attack windows: where attacks are active, or where a signal is injected in older files.
  auto active = [&](std::size_t k) {
    if (tr.attacks.size() == t.size()) return tr.attacks[k] > 0;
    for (const auto& c : tr.ya)
      if (c.size() == t.size() && c[k] != 0.0) return true;
    for (const auto& c : tr.ua)
      if (c.size() == t.size() && c[k] != 0.0) return true;
    return false;
  };
  const double dt = t.size() > 1 ? t[1] - t[0] : 0.0;
  for (std::size_t k = 0; k < t.size();) {
    if (!active(k)) {
      ++k;
      continue;
    }
    const std::size_t b = k;
    while (k < t.size() && active(k)) ++k;
    f.spans.push_back({t[b], t[k - 1] + dt, "attack"});
  }

  // Under a sustained attack the CUSUM restarts and alarms again every few steps: the first
  // alarm of each episode gets a line and a label, the rest a tick, so the panels stay legible.
  constexpr double kEpisodeGap = 5.0;  // seconds without an alarm that end an episode
  // At most one tick per pixel: a day-long attack raises hundreds of thousands of alarms.
  const double pixel = (t[w.hi - 1] - t[w.lo]) / std::max(o.width, 1);
  double last_alarm = -1e300, last_tick = -1e300;
  if (tr.alarm.size() == t.size())
    for (std::size_t k = 0; k < w.hi; ++k)
      if (tr.alarm[k] != 0.0) {
        const bool first = t[k] - last_alarm > kEpisodeGap;
        last_alarm = t[k];
        if (k < w.lo) continue;
        if (!first && t[k] - last_tick < pixel) continue;
        if (!first) last_tick = t[k];
        f.markers.push_back({t[k], first ? "alarm " + fmt(t[k]) + " s" : "",
                             first ? render::Marker::Kind::alarm : render::Marker::Kind::tick});
      }
  const std::size_t first_change = f.markers.size();
  auto change = [&](const Trace::Column& c, std::size_t k, const char* what) {
    if (c.size() != t.size() || k == 0 || c[k] == c[k - 1] || std::isnan(c[k])) return;
    const std::string label = std::string(what) + fmt(c[k]);
    // Both tanks' setpoints changed at once: one marker.
    for (std::size_t i = first_change; i < f.markers.size(); ++i)
      if (f.markers[i].x == t[k] && f.markers[i].label == label) return;
    f.markers.push_back({t[k], label, render::Marker::Kind::change});
  };
  for (std::size_t k = std::max<std::size_t>(w.lo, 1); k < w.hi; ++k) {
    if (tr.tube.size() == t.size() && tr.tube[k] != tr.tube[k - 1])
      f.markers.push_back(
          {t[k], tr.tube[k] != 0.0 ? "tube on" : "tube off", render::Marker::Kind::change});
    change(tr.radius, k, "\u03b5 = ");
    change(tr.delta, k, "\u03b4 = ");
    change(tr.threshold, k, "\u03b3 = ");
    for (const auto& c : tr.setpoint) change(c, k, "setpoint ");
  }

  if (o.inset) {
    render::Inset in;
    in.x0 = o.inset->first;
    in.x1 = o.inset->second;
    in.host = residual_panel >= 0 ? residual_panel : cusum_panel;
    if (in.host < 0) throw RenderError("inset", "needs the residual or the cusum panel");
    for (int i : {residual_panel, cusum_panel})
      if (i >= 0) in.panels.push_back(i);
    f.inset = in;
  }
  return f;
}

}  // namespace tubeguard::report
