#include "report/campaign_figure.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "api/version.hpp"

namespace tubeguard::report {
namespace {

using campaign::CampaignSummary;
using campaign::PointSummary;
using campaign::SettingSummary;
using render::RenderError;

constexpr double kNan = std::numeric_limits<double>::quiet_NaN();

// Shapes cycle with the colours, so that curves stay apart in grey print and for every kind of
// colour vision.
render::Shape shape_of(int i) {
  constexpr render::Shape kShapes[] = {render::Shape::circle, render::Shape::square,
                                       render::Shape::triangle, render::Shape::diamond};
  return kShapes[i % 4];
}

// A grid value in a legend: a whole-scenario patch (the "$" axis) by the plant it sets, else its
// first 40 characters.
std::string value_text(const nlohmann::json& v) {
  if (v.is_string()) return v.get<std::string>();
  if (v.is_object() && v.contains("plant") && v["plant"].is_object() &&
      v["plant"].contains("model") && v["plant"]["model"].is_string())
    return v["plant"]["model"].get<std::string>();
  std::string text = v.dump();
  if (v.is_object() && text.size() > 40) text = text.substr(0, 37) + "...";
  return text;
}

// "path=value, path=value" over the axes from `from` on.
std::string point_label(const CampaignSummary& s, const PointSummary& p, std::size_t from) {
  std::string out;
  for (std::size_t a = from; a < s.axes.size() && a < p.values.size(); ++a) {
    if (!out.empty()) out += ", ";
    out.append(s.axes[a]).append("=").append(value_text(p.values[a]));
  }
  return out;
}

// The report figure's frame (1600 x 1200, light), titled by the campaign and what is shown.
render::Figure blank_figure(const CampaignSummary& s, const char* what) {
  render::Figure f;
  f.title = s.name;
  if (!f.title.empty()) f.title += ": ";
  f.title += what;
  f.text = {{"Title", f.title}, {"Software", "tubeguard " TUBEGUARD_VERSION}};
  if (!s.name.empty()) f.text.emplace_back("Campaign", s.name);
  return f;
}

// Parts of a caption joined by "; ".
void add_note(std::string& caption, const std::string& note) {
  if (!caption.empty()) caption += "; ";
  caption += note;
}

std::string cap_note(std::size_t shown, std::size_t total, const char* what) {
  std::string note = "first ";
  note.append(std::to_string(shown)).append(" of ").append(std::to_string(total)).append(" ");
  note += what;
  note += " shown";
  return note;
}

// [lo, hi] widened by 5 % each side (a single value: by a tenth of itself), so that markers on
// the extremes stay whole inside the frame.
std::pair<double, double> padded(double lo, double hi) {
  if (hi > lo) return {lo - 0.05 * (hi - lo), hi + 0.05 * (hi - lo)};
  const double d = lo != 0 ? std::fabs(lo) * 0.1 : 0.5;
  return {lo - d, hi + d};
}

// The same on a log axis, by factors.
std::pair<double, double> padded_log(double lo, double hi) {
  if (!(hi > lo)) return {lo / 2, hi * 2};
  const double f = std::pow(hi / lo, 0.06);
  return {lo / f, hi * f};
}

// ---- trade-off --------------------------------------------------------------------------------

// The detector the trade-off shows: the primary one, else the first setting's.
std::string shown_detector(const PointSummary& p) {
  for (const SettingSummary& s : p.settings)
    if (s.detector == "primary") return "primary";
  return p.settings.empty() ? "" : p.settings.front().detector;
}

// The setting the trade-off shows at a point: of that detector's settings (as configured and
// swept) within kTradeoffFalseAlarms an hour, the one with the shortest mean delay (the first
// of equals); null when none qualifies or none detected. A delay compared at whatever rate of
// false alarms a setting pays would make the widest tube look fastest.
const SettingSummary* matched_setting(const PointSummary& p, const std::string& detector) {
  const SettingSummary* best = nullptr;
  for (const SettingSummary& s : p.settings) {
    if (s.detector != detector || !s.delay_mean) continue;
    if (s.false_alarms_per_hour > kTradeoffFalseAlarms) continue;
    if (!best || *s.delay_mean < *best->delay_mean) best = &s;
  }
  return best;
}

// From 0 (a delay and a cost are never shown on a cut axis) to the largest value, padded.
std::pair<double, double> from_zero(const render::Panel& p) {
  double hi = 0.0;
  for (const render::Series& se : p.series) {
    for (double v : se.y)
      if (std::isfinite(v)) hi = std::max(hi, v);
    for (double v : se.y_hi)
      if (std::isfinite(v)) hi = std::max(hi, v);
  }
  return {0.0, hi > 0.0 ? hi * 1.08 : 1.0};
}

// The points of one combination of the other axes' values, by the first axis's value.
struct Curve {
  std::vector<nlohmann::json> key;
  std::vector<const PointSummary*> points;
};

void check_grid(const CampaignSummary& s) {
  if (s.axes.empty())
    throw RenderError("grid", "the campaign has no grid: the trade-off needs a numeric axis");
  if (s.points.empty()) throw RenderError("grid", "the summary has no grid points");
  for (const PointSummary& p : s.points)
    if (p.values.size() != s.axes.size() || !p.values[0].is_number()) {
      std::string m = "the first axis (";
      m.append(s.axes[0]).append(") is not numeric at point ").append(std::to_string(p.point));
      throw RenderError("grid", m);
    }
}

std::vector<Curve> curves(const CampaignSummary& s) {
  std::vector<Curve> out;
  for (const PointSummary& p : s.points) {
    std::vector<nlohmann::json> key(p.values.begin() + 1, p.values.end());
    auto it = std::find_if(out.begin(), out.end(), [&](const Curve& c) { return c.key == key; });
    if (it == out.end()) it = out.insert(out.end(), Curve{std::move(key), {}});
    it->points.push_back(&p);
  }
  for (Curve& c : out)
    std::stable_sort(c.points.begin(), c.points.end(), [](const auto* a, const auto* b) {
      return a->values[0].template get<double>() < b->values[0].template get<double>();
    });
  return out;
}

render::Series curve_series(std::string label, int index) {
  render::Series s;
  s.label = std::move(label);
  s.color = index;
  s.marker = shape_of(index);
  s.marker_size = 9.0f;
  return s;
}

}  // namespace

render::Figure tradeoff_figure(const CampaignSummary& s) {
  check_grid(s);
  render::Figure f = blank_figure(s, "co-design trade-off");
  f.xlabel = s.axes[0];
  const std::vector<Curve> all = curves(s);
  const std::size_t shown = std::min<std::size_t>(all.size(), kMaxCampaignCurves);
  render::Panel delay, cost;
  delay.ylabel = "detection delay [s]";
  cost.ylabel = "tracking cost: mean IAE";
  cost.legend = false;
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  const std::string detector = shown_detector(s.points.front());
  for (std::size_t k = 0; k < shown; ++k) {
    const int i = static_cast<int>(k);
    render::Series d = curve_series(point_label(s, *all[k].points.front(), 1), i);
    render::Series c = curve_series("", i);
    for (const PointSummary* p : all[k].points) {
      const double x = p->values[0].get<double>();
      lo = std::min(lo, x), hi = std::max(hi, x);
      const SettingSummary* set = matched_setting(*p, detector);
      d.x.push_back(x);
      d.y.push_back(set && set->delay_mean ? *set->delay_mean : kNan);
      d.y_lo.push_back(set && set->delay_median ? *set->delay_median : kNan);
      d.y_hi.push_back(set && set->delay_p90 ? *set->delay_p90 : kNan);
      c.x.push_back(x);
      c.y.push_back(p->iae_mean);
    }
    delay.series.push_back(std::move(d));
    cost.series.push_back(std::move(c));
  }
  delay.ylim = from_zero(delay);
  cost.ylim = from_zero(cost);
  f.panels = {std::move(delay), std::move(cost)};
  f.xlim = padded(lo, hi);
  char rate[32];
  std::snprintf(rate, sizeof rate, "%g", kTradeoffFalseAlarms);
  std::string note = "markers: mean delay of the detected runs of the ";
  note.append(detector.empty() ? "no detector" : detector)
      .append(" setting with the shortest one at most ")
      .append(rate)
      .append(" false alarm an hour; bars: median to 90th percentile; a gap: no such setting");
  f.caption = note;
  if (shown < all.size()) add_note(f.caption, cap_note(shown, all.size(), "combinations"));
  return f;
}

namespace {

// ---- detection against false alarms -----------------------------------------------------------

// Detector names in order of first appearance over the points shown, so that each keeps its
// colour from panel to panel.
std::vector<std::string> detectors(const std::vector<PointSummary>& points, std::size_t shown) {
  std::vector<std::string> out;
  for (std::size_t i = 0; i < shown; ++i)
    for (const SettingSummary& set : points[i].settings)
      if (std::find(out.begin(), out.end(), set.detector) == out.end()) out.push_back(set.detector);
  return out;
}

struct RocCount {
  long zeros = 0, skipped = 0;
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
};

// One detector's settings at a point as (false alarms per hour, detection probability), by
// rate. Without a false alarm: half an alarm over the hours observed, which a log axis can
// show; without attack-free time or attacked runs there is nothing to place.
render::Series roc_series(const PointSummary& p, const std::string& detector, int index,
                          RocCount& n) {
  std::vector<std::pair<double, double>> xy;
  for (const SettingSummary& set : p.settings) {
    if (set.detector != detector) continue;
    if (!(set.attack_free_hours > 0) || set.attacked == 0) {
      ++n.skipped;
      continue;
    }
    const bool zero = set.false_alarms == 0;
    n.zeros += zero ? 1 : 0;
    const double x = zero ? 0.5 / set.attack_free_hours : set.false_alarms_per_hour;
    xy.emplace_back(x, set.detection_probability);
    n.lo = std::min(n.lo, x), n.hi = std::max(n.hi, x);
  }
  std::sort(xy.begin(), xy.end());
  render::Series s = curve_series(detector, index);
  for (const auto& [x, y] : xy) s.x.push_back(x), s.y.push_back(y);
  return s;
}

// Open markers over a detector's settings without a false alarm: their x is a bound (half an
// alarm over the hours observed), not a rate that was measured.
render::Series bound_series(const PointSummary& p, const std::string& detector, int index) {
  render::Series s = curve_series("", index);
  s.line = false;
  s.hollow = true;
  for (const SettingSummary& set : p.settings)
    if (set.detector == detector && set.attack_free_hours > 0 && set.attacked > 0 &&
        set.false_alarms == 0) {
      s.x.push_back(0.5 / set.attack_free_hours);
      s.y.push_back(set.detection_probability);
    }
  return s;
}

void need_points(const CampaignSummary& s) {
  if (s.points.empty()) throw RenderError("points", "the summary has no grid points");
}

}  // namespace

render::Figure roc_figure(const CampaignSummary& s) {
  need_points(s);
  render::Figure f = blank_figure(s, "detection against false alarms");
  f.xlabel = "false alarms per hour (log scale)";
  f.xlog = true;
  const std::size_t shown = std::min<std::size_t>(s.points.size(), kMaxCampaignPanels);
  const std::vector<std::string> names = detectors(s.points, shown);
  RocCount n;
  for (std::size_t i = 0; i < shown; ++i) {
    render::Panel p;
    p.ylabel = "P(detect)";
    p.title = point_label(s, s.points[i], 0);
    p.ylim = {-0.03, 1.03};
    p.legend = i == 0;
    for (std::size_t d = 0; d < names.size(); ++d)
      p.series.push_back(roc_series(s.points[i], names[d], static_cast<int>(d), n));
    for (std::size_t d = 0; d < names.size(); ++d)
      if (render::Series b = bound_series(s.points[i], names[d], static_cast<int>(d)); !b.x.empty())
        p.series.push_back(std::move(b));
    f.panels.push_back(std::move(p));
  }
  if (!(n.hi >= n.lo))
    throw RenderError("attack_free_hours",
                      "no detector setting was observed both attack-free and attacked");
  f.xlim = padded_log(n.lo, n.hi);
  if (n.zeros > 0) {
    std::string note = "no false alarm (";
    note.append(std::to_string(n.zeros))
        .append(n.zeros == 1 ? " setting" : " settings")
        .append("): drawn open at 0.5 / attack-free hours observed, a bound");
    add_note(f.caption, note);
  }
  if (n.skipped > 0)
    add_note(f.caption,
             std::to_string(n.skipped) + " without attack-free time or attacked runs left out");
  if (shown < s.points.size()) add_note(f.caption, cap_note(shown, s.points.size(), "grid points"));
  return f;
}

namespace {

// ---- detection delays -------------------------------------------------------------------------

bool as_configured(const SettingSummary& set) {
  return set.params.empty() || set.label.find('#') == std::string::npos;
}

// Labels of the settings as configured, in order of first appearance over the points shown.
std::vector<std::string> configured(const std::vector<PointSummary>& points, std::size_t shown) {
  std::vector<std::string> out;
  for (std::size_t i = 0; i < shown; ++i)
    for (const SettingSummary& set : points[i].settings)
      if (as_configured(set) && std::find(out.begin(), out.end(), set.label) == out.end())
        out.push_back(set.label);
  return out;
}

// The fraction of attacked runs detected within each delay, as post-steps from (0, 0) to the
// last delay and on to `x_end`.
render::Series cdf_series(const SettingSummary& set, int index, double x_end) {
  render::Series s;
  s.label = set.label;
  s.label.append(": ")
      .append(std::to_string(set.detected))
      .append(" of ")
      .append(std::to_string(set.attacked))
      .append(" detected");
  s.color = index;
  s.step = true;
  std::vector<double> d = set.delays;
  std::sort(d.begin(), d.end());
  const double a = static_cast<double>(set.attacked);
  s.x.push_back(0.0);
  s.y.push_back(0.0);
  for (std::size_t k = 0; k < d.size(); ++k) {
    s.x.push_back(d[k]);
    s.y.push_back(static_cast<double>(k + 1) / a);
  }
  s.x.push_back(std::max(x_end, s.x.back()));
  s.y.push_back(s.y.back());
  return s;
}

}  // namespace

render::Figure delay_figure(const CampaignSummary& s) {
  need_points(s);
  render::Figure f = blank_figure(s, "detection delay");
  f.xlabel = "detection delay [s]";
  const std::size_t shown = std::min<std::size_t>(s.points.size(), kMaxCampaignPanels);
  const std::vector<std::string> labels = configured(s.points, shown);
  double x_end = 0;
  for (std::size_t i = 0; i < shown; ++i)
    for (const SettingSummary& set : s.points[i].settings)
      for (double d : set.delays) x_end = std::max(x_end, d);
  x_end = x_end > 0 ? x_end * 1.05 : 1.0;
  long unattacked = 0;
  for (std::size_t i = 0; i < shown; ++i) {
    render::Panel p;
    p.ylabel = "fraction detected";
    p.title = point_label(s, s.points[i], 0);
    p.ylim = {-0.03, 1.03};
    for (const SettingSummary& set : s.points[i].settings) {
      const auto at = std::find(labels.begin(), labels.end(), set.label);
      if (!as_configured(set) || at == labels.end()) continue;
      if (set.attacked == 0) {
        ++unattacked;
        continue;
      }
      p.series.push_back(cdf_series(set, static_cast<int>(at - labels.begin()), x_end));
    }
    f.panels.push_back(std::move(p));
  }
  f.xlim = {0.0, x_end};
  f.caption =
      "fraction of attacked runs detected within each delay: a curve tops out at its "
      "detection probability";
  if (unattacked > 0)
    add_note(f.caption, std::to_string(unattacked) + " settings without attacked runs left out");
  if (shown < s.points.size()) add_note(f.caption, cap_note(shown, s.points.size(), "grid points"));
  return f;
}

std::vector<std::pair<std::string, render::Figure>> campaign_figures(const CampaignSummary& s) {
  std::vector<std::pair<std::string, render::Figure>> out;
  const std::pair<const char*, render::Figure (*)(const CampaignSummary&)> kinds[] = {
      {"tradeoff.png", tradeoff_figure}, {"roc.png", roc_figure}, {"delays.png", delay_figure}};
  for (const auto& [name, make] : kinds) {
    try {
      out.emplace_back(name, make(s));
    } catch (const RenderError&) {
      // Not this campaign's figure: a trade-off needs a numeric grid, a ROC attack-free time.
    }
  }
  return out;
}

std::vector<std::pair<std::string, std::string>> campaign_figure_files(
    const CampaignSummary& s, const std::function<std::string(const render::Figure&)>& png) {
  std::vector<std::pair<std::string, std::string>> out;
  for (const auto& [name, figure] : campaign_figures(s)) out.emplace_back(name, png(figure));
  return out;
}

}  // namespace tubeguard::report
