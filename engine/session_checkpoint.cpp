// Session::save and Session::restore: the session's state in the byte format of
// engine/checkpoint.hpp.
#include <array>
#include <cmath>
#include <string>
#include <type_traits>
#include <variant>

#include "engine/session.hpp"

namespace tubeguard::engine {

namespace {

constexpr const char* kMagic = "TGSN";
constexpr std::uint32_t kVersion = 2;  // 2: the channels

enum : std::uint8_t { kUnset = 0, kNumber = 1, kFlag = 2, kVector = 3 };

// An attack's time, bounded as documents bound it (so that steps computed from it fit a long).
double attack_time(ByteReader& r) {
  const double t = r.f64();
  if (!std::isfinite(t) || std::abs(t) > 1e12) r.fail("an attack time is " + std::to_string(t));
  return t;
}

double probability(ByteReader& r) {
  const double p = r.f64();
  if (!(p >= 0.0 && p <= 1.0)) r.fail("a channel probability is " + std::to_string(p));
  return p;
}

int delay_steps(ByteReader& r) {
  const long d = r.i64();
  if (d < 0 || d > kMaxChannelDelay) r.fail("a channel delay is " + std::to_string(d));
  return static_cast<int>(d);
}

void save_profile(ByteWriter& w, const Profile& p) {
  w.u8(static_cast<std::uint8_t>(p.index()));
  std::visit(
      [&](const auto& v) {
        using T = std::decay_t<decltype(v)>;
        if constexpr (std::is_same_v<T, Bias>) {
          w.f64(v.value);
        } else if constexpr (std::is_same_v<T, Ramp>) {
          w.f64(v.slope);
          w.flag(v.limit.has_value());
          w.f64(v.limit.value_or(0.0));
        } else if constexpr (std::is_same_v<T, Sine>) {
          w.f64(v.amplitude);
          w.f64(v.period);
          w.f64(v.phase);
        } else if constexpr (std::is_same_v<T, Scale>) {
          w.f64(v.factor);
        } else if constexpr (std::is_same_v<T, Replay>) {
          w.f64(v.record_start);
          w.f64(v.record_end);
        } else if constexpr (std::is_same_v<T, Series>) {
          w.doubles(v.values);
          w.flag(v.hold);
        } else if constexpr (std::is_same_v<T, Loss>) {
          w.f64(v.probability);
        } else if constexpr (std::is_same_v<T, GilbertElliott>) {
          w.f64(v.p_good_bad);
          w.f64(v.p_bad_good);
          w.f64(v.loss_good);
          w.f64(v.loss_bad);
        } else if constexpr (std::is_same_v<T, Delay>) {
          w.i64(v.steps);
          w.i64(v.max_steps);
        } else {
          static_assert(std::is_same_v<T, Dos>);
        }
      },
      p);
}

Profile restore_profile(ByteReader& r) {
  switch (r.u8()) {
    case 0:
      return Bias{r.f64()};
    case 1: {
      Ramp p{r.f64(), std::nullopt};
      const bool limited = r.flag();
      const double limit = r.f64();
      if (limited) p.limit = limit;
      return p;
    }
    case 2: {
      Sine p{};
      p.amplitude = r.f64();
      p.period = r.f64();
      p.phase = r.f64();
      return p;
    }
    case 3:
      return Scale{r.f64()};
    case 4: {
      Replay p{};
      p.record_start = attack_time(r);
      p.record_end = attack_time(r);
      return p;
    }
    case 5: {
      Series p;
      p.values = r.doubles();
      p.hold = r.flag();
      return p;
    }
    case 6:
      return Loss{probability(r)};
    case 7: {
      GilbertElliott p{};
      p.p_good_bad = probability(r);
      p.p_bad_good = probability(r);
      p.loss_good = probability(r);
      p.loss_bad = probability(r);
      return p;
    }
    case 8: {
      Delay p{};
      p.steps = delay_steps(r);
      p.max_steps = delay_steps(r);
      if (p.max_steps < p.steps) r.fail("a delay's max_steps is below its steps");
      return p;
    }
    case 9:
      return Dos{};
    default:
      r.fail("an attack profile of an unknown type");
  }
}

}  // namespace

// The shape of what follows, as the configuration fixes it: a checkpoint of another
// configuration is refused before any of it is read.
std::array<long, 7> Session::shape() const {
  return {plant_->nx(),
          plant_->ny(),
          plant_->nu(),
          nmpc_.horizon(),
          static_cast<long>(detectors_.size()),
          static_cast<long>(config_.events.size()),
          static_cast<long>(std::size(settable_params))};
}

void Session::check_shape(ByteReader& r) const {
  for (long v : shape())
    if (r.i64() != v) r.fail("made for another configuration (plant, horizon, detectors, events)");
}

void Session::save_params(ByteWriter& w) const {
  for (const ParamSpec& p : settable_params) {
    const std::optional<ParamValue> v = p.get(config_);
    if (!v) {
      w.u8(kUnset);
    } else if (const double* d = std::get_if<double>(&*v)) {
      w.u8(kNumber);
      w.f64(*d);
    } else if (const bool* b = std::get_if<bool>(&*v)) {
      w.u8(kFlag);
      w.flag(*b);
    } else {
      w.u8(kVector);
      w.vec(std::get<Vec>(*v));
    }
  }
}

void Session::restore_params(ByteReader& r) {
  for (const ParamSpec& p : settable_params) {
    const std::uint8_t tag = r.u8();
    const std::uint8_t want = p.per_output ? kVector : p.domain == Domain::flag ? kFlag : kNumber;
    if (tag == kUnset) continue;  // as the document left it (a hard tube's penalty)
    if (tag != want) r.fail(std::string("the value of ") + p.name + " is of another type");
    if (tag == kNumber) p.set(config_, r.f64());
    if (tag == kFlag) p.set(config_, r.flag());
    if (tag == kVector) p.set(config_, r.vec(plant_->ny()));
  }
  nmpc_.mutable_config() = config_.controller;
  nmpc_.config_changed();
  primary_.retune(config_.detector);
}

void Session::save_attacks(ByteWriter& w) const {
  w.u64(attacks_.size());
  for (const Attack& a : attacks_) {
    const AttackConfig& c = a.config();
    w.u8(c.channel == Channel::sensor ? 0 : 1);
    w.i64(c.index);
    w.f64(c.start);
    w.flag(c.end.has_value());
    w.f64(c.end.value_or(0.0));
    save_profile(w, c.profile);
    a.save_draws(w);
  }
}

void Session::restore_attacks(ByteReader& r) {
  const std::size_t n = r.length(SIZE_MAX, 26);  // the smallest attack takes 26 bytes
  std::vector<AttackConfig> attacks(n);
  std::vector<Attack> made;
  made.reserve(n);
  for (AttackConfig& c : attacks) {
    const std::uint8_t channel = r.u8();
    if (channel > 1) r.fail("an attack's channel is " + std::to_string(channel));
    c.channel = channel == 0 ? Channel::sensor : Channel::actuator;
    const long components = c.channel == Channel::sensor ? plant_->ny() : plant_->nu();
    c.index = static_cast<int>(r.bounded(0, components - 1, "an attack's index"));
    c.start = attack_time(r);
    const bool ends = r.flag();
    const double end = attack_time(r);
    if (ends) c.end = end;
    c.profile = restore_profile(r);
    made.emplace_back(c, config_.plant.dt, channel_seed(config_.noise.seed, made.size()));
    made.back().restore_draws(r);
  }
  config_.attacks = std::move(attacks);
  attacks_ = std::move(made);
}

void Session::save_channels(ByteWriter& w) const {
  sensor_path_.save(w);
  actuator_path_.save(w);
  w.doubles(past_priors_);
  w.doubles(past_inputs_);
}

void Session::restore_channels(ByteReader& r) {
  sensor_path_.restore(r, k_);
  actuator_path_.restore(r, k_);
  r.doubles_into(past_priors_.data(), past_priors_.size());
  r.doubles_into(past_inputs_.data(), past_inputs_.size());
}

std::vector<unsigned char> Session::save() const {
  ByteWriter w(kMagic, kVersion);
  w.i64(k_);
  w.i64(history_k0_);
  for (long v : shape()) w.i64(v);
  w.u64(next_event_);
  w.vec(x_);
  w.vec(x_model_);
  w.flag(responding_);
  w.i64(calm_steps_);
  save_params(w);
  save_attacks(w);
  refs_.save(w);
  primary_.save_statistic(w);
  for (const Detector& d : detectors_) d.save(w);
  noise_.save(w);
  nmpc_.save(w);
  save_channels(w);
  if (filter_) filter_->save(w);  // only sessions with one: the format of the others is as it was
  return w.seal();
}

void Session::checkpoint_steps(std::span<const unsigned char> checkpoint, long& k,
                               long& history_first) {
  ByteReader r(checkpoint, kMagic, kVersion, "engine checkpoint");
  k = r.bounded(0, 1L << 50, "its step");
  history_first = r.bounded(0, k, "its history's first step");
}

void Session::restore(std::span<const unsigned char> checkpoint, std::span<const double> history) {
  ByteReader r(checkpoint, kMagic, kVersion, "engine checkpoint");
  k_ = r.bounded(0, 1L << 50, "its step");
  history_k0_ = r.bounded(0, k_, "its history's first step");
  check_shape(r);
  next_event_ = static_cast<std::size_t>(
      r.bounded(0, static_cast<long>(config_.events.size()), "the next event"));
  x_ = r.vec(plant_->nx());
  x_model_ = r.vec(plant_->nx());
  responding_ = r.flag();
  calm_steps_ = r.bounded(0, k_, "the calm steps");
  restore_params(r);
  restore_attacks(r);
  refs_.restore(r);
  primary_.restore_statistic(r);
  for (Detector& d : detectors_) d.restore(r);
  noise_.restore(r);
  nmpc_.restore(r);
  restore_channels(r);
  if (filter_) filter_->restore(r);
  r.finish();
  if (history.size() != static_cast<std::size_t>(k_ - history_k0_) * history_width())
    r.fail("its history has " + std::to_string(history.size()) + " values, not " +
           std::to_string((k_ - history_k0_) * history_width()));
  restore_history(history);
}

void Session::restore_history(std::span<const double> history) {
  const int ny = plant_->ny(), nu = plant_->nu();
  const std::size_t steps = history.size() / static_cast<std::size_t>(ny + nu);
  for (auto* h : {&clean_y_, &clean_u_})
    for (auto& v : *h) v.assign(steps, 0.0);
  for (std::size_t k = 0; k < steps; ++k) {
    const double* row = history.data() + k * static_cast<std::size_t>(ny + nu);
    for (int i = 0; i < ny; ++i) clean_y_[i][k] = row[i];
    for (int c = 0; c < nu; ++c) clean_u_[c][k] = row[ny + c];
  }
}

long Session::history_rows(long from, std::vector<double>& out) const {
  const long first = std::max(from, history_k0_);
  for (long k = first; k < k_; ++k) {
    const auto i = static_cast<std::size_t>(k - history_k0_);
    for (const auto& h : clean_y_) out.push_back(h[i]);
    for (const auto& h : clean_u_) out.push_back(h[i]);
  }
  return first;
}

}  // namespace tubeguard::engine
