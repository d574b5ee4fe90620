// Plain configuration of one closed-loop run, as parsed and validated by api/.
// Names follow the scenario contract and the paper: horizon (N), radius (epsilon),
// delta, threshold (gamma).
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <variant>
#include <vector>

#include "engine/types.hpp"

namespace tubeguard::engine {

struct PlantConfig {
  std::string model = "coupled_tanks";
  std::vector<double> params;  // in the order of the plant's descriptor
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

// Ipopt settings; the defaults are the fastest measured that still converge on the paper's
// scenarios (see tests/bench).
struct SolverConfig {
  int max_iter = 100;
  // Ipopt's scaled NLP error. Levels are of order 1 and the objective is scaled by ~1e-2 (the
  // penalties' gradients), so 1e-6 is ~1e-4 in the unscaled duals; 1e-8 cost ~1.2 more
  // iterations per step for no visible change in the closed loop.
  double tol = 1e-6;
  double max_cpu_time = 10.0;  // a safety net only: a solve that hits it is a failure
  double mu_init = 1e-5;       // first barrier parameter of a warm start (then adaptive)
  bool warm_start = true;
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
};

struct DetectorConfig {
  double delta = 0.01;
  double threshold = 0.1;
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
using Profile = std::variant<Bias, Ramp, Sine, Scale, Replay, Series>;

struct AttackConfig {
  Channel channel = Channel::sensor;
  int index = 0;
  double start = 0.0;
  std::optional<double> end;  // nullopt: to the end of the run
  Profile profile;
};

// Parameters that can change during a run (events, and the live API).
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

struct Setting {
  Param param;
  std::variant<double, bool, Vec> value;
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
  NoiseConfig noise;
  std::vector<AttackConfig> attacks;
  std::vector<EventConfig> events;
};

}  // namespace tubeguard::engine
