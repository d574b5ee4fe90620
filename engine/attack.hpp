// False-data-injection attack profiles: the additive signal an attacker puts on one sensor
// (y = x + noise + y^a) or one actuator (u + u^a) channel.
#pragma once

#include <cstdint>
#include <span>

#include "engine/channel.hpp"
#include "engine/checkpoint.hpp"
#include "engine/config.hpp"
#include "engine/noise.hpp"

namespace tubeguard::engine {

class Attack {
 public:
  // `seed` feeds a channel effect's draws (channel_seed), a generator of its own so that adding
  // one moves neither the noise nor another effect's draws.
  Attack(AttackConfig config, double dt, std::uint64_t seed = 0);

  // Active for start <= t < end, t = k dt.
  bool active(long k) const;
  // The injected value at step k. `clean` is the channel's clean value now; `history[i]` is
  // its clean value at step history_k0 + i (read by replay only; steps outside it replay 0).
  double value(long k, double clean, std::span<const double> history, long history_k0 = 0) const;

  // A channel effect's fate for step k's packet on its path, drawn (call once per active step,
  // in step order). Not a channel effect: nothing lost, no delay.
  ChannelDraw draw(long k);
  // A channel effect's generator and chain (save() of a checkpoint; nothing for the others).
  void save_draws(ByteWriter& w) const;
  void restore_draws(ByteReader& r);

  const AttackConfig& config() const { return config_; }
  // Ends the attack at time `end` (live stop).
  void set_end(double end) { config_.end = end; }

 private:
  AttackConfig config_;
  double dt_;
  long first_step_;                         // first step with t >= start
  long record_first_ = 0, record_end_ = 0;  // replay: recorded steps [first, end)
  Rng rng_;
  bool started_ = false;  // Gilbert-Elliott: the chain has taken its first packet
  bool bad_ = false;      // Gilbert-Elliott: in the bad state
};

// The seed of the draws of attack `index` of a run whose noise seed is `noise_seed`.
std::uint64_t channel_seed(std::uint64_t noise_seed, std::size_t index);

// First step k with k dt >= t (within the time tolerance).
long first_step_at(double t, double dt);

}  // namespace tubeguard::engine
