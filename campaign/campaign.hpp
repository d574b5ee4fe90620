// Campaigns (api/CONTRACT.md, "Campaigns"): one base scenario run over a grid of its fields and a
// list of noise seeds, with the detectors' parameters swept over each run's residual stream.
//
// Everything here is transport-free and deterministic: run `index` of a campaign is one scenario
// document (run_document), its record one pure function of that document (campaign/run.hpp),
// and the summary a function of the records in index order. So any split of the runs over
// threads, processes or machines gives the same bytes once the records are put back in order.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>
#include <vector>

#include "api/scenario.hpp"
#include "campaign/settings.hpp"

namespace tubeguard::campaign {

// The grid axis whose values are JSON merge patches (RFC 7386) of the whole scenario, applied
// before the other axes: a point may so change the plant, its controller and its noise at once.
inline constexpr std::string_view kPatchAxis = "$";

// One grid axis: a scenario field by its JSON path and the values it takes.
struct CampaignAxis {
  std::string path;  // "controller.tube.radius", "attacks[0].profile.slope", or kPatchAxis
  std::vector<nlohmann::json> values;
};

struct Campaign {  // NOLINT(bugprone-exception-escape)
  std::string name;
  nlohmann::json base;  // the base scenario document, inlined
  std::vector<CampaignAxis> grid;
  std::vector<std::uint64_t> seeds;
  std::vector<DetectorSetting> settings;  // per detector: as configured, then its sweep
  std::vector<std::string> detectors;     // the watching detectors' names (every point's)
  nlohmann::json document;                // the campaign as run (base inlined)
  long steps_per_run = 0;                 // of the base scenario (the grid may change it)
  // Caps on each solve over the document's (the service's limits); 0: the document's own.
  double max_solve_seconds = 0.0;
  int max_solve_iterations = 0;
  long total_steps = 0;        // summed over every run
  int nx = 0;                  // the most states of any grid point's plant
  double sample_values = 0.0;  // values in every run's samples CSV (rows times columns)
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
  api::ParseOptions scenario;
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

}  // namespace tubeguard::campaign
