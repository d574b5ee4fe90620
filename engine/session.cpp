#include "engine/session.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>
#include <string>

namespace tubeguard::engine {

std::unique_ptr<Plant> make_plant(const PlantConfig& config) {
  const PlantDescriptor* d = find_plant(config.model);
  if (!d) throw std::invalid_argument("unknown plant model: " + config.model);
  return d->make(config.params, config.dt);
}

namespace {

double tube_distance(const double* a, const double* b, int n, TubeNorm norm) {
  double acc = 0.0;
  for (int i = 0; i < n; ++i) {
    const double d = a[i] - b[i];
    acc = norm == TubeNorm::l2 ? acc + d * d : std::max(acc, std::abs(d));
  }
  return norm == TubeNorm::l2 ? std::sqrt(acc) : acc;
}

bool finite(const Vec& v) { return v.allFinite(); }

// The first quantity of the step that is not finite, or null.
const char* non_finite(const Sample& s, const double* next_x, int nx) {
  if (!finite(s.x)) return "the true state x";
  if (!finite(s.y) || !finite(s.sensor_attack)) return "the measurement y";
  if (!finite(s.ref)) return "the reference ref";
  if (!std::isfinite(s.residual)) return "the residual";
  if (!std::isfinite(s.cusum)) return "the CUSUM statistic";
  if (!finite(s.u) || !finite(s.actuator_attack) || !finite(s.u_applied)) return "the input u";
  if (!std::isfinite(s.slack)) return "the tube slack";
  if (!std::isfinite(s.solve_ms)) return "the solve time";
  if (!finite(s.setpoint) || !std::isfinite(s.radius) || !std::isfinite(s.delta) ||
      !std::isfinite(s.threshold))
    return "a parameter";
  for (int i = 0; i < nx; ++i)
    if (!std::isfinite(next_x[i])) return "the true state x";
  return nullptr;
}

RunConfig sorted_events(RunConfig c) {
  std::stable_sort(c.events.begin(), c.events.end(),
                   [](const EventConfig& a, const EventConfig& b) { return a.at < b.at; });
  return c;
}

}  // namespace

Session::Session(RunConfig config, Clock clock)
    : config_(sorted_events(std::move(config))),
      clock_(std::move(clock)),
      plant_(make_plant(config_.plant)),
      nmpc_(*plant_, config_.controller),
      refs_(config_.controller.horizon, plant_->nx()),
      cusum_(config_.detector),
      noise_(config_.noise.seed),
      x_(config_.plant.x0),
      clean_y_(plant_->nx()),
      clean_u_(plant_->nu()),
      tube_refs_((config_.controller.horizon - 1) * plant_->nx()) {
  for (const auto& a : config_.attacks) attacks_.emplace_back(a, config_.plant.dt);
  if (config_.noise.sensor_std.size() != plant_->nx())
    config_.noise.sensor_std = Vec::Zero(plant_->nx());
}

void Session::apply(const Setting& s) {
  ControllerConfig& c = nmpc_.mutable_config();
  switch (s.param) {
    case Param::tube_radius:
      c.tube.radius = std::get<double>(s.value);
      break;
    case Param::tube_enabled:
      c.tube.enabled = std::get<bool>(s.value);
      break;
    case Param::setpoint:
      c.setpoint = std::get<Vec>(s.value);
      break;
    case Param::terminal_weight:
      c.terminal_weight = std::get<double>(s.value);
      break;
    case Param::tube_soft_penalty:
      c.tube.soft_penalty = std::get<double>(s.value);
      break;
    case Param::detector_delta:
      cusum_.config().delta = std::get<double>(s.value);
      break;
    case Param::detector_threshold:
      cusum_.config().threshold = std::get<double>(s.value);
      break;
    case Param::noise_sensor_std:
      config_.noise.sensor_std = std::get<Vec>(s.value);
      break;
  }
  nmpc_.config_changed();
  config_.controller = c;
  config_.detector = cusum_.config();
}

std::size_t Session::add_attack(AttackConfig attack) {
  config_.attacks.push_back(attack);
  attacks_.emplace_back(std::move(attack), config_.plant.dt);
  return attacks_.size() - 1;
}

void Session::stop_attack(std::size_t index) {
  const double now = t();
  Attack& a = attacks_.at(index);
  const double end = std::max(now, a.config().start);
  if (!a.config().end || *a.config().end > end) {
    a.set_end(end);
    config_.attacks[index].end = end;
  }
}

const Sample& Session::step() {
  const double dt = config_.plant.dt;
  const int nx = plant_->nx(), nu = plant_->nu(), N = nmpc_.horizon();
  const double t = step_time(k_, dt);
  Sample& s = sample_;

  while (next_event_ < config_.events.size() &&
         t >= config_.events[next_event_].at - kTimeTolerance) {
    for (const Setting& setting : config_.events[next_event_].set) apply(setting);
    ++next_event_;
  }

  // Measure: y = x + noise + y^a. Noise is drawn every step, whatever its size, so that
  // changing the standard deviation mid-run does not shift the sequence.
  s.k = k_;
  s.t = t;
  s.x = x_;
  s.y.resize(nx);
  for (int i = 0; i < nx; ++i) s.y[i] = x_[i] + config_.noise.sensor_std[i] * noise_.next();
  for (int i = 0; i < nx; ++i) clean_y_[i].push_back(s.y[i]);
  s.sensor_attack = Vec::Zero(nx);
  s.attacks_active = 0;
  for (const Attack& a : attacks_) s.attacks_active += a.active(k_) ? 1 : 0;
  for (const Attack& a : attacks_) {
    const auto& c = a.config();
    if (c.channel == Channel::sensor && a.active(k_))
      s.sensor_attack[c.index] +=
          a.value(k_, clean_y_[c.index].back(), clean_y_[c.index], history_k0_);
  }
  s.y += s.sensor_attack;

  // Detect: r_k = |y_k - ref[k]|, CUSUM.
  if (k_ == 0) {
    s.ref = s.y;
    s.residual = 0.0;
  } else {
    s.ref = Eigen::Map<const Eigen::VectorXd>(refs_.get(k_), nx);
    s.residual = (s.y - s.ref).norm();
  }
  const Cusum::Update detection = cusum_.update(s.residual);
  s.cusum = detection.statistic;
  s.alarm = detection.alarm;
  s.delta = cusum_.config().delta;
  s.threshold = cusum_.config().threshold;

  // Solve: the tube holds from k = 1 on, against references fixed by earlier solves.
  const ControllerConfig& cc = nmpc_.config();
  double x0[kMaxDim];
  for (int i = 0; i < nx; ++i) x0[i] = s.y[i];
  plant_->project(x0);
  s.tube_active = cc.tube.enabled && k_ > 0;
  s.tube_enabled = cc.tube.enabled;
  s.radius = cc.tube.radius;
  if (s.tube_active) {
    for (int j = 1; j < N; ++j) std::copy_n(refs_.get(k_ + j), nx, &tube_refs_[(j - 1) * nx]);
  }
  const double t0 = clock_ ? clock_() : 0.0;
  const SolveStats stats = nmpc_.solve(x0, s.tube_active ? tube_refs_.data() : nullptr);
  s.solve_ms = clock_ ? clock_() - t0 : 0.0;
  s.solver_ok = stats.ok;
  s.solver_status = stats.status;
  s.iterations = stats.iterations;

  // Commit: ref[k+N] := y*_{N|k}; the first solve lays down ref[1..N].
  for (int j = (k_ == 0 ? 1 : N); j <= N; ++j) refs_.set(k_ + j, nmpc_.x(j));

  s.slack = 0.0;
  if (s.tube_active) {
    for (int j = 1; j < N; ++j)
      s.slack +=
          std::max(0.0, tube_distance(nmpc_.x(j), &tube_refs_[(j - 1) * nx], nx, cc.tube.norm) -
                            cc.tube.radius);
  }

  // Apply: u_k + u^a_k, saturated by the actuator.
  s.u = Eigen::Map<const Eigen::VectorXd>(nmpc_.u(0), nu);
  for (int c = 0; c < nu; ++c) clean_u_[c].push_back(s.u[c]);
  s.actuator_attack = Vec::Zero(nu);
  for (const Attack& a : attacks_) {
    const auto& c = a.config();
    if (c.channel == Channel::actuator && a.active(k_))
      s.actuator_attack[c.index] += a.value(k_, s.u[c.index], clean_u_[c.index], history_k0_);
  }
  s.u_applied.resize(nu);
  for (int c = 0; c < nu; ++c)
    s.u_applied[c] =
        std::clamp(s.u[c] + s.actuator_attack[c], cc.u_bounds[c].lo, cc.u_bounds[c].hi);
  s.setpoint = cc.setpoint;

  // Bounded history: drop the oldest half at a time, so the cost per step stays constant.
  const long limit = config_.history_limit;
  if (limit > 0 && static_cast<long>(clean_y_[0].size()) >= 2 * limit) {
    const long drop = static_cast<long>(clean_y_[0].size()) - limit;
    for (auto* h : {&clean_y_, &clean_u_})
      for (auto& v : *h) v.erase(v.begin(), v.begin() + drop);
    history_k0_ += drop;
  }

  double xn[kMaxDim];
  plant_->true_step(x_.data(), s.u_applied.data(), xn);
  // No inf or NaN leaves the engine: they would print as null (JSON) or inf (CSV) where a
  // number is promised. The state it came from is finite, so this step is the one to refuse.
  if (const char* what = non_finite(s, xn, nx)) {
    std::ostringstream why;
    why << what << " became non-finite at step " << k_ << " (t = " << t << " s)";
    throw NonFinite(why.str());
  }
  for (int i = 0; i < nx; ++i) x_[i] = xn[i];
  ++k_;
  return s;
}

}  // namespace tubeguard::engine
