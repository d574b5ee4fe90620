#include "engine/attack.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace tubeguard::engine {

long first_step_at(double t, double dt) {
  if (t <= 0.0) return 0;
  return static_cast<long>(std::ceil((t - kTimeTolerance) / dt));
}

std::uint64_t channel_seed(std::uint64_t noise_seed, std::size_t index) {
  return noise_seed ^ (0xd1b54a32d192ed03ULL * (static_cast<std::uint64_t>(index) + 1));
}

Attack::Attack(AttackConfig config, double dt, std::uint64_t seed)
    : config_(std::move(config)),
      dt_(dt),
      first_step_(first_step_at(config_.start, dt)),
      rng_(seed) {
  if (const auto* r = std::get_if<Replay>(&config_.profile)) {
    record_first_ = first_step_at(r->record_start, dt);
    record_end_ = std::max(record_first_, first_step_at(r->record_end, dt));
  }
}

bool Attack::active(long k) const {
  const double t = step_time(k, dt_);
  if (t < config_.start - kTimeTolerance) return false;
  return !config_.end || t < *config_.end - kTimeTolerance;
}

double Attack::value(long k, double clean, std::span<const double> history, long history_k0) const {
  const double tau = step_time(k, dt_) - config_.start;
  const long m = k - first_step_;  // steps since the first active step
  struct Visitor {
    double tau, clean;
    long m, rec_first, rec_end, k0;
    std::span<const double> history;
    double operator()(const Bias& p) const { return p.value; }
    double operator()(const Ramp& p) const {
      const double v = p.slope * tau;
      if (!p.limit) return v;
      return *p.limit < 0 ? std::max(v, *p.limit) : std::min(v, *p.limit);
    }
    double operator()(const Sine& p) const {
      return p.amplitude * std::sin(2.0 * std::numbers::pi * tau / p.period + p.phase);
    }
    double operator()(const Scale& p) const { return clean * (p.factor - 1.0); }
    double operator()(const Replay&) const {
      const long len = rec_end - rec_first;
      if (len <= 0) return 0.0;
      const long at = rec_first + m % len - k0;
      if (at < 0 || at >= static_cast<long>(history.size())) return 0.0;
      return history[static_cast<std::size_t>(at)] - clean;
    }
    double operator()(const Series& p) const {
      const auto n = static_cast<long>(p.values.size());
      if (n == 0) return 0.0;
      if (m < n) return p.values[static_cast<std::size_t>(m)];
      return p.hold ? p.values.back() : 0.0;
    }
    // Channel effects inject nothing (engine/channel.hpp).
    double operator()(const Loss&) const { return 0.0; }
    double operator()(const GilbertElliott&) const { return 0.0; }
    double operator()(const Delay&) const { return 0.0; }
    double operator()(const Dos&) const { return 0.0; }
  };
  return std::visit(
      Visitor{tau, clean, std::max(m, 0L), record_first_, record_end_, history_k0, history},
      config_.profile);
}

ChannelDraw Attack::draw(long /*k*/) {
  ChannelDraw d;
  if (const auto* p = std::get_if<Loss>(&config_.profile)) {
    d.lost = rng_.uniform() < p->probability;
  } else if (const auto* g = std::get_if<GilbertElliott>(&config_.profile)) {
    const double move = rng_.uniform(), lose = rng_.uniform();
    if (started_) bad_ = bad_ ? !(move < g->p_bad_good) : move < g->p_good_bad;
    started_ = true;
    d.lost = lose < (bad_ ? g->loss_bad : g->loss_good);
  } else if (const auto* l = std::get_if<Delay>(&config_.profile)) {
    d.delay = l->steps;
    if (l->max_steps > l->steps) {
      const int span = l->max_steps - l->steps + 1;
      d.delay += std::min(span - 1, static_cast<int>(rng_.uniform() * span));
    }
  } else if (std::holds_alternative<Dos>(config_.profile)) {
    d.lost = true;
  }
  return d;
}

void Attack::save_draws(ByteWriter& w) const {
  if (!channel_effect(config_.profile)) return;
  rng_.save(w);
  w.flag(started_);
  w.flag(bad_);
}

void Attack::restore_draws(ByteReader& r) {
  if (!channel_effect(config_.profile)) return;
  rng_.restore(r);
  started_ = r.flag();
  bad_ = r.flag();
}

}  // namespace tubeguard::engine
