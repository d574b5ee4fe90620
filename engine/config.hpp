// Plain configuration of one closed-loop run, as parsed and validated by api/.
// Names follow the scenario contract and the paper: horizon (N), radius (epsilon),
// delta, threshold (gamma).
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <variant>
#include <vector>

#include "engine/types.hpp"

namespace tubeguard::engine {

class CompiledModel;

struct PlantConfig {
  std::string model = "coupled_tanks";            // the model's name
  std::shared_ptr<const CompiledModel> compiled;  // the model (engine/model.hpp)
  std::vector<double> params;                     // in the order of the model's params
  double dt = 0.1;
  Vec x0;
};

enum class TubeNorm { l2, linf };

struct TubeConfig {
  bool enabled = true;
  double radius = 0.01;
  TubeNorm norm = TubeNorm::l2;
  std::optional<double> soft_penalty = 1e4;  // nullopt: hard constraint
};

// The solver's settings, most of them Ipopt's; the defaults are the fastest measured that still
// converge on the paper's scenarios (see tests/bench).
struct SolverConfig {
  // Ipopt is the paper's solver and the reference every other answer is checked against;
  // stagewise is tubeguard's own stage-wise interior-point method (engine/ipm/ipm.hpp).
  enum class Method { ipopt, stagewise } method = Method::ipopt;
  int max_iter = 100;
  // Ipopt's scaled NLP error. Levels are of order 1 and the objective is scaled by ~1e-2 (the
  // penalties' gradients), so 1e-6 is ~1e-4 in the unscaled duals; 1e-8 cost ~1.2 more
  // iterations per step for no visible change in the closed loop.
  double tol = 1e-6;
  double max_cpu_time = 10.0;  // a safety net only: a solve that hits it is a failure
  double mu_init = 1e-5;       // first barrier parameter of a warm start (then adaptive)
  bool warm_start = true;
  // The KKT solver inside Ipopt: this project's sparse LDLᵀ (engine/kkt) or Debian's MUMPS, kept
  // for comparison. Same closed loop either way, to the solver tolerance.
  enum class Linear { ldl, mumps } linear_solver = Linear::ldl;
  // Debian's sequential MUMPS keeps process-wide state (its MPI stub, Fortran module data), so
  // its calls are serialized across the process (engine/controller.cpp). Threads that would only
  // wait for each other there are better spent elsewhere: callers read this to place such runs.
  // The stage-wise method never calls MUMPS.
  bool process_exclusive() const {
    return method == Method::ipopt && linear_solver == Linear::mumps;
  }
};

// Where the controller's initial state comes from when the outputs do not determine it:
// open loop (the measured states read from y, the others the controller's own one-step
// prediction), or an extended Kalman filter on the model (engine::Ekf, the observer residual's).
struct EstimatorConfig {
  enum class Type { open_loop, ekf } type = Type::open_loop;
  Vec process_std;  // ekf: per state (empty: 1e-3 each)
  Vec sensor_std;   // ekf: per output (empty: the noise's, 1e-3 where that is 0)
};

struct ControllerConfig {
  int horizon = 20;
  Vec setpoint;
  Vec Q;
  Vec R;
  double terminal_weight = 10.0;
  std::vector<Interval> u_bounds;
  std::vector<Interval> y_bounds;
  std::optional<double> y_bounds_penalty = 1e4;  // nullopt: hard bounds
  TubeConfig tube;
  SolverConfig solver;
  EstimatorConfig estimator;
};

struct DetectorConfig {
  double delta = 0.01;
  double threshold = 0.1;
};

// One detector that watches the run beside the primary one (engine/detector.hpp).
struct DetectorSpec {
  enum class Residual { tube, one_step, observer };
  enum class Type { cusum, chi2, stateless, ewma };
  std::string name;
  Residual residual = Residual::tube;
  Type type = Type::cusum;
  double delta = 0.01;     // cusum
  double threshold = 0.1;  // every type
  bool reset = true;       // cusum, ewma, chi2: restart after an alarm
  int window = 1;          // chi2, in steps
  double lambda = 0.2;     // ewma, in (0, 1]
  Vec sigma;               // chi2 on tube or one_step: per-output std (empty: the noise's)
  Vec process_std;         // observer: per-state model noise (empty: 1e-3)
  Vec sensor_std;          // observer: per-output measurement noise (empty: the noise's)
};

// What the loop does after a trigger detector's alarm. `model`: stop trusting the sensors; the
// controller starts each solve from its own model, propagated with its commanded inputs from
// the last state it trusted (the last step, before the response, at which every trigger was at
// rest: a CUSUM's statistic 0, any other statistic at most its threshold). Auto release: back to
// the sensors once |y - x_model| <= tolerance for `hold` seconds without a break.
struct ResponseConfig {
  enum class Mode { none, model } mode = Mode::none;
  bool auto_release = true;
  std::optional<double> tolerance;  // nullopt: the primary detector's delta
  double hold = 10.0;
  // The triggers: the primary detector, and watching ones by their index in
  // RunConfig::detectors. Any one's alarm engages; the model is anchored while all are at rest.
  bool trigger_primary = true;
  std::vector<int> trigger_detectors;
};

struct NoiseConfig {
  Vec sensor_std;  // empty or zero: no noise
  std::uint64_t seed = 0;
};

enum class Channel { sensor, actuator };

struct Bias {
  double value;
};
struct Ramp {
  double slope;
  std::optional<double> limit;
};
struct Sine {
  double amplitude, period, phase = 0.0;
};
struct Scale {
  double factor;
};
struct Replay {
  double record_start, record_end;
};
struct Series {
  std::vector<double> values;
  bool hold = true;
};
// Channel effects: what the network between plant and controller does to a path's packets (one
// packet a step carries every component of the channel; `index` means nothing to them). They
// inject no value; engine/channel.hpp says what the loop does with a lost or late packet.
struct Loss {  // Bernoulli: each packet lost with this probability
  double probability;
};
struct GilbertElliott {  // two-state Markov chain, good at the start, stepped before each packet
  double p_good_bad, p_bad_good;
  double loss_good = 0.0, loss_bad = 1.0;  // the loss probability in each state
};
struct Delay {  // each packet arrives `steps` late, or uniformly between steps and max_steps
  int steps;
  int max_steps;  // == steps: a constant delay
};
struct Dos {};  // denial of service: nothing arrives
using Profile =
    std::variant<Bias, Ramp, Sine, Scale, Replay, Series, Loss, GilbertElliott, Delay, Dos>;

// Whether a profile is a channel effect (no additive value).
inline bool channel_effect(const Profile& p) {
  return std::holds_alternative<Loss>(p) || std::holds_alternative<GilbertElliott>(p) ||
         std::holds_alternative<Delay>(p) || std::holds_alternative<Dos>(p);
}
// The longest delay, in steps, a path holds packets for (the bound documents are held to, and
// the depth of the history a late packet is judged and propagated with).
inline constexpr int kMaxChannelDelay = 100;

struct AttackConfig {
  Channel channel = Channel::sensor;
  int index = 0;
  double start = 0.0;
  std::optional<double> end;  // nullopt: to the end of the run
  Profile profile;
};

// Parameters that can change during a run (events, and the live API); settable_params below
// describes each.
enum class Param {
  tube_radius,
  tube_enabled,
  setpoint,
  detector_delta,
  detector_threshold,
  noise_sensor_std,
  terminal_weight,
  tube_soft_penalty,
};

using ParamValue = std::variant<double, bool, Vec>;

struct Setting {
  Param param;
  ParamValue value;
};

struct EventConfig {
  double at = 0.0;
  std::vector<Setting> set;
};

struct RunConfig {
  // Clean channel values kept for replay attacks, in steps (0: all). A long-running session
  // bounds it; a run to completion keeps everything.
  long history_limit = 0;
  PlantConfig plant;
  ControllerConfig controller;
  DetectorConfig detector;
  std::vector<DetectorSpec> detectors;  // watch only; the primary is `detector`
  ResponseConfig response;
  NoiseConfig noise;
  std::vector<AttackConfig> attacks;
  std::vector<EventConfig> events;
};

// The values a parameter takes; api/ holds each to the limits of that name (api/scenario.hpp).
enum class Domain { flag, radius, magnitude, nonnegative_magnitude, weight, positive_weight };

// One settable parameter: its name in the scenario document, its values, and its place in a
// RunConfig.
struct ParamSpec {
  Param param;
  const char* name;
  Domain domain;
  bool per_output;  // one value per output (a Vec); else a number, or a bool for a flag
  std::optional<ParamValue> (*get)(const RunConfig&);  // nullopt: unset (a hard constraint)
  void (*set)(RunConfig&, const ParamValue&);
};

// Every settable parameter, in the order they are listed to users.
inline constexpr ParamSpec settable_params[] = {
    {Param::tube_radius, "controller.tube.radius", Domain::radius, false,
     [](const RunConfig& c) -> std::optional<ParamValue> { return c.controller.tube.radius; },
     [](RunConfig& c, const ParamValue& v) { c.controller.tube.radius = std::get<double>(v); }},
    {Param::tube_enabled, "controller.tube.enabled", Domain::flag, false,
     [](const RunConfig& c) -> std::optional<ParamValue> { return c.controller.tube.enabled; },
     [](RunConfig& c, const ParamValue& v) { c.controller.tube.enabled = std::get<bool>(v); }},
    {Param::setpoint, "controller.setpoint", Domain::magnitude, true,
     [](const RunConfig& c) -> std::optional<ParamValue> { return c.controller.setpoint; },
     [](RunConfig& c, const ParamValue& v) { c.controller.setpoint = std::get<Vec>(v); }},
    {Param::terminal_weight, "controller.terminal_weight", Domain::weight, false,
     [](const RunConfig& c) -> std::optional<ParamValue> { return c.controller.terminal_weight; },
     [](RunConfig& c, const ParamValue& v) { c.controller.terminal_weight = std::get<double>(v); }},
    {Param::tube_soft_penalty, "controller.tube.soft_penalty", Domain::positive_weight, false,
     [](const RunConfig& c) -> std::optional<ParamValue> {
       if (!c.controller.tube.soft_penalty) return std::nullopt;
       return *c.controller.tube.soft_penalty;
     },
     [](RunConfig& c, const ParamValue& v) {
       c.controller.tube.soft_penalty = std::get<double>(v);
     }},
    {Param::detector_delta, "detector.delta", Domain::nonnegative_magnitude, false,
     [](const RunConfig& c) -> std::optional<ParamValue> { return c.detector.delta; },
     [](RunConfig& c, const ParamValue& v) { c.detector.delta = std::get<double>(v); }},
    {Param::detector_threshold, "detector.threshold", Domain::positive_weight, false,
     [](const RunConfig& c) -> std::optional<ParamValue> { return c.detector.threshold; },
     [](RunConfig& c, const ParamValue& v) { c.detector.threshold = std::get<double>(v); }},
    {Param::noise_sensor_std, "noise.sensor_std", Domain::nonnegative_magnitude, true,
     [](const RunConfig& c) -> std::optional<ParamValue> { return c.noise.sensor_std; },
     [](RunConfig& c, const ParamValue& v) { c.noise.sensor_std = std::get<Vec>(v); }},
};

inline const ParamSpec& param_spec(Param p) {
  for (const ParamSpec& s : settable_params)
    if (s.param == p) return s;
  throw std::logic_error("a Param without a row in engine::settable_params");
}

}  // namespace tubeguard::engine
