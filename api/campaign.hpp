// Campaigns (api/CONTRACT.md, "Campaign"): one base scenario run over a grid of its fields and a
// list of noise seeds, with the detectors' parameters swept over each run's residual stream.
//
// Everything here is transport-free and deterministic: run `index` of a campaign is one scenario
// document (run_document), its record one pure function of that document (run_campaign_run),
// and the summary a function of the records in index order. So any split of the runs over
// threads, processes or machines gives the same bytes once the records are put back in order.
#pragma once

#include <cstdint>
#include <functional>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "api/run.hpp"
#include "api/scenario.hpp"
#include "engine/config.hpp"

namespace tubeguard::api {

// One grid axis: a scenario field by its JSON path and the values it takes.
struct CampaignAxis {
  std::string path;  // "controller.tube.radius", "attacks[0].profile.slope"
  std::vector<nlohmann::json> values;
};

// One detector setting whose alarms every run reports: a detector as the scenario configures it,
// or one combination of a sweep of its parameters.
struct DetectorSetting {
  std::string label;     // "primary", "primary#2", NAME, "NAME#3" (#k: the k-th swept setting)
  std::string detector;  // "primary" (the scenario's `detector`) or a watching detector's name
  int watch = -1;        // index into RunConfig::detectors; -1 for the primary detector
  std::vector<std::pair<std::string, double>> params;  // the swept values; empty as configured
  engine::DetectorSpec spec;  // the whole setting (the primary: a tube-residual CUSUM)
};

// NOLINTNEXTLINE(bugprone-exception-escape): flagged on its implicit members, which throw nothing.
struct Campaign {
  std::string name;
  nlohmann::json base;  // the base scenario document, inlined
  std::vector<CampaignAxis> grid;
  std::vector<std::uint64_t> seeds;
  std::vector<DetectorSetting> settings;  // per detector: as configured, then its sweep
  nlohmann::json document;                // the campaign as run (base inlined)
  long steps_per_run = 0;                 // of the base scenario (the grid may change it)
  // Caps on each solve over the document's (the service's limits); 0: the document's own.
  double max_solve_seconds = 0.0;
  int max_solve_iterations = 0;
  long total_steps = 0;  // summed over every run
  int nx = 0;            // the plant's states (every grid point keeps the base's plant)
  // Some grid point solves with a process-exclusive solver (MUMPS): its runs go one at a time.
  bool process_exclusive = false;

  long points() const;  // grid points (1 without a grid)
  long runs() const { return points() * static_cast<long>(seeds.size()); }
  long point_of(long run) const { return run / static_cast<long>(seeds.size()); }
  std::uint64_t seed_of(long run) const { return seeds[run % static_cast<long>(seeds.size())]; }
  // The values of point p, one per axis (the last axis varies fastest).
  std::vector<nlohmann::json> point_values(long p) const;
};

struct CampaignOptions {
  long max_runs = 1'000'000;
  long max_total_steps = 0;  // 0: no bound (the CLI); the server bounds the work it accepts
  std::size_t max_settings = 256;
  // Bytes of scenario text checked in all (the base's size times the grid points); 0: no bound.
  double max_validation_bytes = 0.0;
  // Bytes the outputs may take (runs/, runs.csv, summary.csv, summary.json; output_bytes()); 0:
  // no bound.
  double max_output_bytes = 0.0;
  ParseOptions scenario;
  // Resolves a "base" given as a path (the CLI: relative to the campaign file); empty: a path is
  // an error (the server takes inline documents only).
  std::function<nlohmann::json(const std::string&)> load_base;
};

// Validates a campaign document, every grid point's scenario included; throws ScenarioError
// naming the field ("grid.controller.tube.radius[2]", "seeds.count", "sweeps.primary.delta").
Campaign parse_campaign(const nlohmann::json& doc, const CampaignOptions& options = {});
Campaign parse_campaign_text(std::string_view text, const CampaignOptions& options = {});

// An upper bound of the bytes a campaign's records, runs.csv, summary.csv and summary.json take
// (the figures are of fixed size), from its counts and the length of its values and labels.
double output_bytes(const Campaign& c);

// The scenario document of run `index`: the base with the point's values and the seed set.
nlohmann::json run_document(const Campaign& c, long index);

// What one run reports: everything runs.csv says of it.
struct Detection {
  std::optional<double> first_alarm;  // any alarm
  std::optional<double> delay;        // first alarm at or after the attack's start, minus it
  long false_alarms = 0;              // alarms before the attack's start (all, without one)
};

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

// Runs run `index` to completion (the same loop as `tubeguard run`).
RunRecord run_campaign_run(const Campaign& c, long index, const RunHooks& hooks = {});

// A record as its run file holds it, and back (doubles round-trip exactly).
nlohmann::json record_json(const RunRecord& r);
RunRecord record_from_json(const nlohmann::json& j);

std::string runs_csv_header(const Campaign& c);
std::string runs_csv_row(const Campaign& c, const RunRecord& r);

// One detector setting at one grid point, over its runs.
struct SettingSummary {
  std::string label, detector;
  std::vector<std::pair<std::string, double>> params;  // of the setting (swept or configured)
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

struct PointSummary {
  long point = 0;
  std::vector<nlohmann::json> values;  // per axis
  long runs = 0, overflows = 0, solver_failures = 0, failed_runs = 0;
  double overflow_rate = 0.0, iae_mean = 0.0, ise_mean = 0.0;
  std::vector<SettingSummary> settings;  // per Campaign::settings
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

// The exact two-sided 95% interval of a Poisson mean from n events (Garwood): {lo, hi}.
std::pair<double, double> poisson_interval(long n);

}  // namespace tubeguard::api
