// One closed-loop run: the plant, the tube MPC, the reference buffer, the CUSUM detector,
// the attacks and the noise. A Session owns its whole state, so a server can hold many, and
// stepping it from the same RunConfig always gives the same samples, bit for bit.
#pragma once

#include <array>
#include <atomic>
#include <functional>
#include <memory>
#include <optional>
#include <stdexcept>
#include <vector>

#include "engine/attack.hpp"
#include "engine/channel.hpp"
#include "engine/checkpoint.hpp"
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
  // Step k of a plant outside the process: y is its measurement y_k as received (ny values; the
  // sensor attacks are added to it, no noise is drawn), x_true its own state when it tells it
  // (nx values, for evaluation: the controller never reads it; null: the sample's x is the
  // controller's estimate). The input to apply is the sample's u_applied; the plant is not
  // stepped. Same contract as step() otherwise.
  const Sample& step_external(const double* y, const double* x_true);
  // Step k of an external plant whose measurement never came: the plant is taken to have
  // applied u_hold (nu values, saturated), nothing is solved or detected (the statistics hold,
  // no alarm), the reference buffer's new end repeats its last, and the sample (missed) shows
  // the controller's prediction as x and y. Not at k = 0.
  const Sample& miss(const double* u_hold);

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

  // A checkpoint: every value the samples from k() on depend on (the true state, the
  // controller's plan and warm start, the reference buffer, every detector, the noise
  // generator, the attacks, the response, the parameters in force, the counters), in the byte
  // format of engine/checkpoint.hpp, but for the clean channel history, which history_rows()
  // gives (it is the bulk, and a store keeps it in blocks beside the checkpoints).
  std::vector<unsigned char> save() const;
  // Takes back a checkpoint of a session made from the same RunConfig, and the history rows of
  // its steps [history_first_step(), k()) (history_width() values each, as history_rows()
  // wrote them): from then on it steps as the saved one would have, bit for bit
  // (tests/engine/checkpoint_test.cpp). For a session that has not stepped; throws
  // CheckpointError on bytes that do not fit it, after which it is not to be used.
  void restore(std::span<const unsigned char> checkpoint, std::span<const double> history);
  // The step and history_first_step() a checkpoint was saved at (CheckpointError if damaged).
  static void checkpoint_steps(std::span<const unsigned char> checkpoint, long& k,
                               long& history_first);
  // The clean channel values of the steps from max(from, history_first_step()) to k(), one row
  // of history_width() values a step (the outputs, then the inputs), appended to out; returns
  // the first row's step.
  long history_rows(long from, std::vector<double>& out) const;
  int history_width() const { return plant_->ny() + plant_->nu(); }

 private:
  // The phases of step(), in order.
  struct Received {  // an external plant's step (step_external)
    const double* y;
    const double* x_true;
  };
  const Sample& advance(const Received* received);
  void finish_step(const double* next_x);
  void apply_events(double t);
  void measure(double t, const Received* received);
  void receive();
  ChannelDraw draw(Channel path);
  void remember(const double* prior, const double* u);
  void deliver_input(double* u);
  void filter();
  void detect();
  void estimate(double* x) const;
  void read_measured(double* x) const;
  bool trigger_alarm() const;
  bool triggers_at_rest() const;
  void respond();
  void solve();
  void commit_reference();
  void actuate(double* next_x, bool external);
  void trim_history();
  // Parts of save() and restore().
  std::array<long, 7> shape() const;
  void check_shape(ByteReader& r) const;
  void save_params(ByteWriter& w) const;
  void restore_params(ByteReader& r);
  void save_attacks(ByteWriter& w) const;
  void restore_attacks(ByteReader& r);
  void restore_history(std::span<const double> history);
  void save_channels(ByteWriter& w) const;
  void restore_channels(ByteReader& r);

  RunConfig config_;
  Clock clock_;
  std::unique_ptr<Plant> plant_;
  Nmpc nmpc_;
  ReferenceBuffer refs_;
  Statistic primary_;                // the primary detector's CUSUM (engine::primary_detector)
  std::vector<Detector> detectors_;  // watching, in the order of config_.detectors
  std::optional<Ekf> filter_;        // the controller's estimator, when it is a filter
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
  // The channels (engine/channel.hpp) and what a late measurement is judged and propagated
  // with: per step of the last kMaxChannelDelay + 1, the open-loop estimate before the
  // measurement (the prior) and the commanded input.
  ChannelPath sensor_path_, actuator_path_;
  enum class Arrival { fresh, late, none } arrival_ = Arrival::fresh;  // this step's measurement
  std::vector<double> past_priors_, past_inputs_;                      // rings, nx and nu a step
  Vec x_late_;  // open loop: the estimate of x_k from a late measurement
  Sample sample_;
};

std::unique_ptr<Plant> make_plant(const PlantConfig& config);

}  // namespace tubeguard::engine
