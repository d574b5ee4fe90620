#include "engine/session.hpp"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <sstream>
#include <stdexcept>
#include <string>

#include "engine/model.hpp"
#include "engine/tube.hpp"

namespace tubeguard::engine {

std::unique_ptr<Plant> make_plant(const PlantConfig& config) {
  if (!config.compiled) throw std::invalid_argument("PlantConfig: no model for " + config.model);
  return make_plant(config.compiled, config.params, config.dt);
}

namespace {

bool finite(const Vec& v) { return v.allFinite(); }

// The first quantity of the step that is not finite, or null.
const char* non_finite(const Sample& s, const double* next_x, int nx) {
  if (!finite(s.x)) return "the true state x";
  if (!finite(s.y) || !finite(s.sensor_attack)) return "the measurement y";
  if (!finite(s.ref)) return "the reference ref";
  if (!std::isfinite(s.residual)) return "the residual";
  if (!std::isfinite(s.cusum)) return "the CUSUM statistic";
  for (const DetectorReading& d : s.detectors)
    if (!std::isfinite(d.statistic) || !std::isfinite(d.level)) return "a detector's statistic";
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

// The sizes of everything the configuration holds per state, output or input, and the
// components its attacks inject into: api/ validates a document against the same, so a failure
// here is a caller's bug, not a user's.
std::unique_ptr<Plant> checked(std::unique_ptr<Plant> plant, const RunConfig& c) {
  const Dims d = plant->dims();
  auto need = [](bool ok, const char* what) {
    if (!ok) throw std::invalid_argument(std::string("RunConfig: ") + what);
  };
  const ControllerConfig& cc = c.controller;
  need(c.plant.x0.size() == d.nx, "plant.x0 needs one value per state");
  need(cc.setpoint.size() == d.ny, "controller.setpoint needs one value per output");
  need(cc.Q.size() == d.ny, "controller.Q needs one value per output");
  need(cc.R.size() == d.nu, "controller.R needs one value per input");
  need(static_cast<int>(cc.u_bounds.size()) == d.nu, "controller.u_bounds needs one per input");
  need(static_cast<int>(cc.y_bounds.size()) == d.ny, "controller.y_bounds needs one per output");
  for (const AttackConfig& a : c.attacks)
    need(a.index >= 0 && a.index < (a.channel == Channel::sensor ? d.ny : d.nu),
         "an attack's index is not a component of its channel");
  for (int i : c.response.trigger_detectors)
    need(i >= 0 && static_cast<std::size_t>(i) < c.detectors.size(),
         "response.trigger_detectors names no watching detector");
  return plant;
}

// A step whose measurement never came: nothing arrived on the sensor path, nothing was sent on
// the actuator's (the plant holds what the miss says).
void mark_missed(Sample& s, int y_age) {
  s.missed = true;
  s.y_lost = true;
  s.y_age = y_age;
  s.u_lost = false;
  s.u_age = 0;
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
      plant_(checked(make_plant(config_.plant), config_)),
      nmpc_(*plant_, config_.controller),
      refs_(config_.controller.horizon, plant_->ny(), kMaxChannelDelay),
      primary_(primary_detector(config_.detector)),
      noise_(config_.noise.seed),
      x_(config_.plant.x0),
      clean_y_(plant_->ny()),
      clean_u_(plant_->nu()),
      tube_refs_(static_cast<std::size_t>(config_.controller.horizon - 1) * plant_->ny()),
      sensor_path_(plant_->ny()),
      actuator_path_(plant_->nu()),
      past_priors_(static_cast<std::size_t>(kMaxChannelDelay + 1) * plant_->nx()),
      past_inputs_(static_cast<std::size_t>(kMaxChannelDelay + 1) * plant_->nu()),
      x_late_(Vec::Zero(plant_->nx())) {
  for (const auto& a : config_.attacks)
    attacks_.emplace_back(a, config_.plant.dt, channel_seed(config_.noise.seed, attacks_.size()));
  if (config_.noise.sensor_std.size() != plant_->ny())
    config_.noise.sensor_std = Vec::Zero(plant_->ny());
  detectors_.reserve(config_.detectors.size());
  for (const DetectorSpec& d : config_.detectors)
    detectors_.emplace_back(d, *plant_, config_.noise.sensor_std);
  sample_.detectors.resize(detectors_.size());
  x_model_ = Vec::Zero(plant_->nx());
  const EstimatorConfig& e = config_.controller.estimator;
  if (e.type == EstimatorConfig::Type::ekf) {
    Vec process = e.process_std, sensor = e.sensor_std;
    if (process.size() != plant_->nx()) process = Vec::Constant(plant_->nx(), 1e-3);
    if (sensor.size() != plant_->ny()) {
      sensor = config_.noise.sensor_std;
      for (int i = 0; i < sensor.size(); ++i) sensor[i] = sensor[i] > 0.0 ? sensor[i] : 1e-3;
    }
    filter_.emplace(*plant_, process, sensor);
  }
}

void Session::engage_response() {
  responding_ = true;
  calm_steps_ = 0;
}

void Session::release_response() {
  responding_ = false;
  calm_steps_ = 0;
}

void Session::apply(const Setting& s) {
  // config_ holds the values in force; the controller and the detector work on copies of its
  // parts, refreshed here.
  param_spec(s.param).set(config_, s.value);
  nmpc_.mutable_config() = config_.controller;
  nmpc_.config_changed();
  primary_.retune(config_.detector);
}

std::size_t Session::add_attack(AttackConfig attack) {
  if (attack.index < 0 ||
      attack.index >= (attack.channel == Channel::sensor ? plant_->ny() : plant_->nu()))
    throw std::invalid_argument("an attack's index is not a component of its channel");
  config_.attacks.push_back(attack);
  attacks_.emplace_back(std::move(attack), config_.plant.dt,
                        channel_seed(config_.noise.seed, attacks_.size()));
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

const Sample& Session::step() { return advance(nullptr); }

const Sample& Session::step_external(const double* y, const double* x_true) {
  const Received received{y, x_true};
  return advance(&received);
}

const Sample& Session::advance(const Received* received) {
  const double t = step_time(k_, config_.plant.dt);
  apply_events(t);
  measure(t, received);
  receive();
  filter();
  // Without the plant's own state the sample's x is what the controller believes.
  if (received && !received->x_true) {
    estimate(sample_.x.data());
    plant_->project(sample_.x.data());
  }
  detect();
  respond();
  solve();
  commit_reference();
  double xn[kMaxDim];
  actuate(xn, received != nullptr);
  finish_step(xn);
  return sample_;
}

// No inf or NaN leaves the engine: they would print as null (JSON) or inf (CSV) where a number is
// promised. The state it came from is finite, so this step is the one to refuse.
void Session::finish_step(const double* next_x) {
  trim_history();
  const int nx = plant_->nx();
  if (const char* what = non_finite(sample_, next_x, nx)) {
    std::ostringstream why;
    why << what << " became non-finite at step " << k_ << " (t = " << sample_.t << " s)";
    throw NonFinite(why.str());
  }
  for (int i = 0; i < nx; ++i) x_[i] = next_x[i];
  ++k_;
}

const Sample& Session::miss(const double* u_hold) {
  if (k_ == 0) throw std::logic_error("Session::miss: no step before");
  const int nx = plant_->nx(), ny = plant_->ny(), nu = plant_->nu(), N = nmpc_.horizon();
  const double t = step_time(k_, config_.plant.dt);
  apply_events(t);
  Sample& s = sample_;
  s.k = k_;
  s.t = t;
  mark_missed(s, sensor_path_.age(k_));
  s.x.resize(nx);
  if (filter_) {
    s.x = filter_->estimate();
  } else {
    for (int i = 0; i < nx; ++i) s.x[i] = nmpc_.x(1)[i];
  }
  plant_->project(s.x.data());
  s.y.resize(ny);
  plant_->output(s.x.data(), s.y.data());
  for (int i = 0; i < ny; ++i) clean_y_[i].push_back(s.y[i]);
  s.sensor_attack = Vec::Zero(ny);
  s.attacks_active = 0;
  s.ref = Eigen::Map<const Eigen::VectorXd>(refs_.get(k_), ny);
  s.residual = 0.0;
  s.cusum = primary_.statistic();
  s.alarm = false;
  s.delta = config_.detector.delta;
  s.threshold = config_.detector.threshold;
  for (DetectorReading& d : s.detectors) d.alarm = false;
  s.response = responding_ ? 1 : 0;
  const ControllerConfig& cc = nmpc_.config();
  s.tube_active = false;
  s.tube_enabled = cc.tube.enabled;
  s.radius = cc.tube.radius;
  s.solver_ok = true;
  s.solver_status = 0;
  s.iterations = 0;
  s.solve_ms = 0.0;
  s.slack = 0.0;
  // ref[k+N] := ref[k+N-1]: no solve laid it down.
  double last[kMaxDim];
  std::copy_n(refs_.get(k_ + N - 1), ny, last);
  refs_.set(k_ + N, last);
  s.u.resize(nu);
  s.u_applied.resize(nu);
  for (int c = 0; c < nu; ++c) {
    s.u[c] = u_hold[c];
    s.u_applied[c] = std::clamp(u_hold[c], cc.u_bounds[c].lo, cc.u_bounds[c].hi);
  }
  for (int c = 0; c < nu; ++c) clean_u_[c].push_back(s.u_applied[c]);
  remember(nmpc_.x(1), s.u_applied.data());
  for (Detector& d : detectors_) d.commanded(s.u_applied);
  if (filter_) filter_->predict(s.u_applied.data());
  double model_next[kMaxDim];
  plant_->f(x_model_.data(), s.u_applied.data(), model_next);
  for (int i = 0; i < nx; ++i) x_model_[i] = model_next[i];
  s.actuator_attack = Vec::Zero(nu);
  s.setpoint = cc.setpoint;
  finish_step(s.x.data());
  return sample_;
}

void Session::apply_events(double t) {
  while (next_event_ < config_.events.size() &&
         t >= config_.events[next_event_].at - kTimeTolerance) {
    for (const Setting& setting : config_.events[next_event_].set) apply(setting);
    ++next_event_;
  }
}

// y = h(x) (the measured states of x, and the computed outputs of the physical plant) + noise
// + y^a. Noise is drawn every step, whatever its size, so that changing the standard deviation
// mid-run does not shift the sequence.
void Session::measure(double t, const Received* received) {
  const int ny = plant_->ny();
  Sample& s = sample_;
  s.k = k_;
  s.t = t;
  s.missed = false;
  s.y.resize(ny);
  if (received) {
    s.x.resize(plant_->nx());
    if (received->x_true)
      for (int i = 0; i < plant_->nx(); ++i) s.x[i] = received->x_true[i];
    for (int i = 0; i < ny; ++i) s.y[i] = received->y[i];
  } else {
    s.x = x_;
    double h[kMaxDim];
    plant_->true_output(x_.data(), h);
    for (int i = 0; i < ny; ++i) s.y[i] = h[i] + config_.noise.sensor_std[i] * noise_.next();
  }
  for (int i = 0; i < ny; ++i) clean_y_[i].push_back(s.y[i]);
  s.sensor_attack = Vec::Zero(ny);
  s.attacks_active = 0;
  for (const Attack& a : attacks_) s.attacks_active += a.active(k_) ? 1 : 0;
  for (const Attack& a : attacks_) {
    const auto& c = a.config();
    if (c.channel == Channel::sensor && a.active(k_))
      s.sensor_attack[c.index] +=
          a.value(k_, clean_y_[c.index].back(), clean_y_[c.index], history_k0_);
  }
  s.y += s.sensor_attack;
}

// The packet y_k (noise and value attacks included: they act at the sensor) goes through the
// sensor path; the sample's y becomes what the controller has. A late one comes with the
// estimate it gives of x_k: the prior of its step corrected with it, propagated with the model
// and the inputs commanded since.
void Session::receive() {
  Sample& s = sample_;
  const int nx = plant_->nx(), ny = plant_->ny(), nu = plant_->nu();
  const auto ring = [](long k) { return static_cast<std::size_t>(k % (kMaxChannelDelay + 1)); };
  double* prior = &past_priors_[ring(k_) * nx];
  for (int i = 0; i < nx; ++i) prior[i] = k_ == 0 ? config_.plant.x0[i] : nmpc_.x(1)[i];
  sensor_path_.send(k_, s.y.data(), draw(Channel::sensor));
  const bool arrived = sensor_path_.deliver(k_);
  const long sent = sensor_path_.held_step();
  arrival_ = !arrived ? Arrival::none : sent == k_ ? Arrival::fresh : Arrival::late;
  s.y_lost = !arrived;
  s.y_age = sensor_path_.age(k_);
  if (arrival_ == Arrival::fresh) return;
  if (sent >= 0) {
    for (int i = 0; i < ny; ++i) s.y[i] = sensor_path_.held()[i];
  } else {  // nothing yet: what the controller was told, the document's x0
    plant_->output(config_.plant.x0.data(), s.y.data());
  }
  if (arrival_ != Arrival::late || filter_) return;
  const double* then = &past_priors_[ring(sent) * nx];
  for (int i = 0; i < nx; ++i) x_late_[i] = then[i];
  read_measured(x_late_.data());
  for (long j = sent; j < k_; ++j) {
    double next[kMaxDim];
    plant_->f(x_late_.data(), &past_inputs_[ring(j) * nu], next);
    for (int i = 0; i < nx; ++i) x_late_[i] = next[i];
  }
}

// Step k's prior and input in the rings a late packet from before k is propagated with.
void Session::remember(const double* prior, const double* u) {
  const auto at = static_cast<std::size_t>(k_ % (kMaxChannelDelay + 1));
  std::copy_n(prior, plant_->nx(), &past_priors_[at * plant_->nx()]);
  std::copy_n(u, plant_->nu(), &past_inputs_[at * plant_->nu()]);
}

// The channel effects active at k on one path, drawn in the order of the attacks: lost if any
// loses the packet, their delays added.
ChannelDraw Session::draw(Channel path) {
  ChannelDraw d;
  for (Attack& a : attacks_) {
    if (a.config().channel != path || !channel_effect(a.config().profile) || !a.active(k_))
      continue;
    const ChannelDraw one = a.draw(k_);
    d.lost = d.lost || one.lost;
    d.delay = std::min(kMaxChannelDelay, d.delay + one.delay);
  }
  return d;
}

// r_k = |y_k - ref[k]|, then CUSUM.
// A measurement is judged once, when it arrives, against the reference of the step it was taken
// at; without one the statistics hold. The watching detectors' residuals follow the loop step by
// step, so they take fresh measurements only.
void Session::detect() {
  Sample& s = sample_;
  s.delta = config_.detector.delta;
  s.threshold = config_.detector.threshold;
  if (arrival_ == Arrival::none) {
    s.ref = k_ == 0 ? s.y : Eigen::Map<const Eigen::VectorXd>(refs_.get(k_), plant_->ny());
    s.residual = 0.0;
    s.cusum = primary_.statistic();
    s.alarm = false;
    for (DetectorReading& d : s.detectors) d.alarm = false;
    return;
  }
  const long at = sensor_path_.held_step();
  if (at == 0) {
    s.ref = s.y;
    s.residual = 0.0;
  } else {
    s.ref = Eigen::Map<const Eigen::VectorXd>(refs_.get(at), plant_->ny());
    s.residual = (s.y - s.ref).norm();
  }
  const Statistic::Update detection = primary_.update(s.residual);
  s.cusum = detection.statistic;
  s.alarm = detection.alarm;
  if (arrival_ == Arrival::late) {
    for (DetectorReading& d : s.detectors) d.alarm = false;
  } else if (!detectors_.empty()) {
    Vec x_hat(plant_->nx());
    estimate(x_hat.data());
    plant_->project(x_hat.data());
    for (std::size_t i = 0; i < detectors_.size(); ++i)
      s.detectors[i] = detectors_[i].observe(k_, s.y, s.ref, x_hat);
  }
}

// The filter's measurement update with y_k (at k = 0 its start, from what open loop would
// estimate); its time update follows the commanded input in actuate().
void Session::filter() {
  if (!filter_) return;
  if (k_ == 0) {
    Vec x(plant_->nx());
    for (int i = 0; i < plant_->nx(); ++i) x[i] = config_.plant.x0[i];
    if (arrival_ == Arrival::fresh) read_measured(x.data());
    filter_->start(x);
  } else if (arrival_ == Arrival::fresh) {  // a late or missing one: the prediction alone
    filter_->correct(sample_.y);
  }
}

// The controller's estimate of x_k from the sensors: the filter's, or (open loop) the measured
// states read from y_k, the others its own one-step prediction x*_{1|k-1} (at k = 0 the
// document's x0, which it is told).
void Session::estimate(double* x) const {
  if (filter_) {
    for (int i = 0; i < plant_->nx(); ++i) x[i] = filter_->estimate()[i];
    return;
  }
  if (arrival_ == Arrival::late) {
    for (int i = 0; i < plant_->nx(); ++i) x[i] = x_late_[i];
    return;
  }
  for (int i = 0; i < plant_->nx(); ++i) x[i] = k_ == 0 ? config_.plant.x0[i] : nmpc_.x(1)[i];
  if (arrival_ == Arrival::fresh) read_measured(x);
}

// The states that outputs measure, from y_k (a computed output determines no one state).
void Session::read_measured(double* x) const {
  for (int i = 0; i < plant_->ny(); ++i)
    if (const int m = plant_->measured(i); m >= 0) x[m] = sample_.y[i];
}

// Whether one of the response's triggers alarms at this step.
bool Session::trigger_alarm() const {
  const ResponseConfig& r = config_.response;
  bool alarm = r.trigger_primary && sample_.alarm;
  for (int i : r.trigger_detectors) alarm = alarm || sample_.detectors[i].alarm;
  return alarm;
}

// Whether every trigger is at rest, seeing no change: a CUSUM's statistic is 0 (the primary's
// S_{k+1}, before the restart an alarm causes), any other statistic at most its threshold.
bool Session::triggers_at_rest() const {
  const ResponseConfig& r = config_.response;
  bool rest = !r.trigger_primary || sample_.cusum == 0.0;
  for (int i : r.trigger_detectors) {
    const DetectorReading& d = sample_.detectors[i];
    rest = rest &&
           (config_.detectors[i].type == DetectorSpec::Type::cusum ? d.statistic == 0.0 : !d.alarm);
  }
  return rest;
}

// The model's state follows the loop: anchored to the measurement while every trigger is at rest
// (nothing has changed) and the response is off, else propagated (actuate()). A trigger's alarm
// engages a `model` response; the auto release needs the sensors to agree with the model for
// `hold` seconds.
void Session::respond() {
  Sample& s = sample_;
  const ResponseConfig& r = config_.response;
  if (!responding_ && (k_ == 0 || triggers_at_rest())) {
    estimate(x_model_.data());
    plant_->project(x_model_.data());
  }
  const bool alarm = trigger_alarm();
  if (!responding_ && alarm && r.mode == ResponseConfig::Mode::model) engage_response();
  if (responding_ && r.auto_release && !alarm && arrival_ == Arrival::fresh) {
    const double tolerance = r.tolerance.value_or(config_.detector.delta);
    double y_model[kMaxDim];
    plant_->output(x_model_.data(), y_model);
    calm_steps_ =
        (s.y - Eigen::Map<const Eigen::VectorXd>(y_model, plant_->ny())).norm() <= tolerance
            ? calm_steps_ + 1
            : 0;
    if (static_cast<double>(calm_steps_) * config_.plant.dt >= r.hold - kTimeTolerance)
      release_response();
  }
  s.response = responding_ ? 1 : 0;
}

// The controller starts from its estimate of x_k (estimate()), or while responding from its
// model's state, projected. The tube holds from k = 1 on, against references fixed by earlier
// solves. The slack is the plan's excursion beyond the tube.
void Session::solve() {
  const int nx = plant_->nx(), ny = plant_->ny(), N = nmpc_.horizon();
  Sample& s = sample_;
  const ControllerConfig& cc = nmpc_.config();
  // Stage j's reference in tube_refs_, (N-1) x ny from stage 1.
  auto tube_ref = [&](int j) { return &tube_refs_[static_cast<std::size_t>(j - 1) * ny]; };
  double x0[kMaxDim];
  if (responding_) {
    for (int i = 0; i < nx; ++i) x0[i] = x_model_[i];
  } else {
    estimate(x0);
  }
  plant_->project(x0);
  s.tube_active = cc.tube.enabled && k_ > 0;
  s.tube_enabled = cc.tube.enabled;
  s.radius = cc.tube.radius;
  if (s.tube_active) {
    for (int j = 1; j < N; ++j) std::copy_n(refs_.get(k_ + j), ny, tube_ref(j));
  }
  const double t0 = clock_ ? clock_() : 0.0;
  const SolveStats stats = nmpc_.solve(x0, s.tube_active ? tube_refs_.data() : nullptr);
  s.solve_ms = clock_ ? clock_() - t0 : 0.0;
  s.solver_ok = stats.ok;
  s.solver_status = stats.status;
  s.iterations = stats.iterations;

  s.slack = 0.0;
  if (s.tube_active) {
    const Tube tube(cc.tube, ny);
    double y[kMaxDim];
    for (int j = 1; j < N; ++j) {
      plant_->output(nmpc_.x(j), y);
      s.slack += std::max(0.0, tube.distance(y, tube_ref(j)) - cc.tube.radius);
    }
  }
}

// ref[k+N] := y*_{N|k}; the first solve lays down ref[1..N].
void Session::commit_reference() {
  const int N = nmpc_.horizon();
  double y[kMaxDim];
  for (int j = (k_ == 0 ? 1 : N); j <= N; ++j) {
    plant_->output(nmpc_.x(j), y);
    refs_.set(k_ + j, y);
  }
}

// u_k + u^a_k, saturated by the actuator, drives the true plant from x_k to xn (an external
// plant steps itself: xn is the sample's x).
void Session::actuate(double* xn, bool external) {
  const int nu = plant_->nu();
  Sample& s = sample_;
  const ControllerConfig& cc = nmpc_.config();
  s.u = Eigen::Map<const Eigen::VectorXd>(nmpc_.u(0), nu);
  for (int c = 0; c < nu; ++c) clean_u_[c].push_back(s.u[c]);
  std::copy_n(s.u.data(), nu,
              &past_inputs_[static_cast<std::size_t>(k_ % (kMaxChannelDelay + 1)) * nu]);
  for (Detector& d : detectors_) d.commanded(s.u);
  if (filter_) filter_->predict(s.u.data());
  double model_next[kMaxDim];
  plant_->f(x_model_.data(), s.u.data(), model_next);
  for (int i = 0; i < plant_->nx(); ++i) x_model_[i] = model_next[i];
  double delivered[kMaxDim];
  deliver_input(delivered);
  s.actuator_attack = Vec::Zero(nu);
  for (const Attack& a : attacks_) {
    const auto& c = a.config();
    if (c.channel == Channel::actuator && a.active(k_))
      s.actuator_attack[c.index] += a.value(k_, delivered[c.index], clean_u_[c.index], history_k0_);
  }
  s.u_applied.resize(nu);
  for (int c = 0; c < nu; ++c)
    s.u_applied[c] =
        std::clamp(delivered[c] + s.actuator_attack[c], cc.u_bounds[c].lo, cc.u_bounds[c].hi);
  s.setpoint = cc.setpoint;
  if (external) {
    std::copy_n(s.x.data(), plant_->nx(), xn);
  } else {
    plant_->true_step(x_.data(), s.u_applied.data(), xn);
  }
}

// The command u_k goes through the actuator path: the actuator applies the newest arrived, holds
// the one it has when none did, and before any applies 0 within its bounds.
void Session::deliver_input(double* u) {
  Sample& s = sample_;
  const int nu = plant_->nu();
  actuator_path_.send(k_, s.u.data(), draw(Channel::actuator));
  s.u_lost = !actuator_path_.deliver(k_);
  s.u_age = actuator_path_.age(k_);
  const std::vector<Interval>& bounds = nmpc_.config().u_bounds;
  for (int c = 0; c < nu; ++c)
    u[c] = actuator_path_.held_step() >= 0 ? actuator_path_.held()[c]
                                           : std::clamp(0.0, bounds[c].lo, bounds[c].hi);
}

// Drops the oldest half at a time, so that the cost per step stays constant.
void Session::trim_history() {
  const long limit = config_.history_limit;
  if (limit > 0 && static_cast<long>(clean_y_[0].size()) >= 2 * limit) {
    const long drop = static_cast<long>(clean_y_[0].size()) - limit;
    for (auto* h : {&clean_y_, &clean_u_})
      for (auto& v : *h) v.erase(v.begin(), v.begin() + drop);
    history_k0_ += drop;
  }
}

}  // namespace tubeguard::engine
