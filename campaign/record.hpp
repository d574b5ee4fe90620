// What one run of a campaign reports, and the one table of its fields that its record file
// (runs/NNNNNNNN.json, written and read back) and runs.csv are written from: a new output is one
// member and one row.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include "api/result.hpp"

namespace tubeguard::campaign {

using api::Detection;

struct RunRecord {
  long index = 0;
  std::uint64_t seed = 0;
  long steps = 0;
  std::vector<Detection> detections;  // per Campaign::settings
  double attack_free_s = 0.0;         // time observed before the first attack (all without)
  bool attacked = false;              // an attack starts within the run
  std::optional<double> overflow_t;
  std::vector<double> max_level;  // true, per state
  double iae = 0.0, ise = 0.0;    // sum over steps and outputs of |y - setpoint| dt, (.)^2 dt
  long solver_failures = 0;
  double mean_iterations = 0.0;
  std::optional<std::string> failure;  // the run ended early (non-finite numbers)
  double median_solve_ms = 0.0;        // wall clock: timings.csv only, never in runs.csv
};

// How a field appears in runs.csv.
enum class RunsColumns {
  none,         // the record file only
  one,          // one column
  hours,        // one column, the seconds as hours
  per_state,    // NAME1..NAMEnx (a run that ended early may have fewer: blank)
  per_setting,  // LABEL_first_alarm, LABEL_delay, LABEL_false_alarms for each detector setting
  flag,         // 1 when the field is set, else 0
};

struct RecordField {
  using Member =
      std::variant<long RunRecord::*, std::uint64_t RunRecord::*, double RunRecord::*,
                   bool RunRecord::*, std::optional<double> RunRecord::*,
                   std::optional<std::string> RunRecord::*, std::vector<double> RunRecord::*,
                   std::vector<Detection> RunRecord::*>;
  std::string_view name;  // the record file's key, and runs.csv's column (or stem) by default
  Member member;
  RunsColumns csv = RunsColumns::one;
  std::string_view column = {};  // runs.csv's name, when it is not `name`

  constexpr std::string_view csv_name() const { return column.empty() ? name : column; }
};

// Every field, in the order of runs.csv's columns (the record file's keys are sorted).
inline constexpr RecordField record_fields[] = {
    {"index", &RunRecord::index},
    {"seed", &RunRecord::seed},
    {"steps", &RunRecord::steps, RunsColumns::none},
    {"detections", &RunRecord::detections, RunsColumns::per_setting},
    {"attack_free_s", &RunRecord::attack_free_s, RunsColumns::hours, "attack_free_hours"},
    {"attacked", &RunRecord::attacked, RunsColumns::none},
    {"overflow_t", &RunRecord::overflow_t},
    {"max_level", &RunRecord::max_level, RunsColumns::per_state},
    {"iae", &RunRecord::iae},
    {"ise", &RunRecord::ise},
    {"solver_failures", &RunRecord::solver_failures},
    {"mean_iterations", &RunRecord::mean_iterations},
    {"failure", &RunRecord::failure, RunsColumns::flag, "failed"},
    {"median_solve_ms", &RunRecord::median_solve_ms, RunsColumns::none},
};
static_assert(record_fields[0].name == "index", "runs.csv writes a run's grid values after it");

// A detection's values, in the order of the record file's [first_alarm, delay, false_alarms]
// and of runs.csv's LABEL_first_alarm, LABEL_delay, LABEL_false_alarms.
struct DetectionField {
  std::string_view name;
  std::variant<std::optional<double> Detection::*, long Detection::*> member;
};
inline constexpr DetectionField detection_fields[] = {
    {"first_alarm", &Detection::first_alarm},
    {"delay", &Detection::delay},
    {"false_alarms", &Detection::false_alarms},
};

// A record as its run file holds it, and back (doubles round-trip exactly); a file that is not
// a record throws nlohmann::json::exception.
nlohmann::json record_json(const RunRecord& r);
RunRecord record_from_json(const nlohmann::json& j);

}  // namespace tubeguard::campaign
