// False-data-injection attack profiles: the additive signal an attacker puts on one sensor
// (y = x + noise + y^a) or one actuator (u + u^a) channel.
#pragma once

#include <span>

#include "engine/config.hpp"

namespace tubeguard::engine {

class Attack {
 public:
  Attack(AttackConfig config, double dt);

  // Active for start <= t < end, t = k dt.
  bool active(long k) const;
  // The injected value at step k. `clean` is the channel's clean value now; `history[i]` is
  // its clean value at step history_k0 + i (read by replay only; steps outside it replay 0).
  double value(long k, double clean, std::span<const double> history, long history_k0 = 0) const;

  const AttackConfig& config() const { return config_; }
  // Ends the attack at time `end` (live stop).
  void set_end(double end) { config_.end = end; }

 private:
  AttackConfig config_;
  double dt_;
  long first_step_;                         // first step with t >= start
  long record_first_ = 0, record_end_ = 0;  // replay: recorded steps [first, end)
};

// First step k with k dt >= t (within the time tolerance).
long first_step_at(double t, double dt);

}  // namespace tubeguard::engine
