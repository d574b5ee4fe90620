#include "campaign/summary.hpp"

#include <algorithm>
#include <stdexcept>

#include "api/result.hpp"
#include "campaign/cells.hpp"
#include "campaign/statistics.hpp"

namespace tubeguard::campaign {

using nlohmann::json;

SummaryBuilder::SummaryBuilder(const Campaign& c) : c_(c) {
  acc_.resize(static_cast<std::size_t>(c.points()));
  for (Acc& a : acc_) {
    a.delays.resize(c.settings.size());
    a.attacked.assign(c.settings.size(), 0);
    a.false_alarms.assign(c.settings.size(), 0);
  }
}

void SummaryBuilder::add(const RunRecord& r) {
  if (r.index <= last_) throw std::logic_error("campaign records must come in index order");
  last_ = r.index;
  Acc& a = acc_[static_cast<std::size_t>(c_.point_of(r.index))];
  ++a.runs;
  a.overflows += r.overflow_t ? 1 : 0;
  a.solver_failures += r.solver_failures;
  a.failed += r.failure ? 1 : 0;
  a.iae += r.iae;
  a.ise += r.ise;
  a.free += r.attack_free_s;
  for (std::size_t i = 0; i < c_.settings.size() && i < r.detections.size(); ++i) {
    const Detection& d = r.detections[i];
    a.attacked[i] += r.attacked ? 1 : 0;
    a.false_alarms[i] += d.false_alarms;
    if (r.attacked && d.delay) a.delays[i].emplace_back(r.index, *d.delay);
  }
}

SettingSummary SummaryBuilder::setting(std::size_t point, std::size_t i) const {
  const Acc& a = acc_[point];
  const DetectorSetting& d = c_.settings[i];
  SettingSummary x;
  x.label = d.label;
  x.detector = d.detector;
  x.params = d.params;
  x.runs = a.runs;
  x.attacked = a.attacked[i];
  double sum = 0.0;
  for (const auto& [_, v] : a.delays[i]) {
    x.delays.push_back(v);
    sum += v;
  }
  x.detected = static_cast<long>(x.delays.size());
  x.detection_probability =
      x.attacked > 0 ? static_cast<double>(x.detected) / static_cast<double>(x.attacked) : 0.0;
  std::sort(x.delays.begin(), x.delays.end());
  if (!x.delays.empty()) {
    x.delay_mean = sum / static_cast<double>(x.delays.size());
    x.delay_median = api::percentile(x.delays, 0.5);
    x.delay_p90 = api::percentile(x.delays, 0.9);
    x.delay_max = x.delays.back();
  }
  x.false_alarms = a.false_alarms[i];
  x.attack_free_hours = a.free / 3600.0;
  if (x.attack_free_hours > 0.0) {
    const auto [lo, hi] = poisson_interval(x.false_alarms);
    x.false_alarms_per_hour = static_cast<double>(x.false_alarms) / x.attack_free_hours;
    x.fa_rate_lo = lo / x.attack_free_hours;
    x.fa_rate_hi = hi / x.attack_free_hours;
    if (x.false_alarms > 0) x.arl0_s = a.free / static_cast<double>(x.false_alarms);
  }
  return x;
}

CampaignSummary SummaryBuilder::finish() const {
  CampaignSummary s;
  s.name = c_.name;
  for (const auto& a : c_.grid) s.axes.push_back(a.path);
  for (long p = 0; p < c_.points(); ++p) {
    const Acc& a = acc_[static_cast<std::size_t>(p)];
    PointSummary ps;
    ps.point = p;
    ps.values = c_.point_values(p);
    ps.runs = a.runs;
    ps.overflows = a.overflows;
    ps.solver_failures = a.solver_failures;
    ps.failed_runs = a.failed;
    const double n = a.runs > 0 ? static_cast<double>(a.runs) : 1.0;
    ps.overflow_rate = static_cast<double>(a.overflows) / n;
    ps.iae_mean = a.iae / n;
    ps.ise_mean = a.ise / n;
    s.runs += a.runs;
    for (std::size_t i = 0; i < c_.settings.size(); ++i)
      ps.settings.push_back(setting(static_cast<std::size_t>(p), i));
    s.points.push_back(std::move(ps));
  }
  return s;
}

namespace {

template <typename T>
json value_json(const T& v) {
  return json(v);
}
json value_json(const std::optional<double>& v) { return v ? json(*v) : json(nullptr); }
json value_json(const Params& params) {
  json o = json::object();
  for (const auto& [k, v] : params) o[k] = v;
  return o;
}

// One cell of summary.csv, with the comma before it.
void cell(std::string& out, const std::string& v) { out += ',' + v; }
void cell(std::string& out, long v) { out += ',' + std::to_string(v); }
void cell(std::string& out, double v) {
  out += ',';
  append_num(out, v);
}
void cell(std::string& out, const std::optional<double>& v) {
  out += ',';
  append_opt(out, v);
}
void cell(std::string& out, const Params& params) {
  out += ',';
  for (std::size_t i = 0; i < params.size(); ++i) {
    if (i > 0) out += ';';
    out += params[i].first + '=';
    append_num(out, params[i].second);
  }
}
void cell(std::string&, const std::vector<double>&) {}  // summary.json only

json setting_json(const SettingSummary& x) {
  json o = json::object();
  for (const SettingField& f : setting_fields)
    std::visit([&](auto m) { o[json::json_pointer(std::string(f.json))] = value_json(x.*m); },
               f.member);
  return o;
}

json point_json(const PointSummary& p) {
  json settings = json::array();
  for (const SettingSummary& x : p.settings) settings.push_back(setting_json(x));
  json o = {{"point", p.point}, {"values", p.values}, {"settings", std::move(settings)}};
  for (const PointField& f : point_fields)
    std::visit([&](auto m) { o[std::string(f.json)] = value_json(p.*m); }, f.member);
  return o;
}

json summary_head(const CampaignSummary& s, json points) {
  return {{"name", s.name}, {"axes", s.axes}, {"runs", s.runs}, {"points", std::move(points)}};
}

}  // namespace

json summary_json(const CampaignSummary& s) {
  json points = json::array();
  for (const PointSummary& p : s.points) points.push_back(point_json(p));
  return summary_head(s, std::move(points));
}

std::string summary_json_text(const CampaignSummary& s) {
  // The head with a stand-in for the points, which are dumped one at a time at their depth: a
  // dumped string holds no raw newline, so indenting every line is indenting the value.
  const std::string mark = "\"points\": \"\"";
  std::string head = summary_head(s, "").dump(2);
  const std::size_t at = head.find(mark);
  std::string points = "[]";
  if (!s.points.empty()) {
    points = "[\n";
    for (std::size_t i = 0; i < s.points.size(); ++i) {
      const std::string one = point_json(s.points[i]).dump(2);
      std::size_t from = 0;
      for (std::size_t eol; from <= one.size(); from = eol + 1) {
        eol = one.find('\n', from);
        if (eol == std::string::npos) eol = one.size();
        points += "    ";
        points.append(one, from, eol - from);
        if (eol < one.size()) points += '\n';
      }
      points += i + 1 < s.points.size() ? ",\n" : "\n  ]";
    }
  }
  head.replace(at + mark.size() - 2, 2, points);
  return head + "\n";
}

std::string summary_csv(const CampaignSummary& s) {
  std::string out = "point";
  for (const auto& a : s.axes) out += "," + a;
  for (const SettingField& f : setting_fields)
    if (!f.column.empty()) out += "," + std::string(f.column);
  for (const PointField& f : point_fields)
    if (!f.column.empty()) out += "," + std::string(f.column);
  out += '\n';
  for (const PointSummary& p : s.points)
    for (const SettingSummary& x : p.settings) {
      out += std::to_string(p.point);
      for (const json& v : p.values) {
        out += ',';
        append_value(out, v);
      }
      for (const SettingField& f : setting_fields)
        std::visit([&](auto m) { cell(out, x.*m); }, f.member);
      for (const PointField& f : point_fields)
        if (!f.column.empty()) std::visit([&](auto m) { cell(out, p.*m); }, f.member);
      out += '\n';
    }
  return out;
}

}  // namespace tubeguard::campaign
