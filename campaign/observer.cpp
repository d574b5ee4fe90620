#include "campaign/observer.hpp"

#include <cmath>
#include <memory>

namespace tubeguard::campaign {

Observer::Observer(const Campaign& c, const api::Scenario& s)
    : c_(c), first_attack_(api::first_attack(s.run)), measured_(s.measured), dt_(s.run.plant.dt) {
  for (std::size_t i = 0; i < c.settings.size(); ++i) {
    const DetectorSetting& d = c.settings[i];
    if (d.params.empty()) continue;
    // The point's own detector (the grid may change it), with the swept values over it.
    engine::DetectorSpec spec = d.watch < 0 ? engine::primary_detector(s.run.detector)
                                            : s.run.detectors[static_cast<std::size_t>(d.watch)];
    for (const auto& [key, v] : d.params) apply_param(spec, key, v);
    sweeps_.push_back({i, d.watch, engine::Statistic(spec), api::AlarmTally(first_attack_)});
  }
}

void Observer::add(const engine::Sample& x) {
  if (api::before_attack(first_attack_, x.t)) ++free_steps_;
  for (Sweep& w : sweeps_) {
    // Only where the detector it follows updated: the primary on every measurement that
    // arrived, a watching one on fresh ones (api/CONTRACT.md, the channel).
    if (x.y_lost || (w.watch >= 0 && x.y_age > 0)) continue;
    const double input =
        w.watch < 0 ? x.residual : x.detectors[static_cast<std::size_t>(w.watch)].input;
    if (w.statistic.update(input).alarm) w.tally.alarm(x.t);
  }
  // What the plant did, not what the (attacked) sensors said.
  for (std::size_t i = 0; i < measured_.size(); ++i) {
    const double e = x.x[measured_[i]] - x.setpoint[static_cast<int>(i)];
    iae_ += std::abs(e) * dt_;
    ise_ += e * e * dt_;
  }
}

void Observer::fill(RunRecord& r, const api::RunOutcome& result, long steps) const {
  r.detections.clear();
  std::size_t next_sweep = 0;
  for (std::size_t i = 0; i < c_.settings.size(); ++i) {
    const DetectorSetting& d = c_.settings[i];
    if (!d.params.empty()) {
      r.detections.push_back(sweeps_[next_sweep++].tally.detection());
    } else {
      r.detections.push_back(d.watch < 0 ? result.primary
                                         : result.detectors[static_cast<std::size_t>(d.watch)]);
    }
  }
  r.attack_free_s = static_cast<double>(free_steps_) * dt_;
  r.attacked =
      first_attack_ && *first_attack_ < static_cast<double>(steps) * dt_ - engine::kTimeTolerance;
  r.iae = iae_;
  r.ise = ise_;
}

}  // namespace tubeguard::campaign
