// A campaign's summary: each detector setting at each grid point over its runs, from the records
// in index order; written as summary.json and summary.csv from the tables of a setting's fields
// and of a point's.
#pragma once

#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <variant>
#include <vector>

#include "campaign/campaign.hpp"
#include "campaign/record.hpp"

namespace tubeguard::campaign {

using Params = std::vector<std::pair<std::string, double>>;

// One detector setting at one grid point, over its runs.
struct SettingSummary {
  std::string label, detector;
  Params params;  // of the setting (swept or configured)
  long runs = 0, attacked = 0, detected = 0;
  double detection_probability = 0.0;  // detected / attacked (0 without attacked runs)
  std::optional<double> delay_mean, delay_median, delay_p90, delay_max;
  std::vector<double> delays;  // of the detected runs, ascending
  long false_alarms = 0;
  double attack_free_hours = 0.0;
  double false_alarms_per_hour = 0.0;         // 0 when no attack-free time was observed
  double fa_rate_lo = 0.0, fa_rate_hi = 0.0;  // exact (Garwood) 95% Poisson interval, per hour
  std::optional<double> arl0_s;  // attack-free seconds per false alarm (none without one)
};

struct SettingField {
  using Member =
      std::variant<std::string SettingSummary::*, Params SettingSummary::*, long SettingSummary::*,
                   double SettingSummary::*, std::optional<double> SettingSummary::*,
                   std::vector<double> SettingSummary::*>;
  std::string_view column;  // summary.csv's column; empty: summary.json only
  std::string_view json;    // where summary.json holds it: a JSON pointer into the setting
  Member member;
};

// Every field, in the order of summary.csv's columns (summary.json's keys are sorted).
inline constexpr SettingField setting_fields[] = {
    {"detector", "/detector", &SettingSummary::detector},
    {"setting", "/label", &SettingSummary::label},
    {"params", "/params", &SettingSummary::params},
    {"runs", "/runs", &SettingSummary::runs},
    {"attacked", "/attacked", &SettingSummary::attacked},
    {"detected", "/detected", &SettingSummary::detected},
    {"detection_probability", "/detection_probability", &SettingSummary::detection_probability},
    {"delay_mean", "/delay/mean", &SettingSummary::delay_mean},
    {"delay_median", "/delay/median", &SettingSummary::delay_median},
    {"delay_p90", "/delay/p90", &SettingSummary::delay_p90},
    {"delay_max", "/delay/max", &SettingSummary::delay_max},
    {"", "/delays", &SettingSummary::delays},
    {"false_alarms", "/false_alarms", &SettingSummary::false_alarms},
    {"attack_free_hours", "/attack_free_hours", &SettingSummary::attack_free_hours},
    {"false_alarms_per_hour", "/false_alarms_per_hour", &SettingSummary::false_alarms_per_hour},
    {"false_alarms_per_hour_lo", "/false_alarms_per_hour_95/0", &SettingSummary::fa_rate_lo},
    {"false_alarms_per_hour_hi", "/false_alarms_per_hour_95/1", &SettingSummary::fa_rate_hi},
    {"arl0_s", "/arl0_s", &SettingSummary::arl0_s},
};

struct PointSummary {
  long point = 0;
  std::vector<nlohmann::json> values;  // per axis
  long runs = 0, overflows = 0, solver_failures = 0, failed_runs = 0;
  double overflow_rate = 0.0, iae_mean = 0.0, ise_mean = 0.0;
  std::vector<SettingSummary> settings;  // per Campaign::settings
};

// A point's totals. Its index, axis values and settings are the shape of both files (summary.csv
// has a row per setting, keyed by the point and its values), written apart from this table.
struct PointField {
  using Member = std::variant<long PointSummary::*, double PointSummary::*>;
  std::string_view column;  // summary.csv's column, after the setting's; empty: summary.json only
  std::string_view json;    // the point's key in summary.json
  Member member;
};

// In the order of summary.csv's last columns.
inline constexpr PointField point_fields[] = {
    {"", "runs", &PointSummary::runs},
    {"", "overflows", &PointSummary::overflows},
    {"overflow_rate", "overflow_rate", &PointSummary::overflow_rate},
    {"iae_mean", "iae_mean", &PointSummary::iae_mean},
    {"ise_mean", "ise_mean", &PointSummary::ise_mean},
    {"solver_failures", "solver_failures", &PointSummary::solver_failures},
    {"failed_runs", "failed_runs", &PointSummary::failed_runs},
};

struct CampaignSummary {
  std::string name;
  std::vector<std::string> axes;  // the grid's paths
  long runs = 0;
  std::vector<PointSummary> points;
};

// Takes the records in index order (so that every sum is added in one order), keeping only what
// the summary needs.
class SummaryBuilder {
 public:
  explicit SummaryBuilder(const Campaign& c);
  void add(const RunRecord& r);
  CampaignSummary finish() const;

 private:
  SettingSummary setting(std::size_t point, std::size_t i) const;

  const Campaign& c_;
  long last_ = -1;
  struct Acc {
    long runs = 0, overflows = 0, solver_failures = 0, failed = 0;
    double iae = 0.0, ise = 0.0, free = 0.0;                   // summed in index order
    std::vector<std::vector<std::pair<long, double>>> delays;  // per setting: (run, delay)
    std::vector<long> attacked, false_alarms;                  // per setting
  };
  std::vector<Acc> acc_;
};

nlohmann::json summary_json(const CampaignSummary& s);
// summary_json(s).dump(2) and a newline, byte for byte, built a point at a time: what
// summary.json holds, without the whole document as one JSON tree in memory.
std::string summary_json_text(const CampaignSummary& s);
std::string summary_csv(const CampaignSummary& s);

}  // namespace tubeguard::campaign
