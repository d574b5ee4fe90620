// What a run's record counts that its result does not, sample by sample: the alarms of the swept
// detector settings (each its own statistic, fed what the configured detector read), the
// attack-free time and the tracking cost.
#pragma once

#include <cstddef>
#include <optional>
#include <vector>

#include "api/result.hpp"
#include "campaign/campaign.hpp"
#include "campaign/record.hpp"
#include "engine/detector.hpp"

namespace tubeguard::campaign {

class Observer {
 public:
  // `s`: the run's scenario (its grid point's, whose detectors the sweeps start from).
  Observer(const Campaign& c, const api::Scenario& s);

  void add(const engine::Sample& x);
  // The record's detections (the configured settings' from the result, the swept ones' from
  // here), attack-free time and tracking cost, for a run of `steps` steps.
  void fill(RunRecord& r, const api::RunOutcome& result, long steps) const;

 private:
  struct Sweep {
    std::size_t setting;
    int watch;  // the detector whose input it reads; -1: the primary's residual
    engine::Statistic statistic;
    api::AlarmTally tally;
  };

  const Campaign& c_;
  std::optional<double> first_attack_;
  std::vector<Sweep> sweeps_;
  std::vector<int> measured_;  // the state each output measures
  double dt_;
  long free_steps_ = 0;
  double iae_ = 0.0, ise_ = 0.0;
};

}  // namespace tubeguard::campaign
