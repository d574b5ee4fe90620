#include "report/figure.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>

#include "api/scenario.hpp"
#include "api/version.hpp"

namespace tubeguard::report {
namespace {

using api::Trace;
using render::Dash;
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

// The figure's frame: size, theme, title and the PNG's text chunks.
render::Figure blank_figure(const ReportOptions& o) {
  render::Figure f;
  f.title = o.title;
  f.width = o.width;
  f.height = o.height;
  f.scale = o.scale;
  f.theme = o.theme;
  f.text = {{"Title", o.title.empty() ? "tubeguard run" : o.title},
            {"Software", "tubeguard " TUBEGUARD_VERSION}};
  if (!o.title.empty()) f.text.emplace_back("Scenario", o.title);
  return f;
}

// The time window asked for: [from, to] of the options, the run's extent where not given.
std::pair<double, double> limits(const Trace::Column& t, const ReportOptions& o) {
  return {o.from.value_or(t.front()), o.to.value_or(t.back())};
}

// The samples of the window, with one sample either side so that lines reach the frame.
// Throws when the window is empty or holds no sample.
Window window(const Trace::Column& t, const ReportOptions& o) {
  const double t_first = t.front(), t_last = t.back();
  const auto [from, to] = limits(t, o);
  if (!(from < to) && !(from == to && t_first == t_last && !o.from && !o.to))
    throw RenderError(o.from ? "from" : "to", "the window must have from < to");
  Window w;
  w.lo = std::lower_bound(t.begin(), t.end(), from) - t.begin();
  w.hi = std::upper_bound(t.begin(), t.end(), to) - t.begin();
  if (w.hi <= w.lo)
    throw RenderError(o.from ? "from" : "to", "no samples between " + fmt(from) + " and " +
                                                  fmt(to) + " s (the run has " + fmt(t_first) +
                                                  " to " + fmt(t_last) + " s)");
  if (w.lo > 0) --w.lo;
  if (w.hi < t.size()) ++w.hi;
  if (w.hi <= w.lo) throw RenderError("from", "no samples between from and to");
  return w;
}

// The samples a panel draws from: the trace cut to the window.
struct Source {
  const Trace& tr;
  const Window& w;
  Trace::Column t;  // the window's times, shared by every series

  render::Series series(const Trace::Column& c, std::string label, int color, Dash dash,
                        float width = 2.0f) const {
    return render::Series{std::move(label), t, w.slice(c), color, width, dash};
  }
};

// The state output i measures (ReportOptions::measured).
int measured_state(const std::vector<int>& measured, int i) {
  return i < static_cast<int>(measured.size()) ? measured[i] : i;
}

// Setpoints: one line per distinct setpoint column, in the colour of the level it sets (the
// coupled tanks track h2; h1's entry is its steady state).
void setpoints(render::Panel& p, const Source& s, const std::vector<int>& measured) {
  const Trace& tr = s.tr;
  // A computed output's setpoint is in its own units, not the states': it is not drawn here.
  std::vector<int> drawn;
  for (int i = 0; i < static_cast<int>(tr.setpoint.size()); ++i)
    if (measured_state(measured, i) >= 0) drawn.push_back(i);
  bool same = true;
  for (const int i : drawn) same = same && tr.setpoint[i] == tr.setpoint[drawn[0]];
  const int n = static_cast<int>(tr.setpoint.size());
  for (std::size_t k = 0; k < drawn.size() && !(same && k > 0); ++k) {
    const int i = drawn[k];
    parameter(p, tr.t, tr.setpoint[i], s.w, same ? "setpoint" : subscript("setpoint ", i, n),
              same ? 7 : measured_state(measured, i), Dash::dotted);
  }
}

// The name of entry i of a model's list, else the generic stem1, stem2, ... (`single`: the stem
// alone when there is one entry, as the CSV names a single input "u").
std::string name_of(const std::vector<api::Label>& labels, const char* stem, int i, int n,
                    bool single = false) {
  if (i < static_cast<int>(labels.size())) return labels[static_cast<std::size_t>(i)].name;
  return single ? subscript(stem, i, n) : stem + std::to_string(i + 1);
}

// An axis label from the model's units: "state [m]", "state [mol/L, K]" (distinct units in
// order, "-" for a dimensionless one among others), "state" when nothing has a unit. `lead`
// names the one quantity when there is a single one ("input u").
std::string axis_label(std::string lead, const std::vector<api::Label>& labels) {
  std::vector<std::string> units;
  bool any = false;
  for (const api::Label& l : labels) {
    any = any || !l.unit.empty();
    if (std::find(units.begin(), units.end(), l.unit) == units.end()) units.push_back(l.unit);
  }
  if (!any) return lead;
  std::string list;
  for (const std::string& u : units) list += (list.empty() ? "" : ", ") + (u.empty() ? "-" : u);
  return lead + " [" + list + "]";
}

// The highest finite safety limit of the states, if any has one.
std::optional<double> highest_limit(const std::vector<double>& limits) {
  std::optional<double> top;
  for (const double l : limits)
    if (std::isfinite(l) && (!top || l > *top)) top = l;
  return top;
}

// Every true state (those no sensor reads marked so), the measurements where an attack deceives
// the sensors, in the colour of the state each reads, setpoints and the highest safety limit.
render::Panel levels_panel(const Source& s, const ReportOptions& o) {
  const Trace& tr = s.tr;
  const api::PlantLabels& names = o.labels;
  render::Panel p;
  p.ylabel = axis_label("state", names.states);
  if (tr.x.empty() || tr.x[0].empty()) need({}, "levels", "x1");
  bool deceived = false;
  for (const auto& c : tr.ya) deceived = deceived || any_nonzero(c, s.w);
  const int ny = static_cast<int>(tr.y.size());
  std::vector<bool> read(static_cast<std::size_t>(tr.nx), ny >= tr.nx);
  for (int i = 0; i < ny; ++i)
    if (const int x = measured_state(o.measured, i); x >= 0 && x < tr.nx) read[x] = true;
  for (int i = 0; i < tr.nx; ++i) {
    const std::string x = name_of(names.states, "x", i, tr.nx);
    p.series.push_back(
        s.series(tr.x[i], x + (read[i] ? " true" : " true (unmeasured)"), i, Dash::solid));
    for (int m = 0; m < ny && deceived; ++m) {
      if (measured_state(o.measured, m) != i || tr.y[m].empty() ||
          m >= static_cast<int>(tr.ya.size()) || !any_nonzero(tr.ya[m], s.w))
        continue;
      const std::string y = name_of(names.outputs, "y", m, ny);
      std::string label = y + " measured";
      // Which state a sensor reads goes without saying when it bears the state's name (or, in
      // generic names, its number).
      const bool said = m < static_cast<int>(names.outputs.size()) ? y == x : m == i;
      if (!said) label.append(" (").append(x).append(")");
      p.series.push_back(s.series(tr.y[m], std::move(label), i, Dash::dashed, 1.5f));
    }
  }
  setpoints(p, s, o.measured);
  if (const std::optional<double> limit = highest_limit(names.limits))
    p.hlines.push_back({*limit, "limit", 7, Dash::solid, 1.5f});
  return p;
}

// Whether the applied input of actuator i differs from the commanded one in the window.
bool tampered(const Source& s, int i) {
  const Trace& tr = s.tr;
  if (i >= static_cast<int>(tr.u_applied.size()) || tr.u_applied[i].size() != tr.t.size())
    return false;
  for (std::size_t k = s.w.lo; k < s.w.hi; ++k)
    if (tr.u_applied[i][k] != tr.u[i][k]) return true;
  return false;
}

// Commanded inputs, the applied ones where an attack alters them, and the input bounds.
render::Panel input_panel(const Source& s, const std::vector<engine::Interval>& u_bounds,
                          const std::vector<api::Label>& names) {
  const Trace& tr = s.tr;
  render::Panel p;
  p.ylabel = axis_label(tr.nu == 1 ? "input " + name_of(names, "u", 0, 1, true) : "input", names);
  if (tr.u.empty() || tr.u[0].empty()) need({}, "input", "u");
  // One colour per input (the first's are those of a single input).
  for (int i = 0; i < tr.nu; ++i) {
    const std::string u = name_of(names, "u", i, tr.nu, true);
    p.series.push_back(s.series(tr.u[i], u + " commanded", i, Dash::solid));
    if (tampered(s, i))
      p.series.push_back(s.series(tr.u_applied[i], u + " applied", 3 + i, Dash::dashed, 1.5f));
  }
  for (std::size_t i = 0; i < u_bounds.size(); ++i) {
    p.hlines.push_back({u_bounds[i].lo, i == 0 ? "bounds" : "", 7, Dash::dotted, 1.25f});
    p.hlines.push_back({u_bounds[i].hi, "", 7, Dash::dotted, 1.25f});
  }
  return p;
}

render::Panel residual_panel(const Source& s) {
  const Trace& tr = s.tr;
  render::Panel p;
  p.ylabel = "residual \u2016y \u2212 ref\u2016";
  need(tr.residual, "residual", "residual");
  p.series.push_back(s.series(tr.residual, "residual", 0, Dash::solid));
  parameter(p, tr.t, tr.delta, s.w, "\u03b4 (drift)", 1, Dash::dashed);
  parameter(p, tr.t, tr.radius, s.w, "\u03b5 (tube radius)", 2, Dash::dotted);
  return p;
}

render::Panel cusum_panel(const Source& s) {
  const Trace& tr = s.tr;
  render::Panel p;
  p.ylabel = "CUSUM S";
  need(tr.cusum, "cusum", "cusum");
  p.series.push_back(s.series(tr.cusum, "S", 2, Dash::solid));
  parameter(p, tr.t, tr.threshold, s.w, "\u03b3 (threshold)", 3, Dash::dashed);
  return p;
}

// Every watching detector's statistic over its threshold, so that detectors of any kind share
// one axis: a line crossing 1 is an alarm. Above 4 the line is cut at the frame, where it says
// nothing more than "far beyond".
render::Panel detectors_panel(const Source& s) {
  const Trace& tr = s.tr;
  render::Panel p;
  p.ylabel = "statistic / threshold";
  if (tr.detector_level.empty())
    throw RenderError("panels",
                      "'detectors' needs NAME_level columns of watching detectors, "
                      "which the samples do not have");
  double top = 1.25;
  for (std::size_t i = 0; i < tr.detector_level.size(); ++i) {
    const std::string name =
        i < tr.detector_names.size() ? tr.detector_names[i] : "detector " + std::to_string(i + 1);
    const Trace::Column& c = tr.detector_level[i];
    for (std::size_t k = s.w.lo; k < s.w.hi && k < c.size(); ++k) top = std::max(top, c[k] * 1.05);
    p.series.push_back(s.series(c, name, static_cast<int>(i % 7), Dash::solid, 1.5f));
  }
  p.hlines.push_back({1.0, "threshold", 7, Dash::dashed, 1.5f});
  p.ylim = std::pair{0.0, std::min(top, 4.0)};
  return p;
}

// The injected signals that are not zero throughout the window.
render::Panel attack_panel(const Source& s) {
  const Trace& tr = s.tr;
  render::Panel p;
  p.ylabel = "injected signal";
  for (int i = 0; i < static_cast<int>(tr.ya.size()); ++i)
    if (any_nonzero(tr.ya[i], s.w))
      p.series.push_back(s.series(tr.ya[i], "sensor " + std::to_string(i + 1), i, Dash::solid));
  for (int i = 0; i < static_cast<int>(tr.ua.size()); ++i)
    if (any_nonzero(tr.ua[i], s.w))
      p.series.push_back(s.series(tr.ua[i],
                                  tr.nu > 1 ? "actuator " + std::to_string(i + 1) : "actuator",
                                  3 + i, Dash::solid));
  if (p.series.empty()) p.hlines.push_back({0.0, "no attack", 7, Dash::solid, 1.5f});
  return p;
}

// Every panel, in its usual order: report_panels() and the drawing both read this table.
struct PanelRow {
  const char* name;
  render::Panel (*make)(const Source& s, const ReportOptions& o);
};
constexpr PanelRow kPanels[] = {
    {"levels", levels_panel},
    {"input", [](const Source& s,
                 const ReportOptions& o) { return input_panel(s, o.u_bounds, o.labels.inputs); }},
    {"residual", [](const Source& s, const ReportOptions&) { return residual_panel(s); }},
    {"cusum", [](const Source& s, const ReportOptions&) { return cusum_panel(s); }},
    {"attack", [](const Source& s, const ReportOptions&) { return attack_panel(s); }},
    {"detectors", [](const Source& s, const ReportOptions&) { return detectors_panel(s); }},
};

// A panel by its name; an unknown name gives an empty panel.
render::Panel make_panel(const std::string& name, const Source& s, const ReportOptions& o) {
  for (const PanelRow& p : kPanels)
    if (name == p.name) return p.make(s, o);
  return {};
}

// Whether an attack is active at sample k: the attacks column, or in older files a signal
// injected there.
bool attacked(const Trace& tr, std::size_t k) {
  const std::size_t n = tr.t.size();
  if (tr.attacks.size() == n) return tr.attacks[k] > 0;
  for (const auto& c : tr.ya)
    if (c.size() == n && c[k] != 0.0) return true;
  for (const auto& c : tr.ua)
    if (c.size() == n && c[k] != 0.0) return true;
  return false;
}

// Attack windows over the whole run, each lasting to the end of its last step.
std::vector<render::Span> attack_spans(const Trace& tr) {
  const Trace::Column& t = tr.t;
  std::vector<render::Span> spans;
  const double dt = t.size() > 1 ? t[1] - t[0] : 0.0;
  for (std::size_t k = 0; k < t.size();) {
    if (!attacked(tr, k)) {
      ++k;
      continue;
    }
    const std::size_t b = k;
    while (k < t.size() && attacked(tr, k)) ++k;
    spans.push_back({t[b], t[k - 1] + dt, "attack"});
  }
  return spans;
}

// Under a sustained attack the CUSUM restarts and alarms again every few steps: the first alarm
// of each episode gets a line and a label, the rest a tick, so the panels stay legible.
std::vector<render::Marker> alarm_markers(const Trace& tr, const Window& w, int width) {
  const Trace::Column& t = tr.t;
  std::vector<render::Marker> markers;
  if (tr.alarm.size() != t.size()) return markers;
  constexpr double kEpisodeGap = 5.0;  // seconds without an alarm that end an episode
  // At most one tick per pixel: a day-long attack raises hundreds of thousands of alarms.
  const double pixel = (t[w.hi - 1] - t[w.lo]) / std::max(width, 1);
  double last_alarm = -1e300, last_tick = -1e300;
  for (std::size_t k = 0; k < w.hi; ++k) {
    if (tr.alarm[k] == 0.0) continue;
    const bool first = t[k] - last_alarm > kEpisodeGap;
    last_alarm = t[k];
    if (k < w.lo) continue;
    if (!first && t[k] - last_tick < pixel) continue;
    if (!first) last_tick = t[k];
    markers.push_back({t[k], first ? "alarm " + fmt(t[k]) + " s" : "",
                       first ? render::Marker::Kind::alarm : render::Marker::Kind::tick});
  }
  return markers;
}

// A change marker where column c steps at sample k, unless markers from `first` on already
// have it (both tanks' setpoints changed at once: one marker).
void add_change(std::vector<render::Marker>& markers, std::size_t first, const Trace::Column& t,
                const Trace::Column& c, std::size_t k, const char* what) {
  if (c.size() != t.size() || k == 0 || c[k] == c[k - 1] || std::isnan(c[k])) return;
  const std::string label = std::string(what) + fmt(c[k]);
  for (std::size_t i = first; i < markers.size(); ++i)
    if (markers[i].x == t[k] && markers[i].label == label) return;
  markers.push_back({t[k], label, render::Marker::Kind::change});
}

// The tube switched, or a parameter or setpoint changed, within the window.
void add_change_markers(const Trace& tr, const Window& w, std::vector<render::Marker>& markers) {
  const Trace::Column& t = tr.t;
  const std::size_t first = markers.size();
  for (std::size_t k = std::max<std::size_t>(w.lo, 1); k < w.hi; ++k) {
    if (tr.tube.size() == t.size() && tr.tube[k] != tr.tube[k - 1])
      markers.push_back(
          {t[k], tr.tube[k] != 0.0 ? "tube on" : "tube off", render::Marker::Kind::change});
    add_change(markers, first, t, tr.radius, k, "\u03b5 = ");
    add_change(markers, first, t, tr.delta, k, "\u03b4 = ");
    add_change(markers, first, t, tr.threshold, k, "\u03b3 = ");
    for (const auto& c : tr.setpoint) add_change(markers, first, t, c, k, "setpoint ");
  }
}

// The inset over [t0, t1], hosted by the residual panel (else the cusum one), showing both.
render::Inset report_inset(std::pair<double, double> window, int residual, int cusum) {
  render::Inset in;
  in.x0 = window.first;
  in.x1 = window.second;
  in.host = residual >= 0 ? residual : cusum;
  if (in.host < 0) throw RenderError("inset", "needs the residual or the cusum panel");
  for (int i : {residual, cusum})
    if (i >= 0) in.panels.push_back(i);
  return in;
}

}  // namespace

const std::vector<std::string>& report_panels() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> out;
    for (const PanelRow& p : kPanels) out.emplace_back(p.name);
    return out;
  }();
  return names;
}

namespace {

// "levels,cusum": known names only, each once, in the order given.
std::vector<std::string> parse_panels(std::string_view value) {
  std::vector<std::string> panels;
  const auto& known = report_panels();
  for (std::size_t b = 0;;) {
    const std::size_t e = value.find(',', b);
    const std::string name(value.substr(b, e == std::string_view::npos ? e : e - b));
    if (std::find(known.begin(), known.end(), name) == known.end()) {
      std::string names;
      for (const std::string& k : known) names += (names.empty() ? "" : ", ") + k;
      throw RenderError("panels", "unknown panel '" + name.substr(0, 40) + "' (" + names + ")");
    }
    if (std::find(panels.begin(), panels.end(), name) == panels.end()) panels.push_back(name);
    if (e == std::string_view::npos) break;
    b = e + 1;
  }
  return panels;
}

// "T0:T1" with T0 < T1.
std::pair<double, double> parse_inset(std::string_view value) {
  const std::size_t colon = value.find(':');
  if (colon == std::string_view::npos) throw RenderError("inset", "must be T0:T1");
  const double t0 = parse_number("inset", value.substr(0, colon));
  const double t1 = parse_number("inset", value.substr(colon + 1));
  if (!(t0 < t1)) throw RenderError("inset", "must be T0:T1 with T0 < T1");
  return {t0, t1};
}

}  // namespace

void set_report_option(ReportOptions& o, std::string_view key, std::string_view value) {
  if (key == "panels") {
    o.panels = parse_panels(value);
  } else if (key == "from") {
    o.from = parse_number(key, value);
  } else if (key == "to") {
    o.to = parse_number(key, value);
  } else if (key == "inset") {
    o.inset = parse_inset(value);
  } else if (key == "width") {
    o.width = parse_int(key, value);
  } else if (key == "height") {
    o.height = parse_int(key, value);
  } else if (key == "scale") {
    o.scale = parse_number(key, value);
    if (o.scale < render::kMinScale || o.scale > render::kMaxScale)
      throw RenderError("scale", "must be from 0.5 to 4");
  } else if (key == "theme") {
    if (value != "light" && value != "dark") throw RenderError("theme", "must be light or dark");
    o.theme = value == "dark" ? render::Theme::dark : render::Theme::light;
  } else {
    throw RenderError(std::string(key.substr(0, 40)), "unknown plot option");
  }
}

render::Figure report_figure(const api::Trace& tr, const ReportOptions& o) {
  render::Figure f = blank_figure(o);
  if (o.panels.empty()) throw RenderError("panels", "at least one panel is needed");
  if (tr.size() == 0) throw RenderError("samples", "there are no samples to plot");
  const Window w = window(tr.t, o);
  if (const auto [from, to] = limits(tr.t, o); from < to) f.xlim = {from, to};

  const Source src{tr, w, w.slice(tr.t)};
  int residual = -1, cusum = -1;
  for (const std::string& name : o.panels) {
    if (name == "residual") residual = static_cast<int>(f.panels.size());
    if (name == "cusum") cusum = static_cast<int>(f.panels.size());
    f.panels.push_back(make_panel(name, src, o));
  }
  f.spans = attack_spans(tr);
  f.markers = alarm_markers(tr, w, o.width);
  add_change_markers(tr, w, f.markers);
  if (o.inset) f.inset = report_inset(*o.inset, residual, cusum);
  return f;
}

ReportOptions options_for(const api::Scenario& scenario) {
  ReportOptions o;
  o.title = scenario.name;
  o.u_bounds = scenario.run.controller.u_bounds;
  o.labels = scenario.labels;
  o.measured = scenario.measured;
  return o;
}

ReportOptions with_scenario(ReportOptions asked, const api::Scenario& scenario) {
  ReportOptions implied = options_for(scenario);
  if (asked.title.empty()) asked.title = std::move(implied.title);
  asked.u_bounds = std::move(implied.u_bounds);
  asked.labels = std::move(implied.labels);
  asked.measured = std::move(implied.measured);
  return asked;
}

}  // namespace tubeguard::report
