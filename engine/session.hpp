// One closed-loop run: the plant, the tube MPC, the reference buffer, the CUSUM detector,
// the attacks and the noise. A Session owns its whole state, so a server can hold many, and
// stepping it from the same RunConfig always gives the same samples, bit for bit.
#pragma once

#include <atomic>
#include <functional>
#include <memory>
#include <stdexcept>
#include <vector>

#include "engine/attack.hpp"
#include "engine/config.hpp"
#include "engine/controller.hpp"
#include "engine/detector.hpp"
#include "engine/noise.hpp"
#include "engine/plant.hpp"
#include "engine/reference.hpp"
#include "engine/sample.hpp"

namespace tubeguard::engine {

// A step whose numbers became non-finite (an overflow the configuration made possible). The
// message names the quantity, the step and the time; the session is not to be stepped again.
class NonFinite : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class Session {
 public:
  // A monotonic clock in milliseconds, used only to time solves. The engine reads no clock of
  // its own, so that without one every sample is a pure function of the configuration.
  using Clock = std::function<double()>;

  explicit Session(RunConfig config, Clock clock = {});

  // Runs step k and returns its sample (valid until the next call). Every number of the sample
  // and the next true state are finite, or the step throws NonFinite and returns no sample; an
  // interrupted solve throws Interrupted. After either, the session is not to be stepped again.
  const Sample& step();

  // See Nmpc::set_interrupt.
  void set_interrupt(const std::atomic<bool>* flag) { nmpc_.set_interrupt(flag); }
  // See Nmpc::set_between_iterations.
  void set_between_iterations(std::function<void()> f) {
    nmpc_.set_between_iterations(std::move(f));
  }

  // Changes a parameter from the next step on.
  void apply(const Setting& setting);
  // Adds an attack; returns its index in attacks().
  std::size_t add_attack(AttackConfig attack);
  // Ends attack `index` before the next step (an attack that has not started never will).
  void stop_attack(std::size_t index);
  // Starts or ends the response from the next step, whatever its mode and release rule (a live
  // command): engaged, the controller starts from its model as after an alarm.
  void engage_response();
  void release_response();
  bool responding() const { return responding_; }

  long k() const { return k_; }
  double t() const { return step_time(k_, config_.plant.dt); }
  const RunConfig& config() const { return config_; }
  const Plant& plant() const { return *plant_; }
  // The controller; its plan's x(0) is the initial state x_{0|k} of the last step's solve.
  const Nmpc& controller() const { return nmpc_; }
  const std::vector<Attack>& attacks() const { return attacks_; }
  // Oldest step whose clean channel values are still kept (what a replay can record from).
  long history_first_step() const { return history_k0_; }

 private:
  // The phases of step(), in order.
  void apply_events(double t);
  void measure(double t);
  void detect();
  void estimate(double* x) const;
  bool trigger_alarm() const;
  bool triggers_at_rest() const;
  void respond();
  void solve();
  void commit_reference();
  void actuate(double* next_x);
  void trim_history();

  RunConfig config_;
  Clock clock_;
  std::unique_ptr<Plant> plant_;
  Nmpc nmpc_;
  ReferenceBuffer refs_;
  Cusum cusum_;
  std::vector<Detector> detectors_;  // watching, in the order of config_.detectors
  Gaussian noise_;
  std::vector<Attack> attacks_;
  std::size_t next_event_ = 0;
  long k_ = 0;
  Vec x_;
  std::vector<std::vector<double>> clean_y_, clean_u_;  // per component, per step (replay)
  long history_k0_ = 0;                                 // step of clean_*_[i][0]
  std::vector<double> tube_refs_;                       // ref[k+1..k+N-1], ny each, contiguous
  // The response: the model's state, propagated with the commanded inputs from the last state
  // trusted; while responding, the controller's initial state.
  Vec x_model_;
  bool responding_ = false;
  long calm_steps_ = 0;  // consecutive steps with |y - x_model| within the release tolerance
  Sample sample_;
};

std::unique_ptr<Plant> make_plant(const PlantConfig& config);

}  // namespace tubeguard::engine
