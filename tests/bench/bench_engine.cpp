// Speed of the closed loop on the paper's sensor-attack scenario: coupled tanks, N = 20, l2
// tube of radius 0.01 (soft, penalty 1e4), ramp attack on sensor 1 from t = 50 s, 1000 steps
// of dt = 0.1 s. With --quadruple, tests/scenarios/quadruple-tank-sensor-attack-tank-1.json
// instead (four tanks, two measured, two pumps, at steady state; ramp on sensor 1 from
// t = 30 s; 180 steps of dt = 0.5 s; noise 0.002, seed 1, unless --noise says otherwise).
// Depends on engine/ only.
//
//   bench_engine [--quadruple] [--steps N] [--no-tube] [--noise STD]
//                [--solver ldl|mumps|stagewise|both|all] [--steady] [--trace FILE]
//                [--only loop|plants|compile]
//
// Ipopt with each of its KKT solvers and the stage-wise method (engine/ipm) run by default, one
// after the other, and print side by side (both: Ipopt's two). --steady starts the tanks at the
// setpoint with an actuator bias of 0.05 from t = 5 s instead of the sensor ramp.
// Then two sections about model documents (plant_compare.hpp), unless --only picks one section:
// "plants", the closed loop on each built-in document plant against the hand-written plant it
// replaced (coupled tanks 600 steps, quadruple tank 180; --steps N: N each), in instructions per
// step and how many of them the plant takes; "compile", compile_model on a 10,000-node document.
// --trace writes one line per step (k, t, x, y, u, residual, cusum, alarm, iterations, status), to
// check that a solver change leaves the closed loop as it was.
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <utility>
#include <vector>

#include "api/models.hpp"
#include "api/result.hpp"
#include "app/process_tuning.hpp"
#include "campaign/clock.hpp"
#include "engine/session.hpp"
#include "tests/bench/plant_compare.hpp"

using namespace tubeguard::engine;

namespace {

using tubeguard::campaign::now_ms;
// The result's quantile, so that the bench's median and p90 are the result's.
using tubeguard::api::percentile;

RunConfig paper_scenario(bool tube, double noise_std) {
  RunConfig c;
  c.plant.compiled = tubeguard::api::find_model("coupled_tanks")->compiled;
  c.plant.params = {1.75, 0.1544};
  c.plant.x0 = Vec::Zero(2);
  c.controller.horizon = 20;
  c.controller.setpoint = Vec::Constant(2, 0.8);
  c.controller.Q = Vec::Constant(2, 1.0);
  c.controller.R = Vec::Constant(1, 0.1);
  c.controller.u_bounds = {{0.0, 1.0}};
  c.controller.y_bounds = {{0.0, 1.0}, {0.0, 1.0}};
  c.controller.tube.enabled = tube;
  c.noise.sensor_std = Vec::Constant(2, noise_std);
  c.noise.seed = 7;
  AttackConfig a;
  a.channel = Channel::sensor;
  a.index = 0;
  a.start = 50.0;
  a.profile = Ramp{-0.02, -0.3};
  c.attacks.push_back(a);
  return c;
}

RunConfig quadruple_scenario(bool tube, double noise_std) {
  RunConfig c;
  c.plant.model = "quadruple_tank";
  c.plant.compiled = tubeguard::api::find_model(c.plant.model)->compiled;
  for (const ModelParam& p : spec(*c.plant.compiled).params) c.plant.params.push_back(p.value);
  c.plant.dt = 0.5;
  c.plant.x0.resize(4);
  c.plant.x0 << 0.6, 0.6, 0.0732, 0.0724;
  c.controller.horizon = 20;
  c.controller.setpoint = Vec::Constant(2, 0.6);
  c.controller.Q = Vec::Constant(2, 1.0);
  c.controller.R = Vec::Constant(2, 0.1);
  c.controller.u_bounds = {{0.0, 1.0}, {0.0, 1.0}};
  c.controller.y_bounds = {{0.0, 1.0}, {0.0, 1.0}};
  c.controller.tube.enabled = tube;
  c.noise.sensor_std = Vec::Constant(2, noise_std);
  c.noise.seed = 1;
  AttackConfig a;
  a.channel = Channel::sensor;
  a.index = 0;
  a.start = 30.0;
  a.profile = Ramp{-0.02, -0.45};
  c.attacks.push_back(a);
  return c;
}

struct Figures {
  std::vector<double> ms;
  long iterations = 0, failures = 0;
  double first_alarm = -1.0, overflow = -1.0, wall = 0.0;
};

Figures run(const RunConfig& config, long steps, FILE* trace) {
  Figures f;
  const double wall0 = now_ms();
  Session session(config, now_ms);
  f.ms.reserve(static_cast<std::size_t>(std::max(steps, 0L)));
  for (long k = 0; k < steps; ++k) {
    const Sample& s = session.step();
    f.ms.push_back(s.solve_ms);
    f.iterations += s.iterations;
    f.failures += !s.solver_ok;
    if (s.alarm && f.first_alarm < 0.0) f.first_alarm = s.t;
    for (int i = 0; i < s.x.size() && f.overflow < 0.0; ++i)
      if (s.x[i] > session.plant().safety_limit(i)) f.overflow = s.t;
    if (trace)
      std::fprintf(trace, "%ld %.1f %.9f %.9f %.9f %.9f %.9f %.9f %.9f %d %d %d\n", s.k, s.t,
                   s.x[0], s.x[1], s.y[0], s.y[1], s.u[0], s.residual, s.cusum, s.alarm,
                   s.iterations, s.solver_status);
  }
  f.wall = now_ms() - wall0;
  return f;
}

int usage(const char* argv0) {
  std::fprintf(stderr,
               "usage: %s [--quadruple] [--steps N] [--no-tube] [--noise STD] "
               "[--solver ldl|mumps|stagewise|both|all] [--steady] [--trace FILE]\n"
               "       [--only loop|plants|compile]\n",
               argv0);
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  tubeguard::app::tune_process();
  long steps = -1;
  bool tube = true, quadruple = false, steady = false;
  double noise_std = -1.0;
  std::string solver = "all";
  const char* trace_path = nullptr;
  std::string only;
  for (int i = 1; i < argc; ++i) {
    const bool has_value = i + 1 < argc;
    if (!std::strcmp(argv[i], "--quadruple")) {
      quadruple = true;
    } else if (!std::strcmp(argv[i], "--steps") && has_value) {
      steps = std::atol(argv[++i]);
    } else if (!std::strcmp(argv[i], "--steady")) {
      steady = true;
    } else if (!std::strcmp(argv[i], "--no-tube")) {
      tube = false;
    } else if (!std::strcmp(argv[i], "--noise") && has_value) {
      noise_std = std::atof(argv[++i]);
    } else if (!std::strcmp(argv[i], "--solver") && has_value) {
      solver = argv[++i];
      if (solver != "ldl" && solver != "mumps" && solver != "stagewise" && solver != "both" &&
          solver != "all")
        return usage(argv[0]);
    } else if (!std::strcmp(argv[i], "--trace") && has_value) {
      trace_path = argv[++i];
    } else if (!std::strcmp(argv[i], "--only") && has_value) {
      only = argv[++i];
      if (only != "loop" && only != "plants" && only != "compile") return usage(argv[0]);
    } else {
      return usage(argv[0]);
    }
  }
  const long given_steps = steps;
  if (steps < 0) steps = quadruple ? 180 : 1000;
  if (noise_std < 0.0) noise_std = quadruple ? 0.002 : 0.0;
  auto scenario = [&] {
    RunConfig c = quadruple ? quadruple_scenario(tube, noise_std) : paper_scenario(tube, noise_std);
    if (steady) {  // at the setpoint, an actuator attack instead of the sensor's
      c.plant.x0 = quadruple ? c.plant.x0 : Vec::Constant(2, 0.8);
      c.attacks[0].channel = Channel::actuator;
      c.attacks[0].start = 5.0;
      c.attacks[0].profile = Bias{0.05};
    }
    return c;
  };
  if (!only.empty() && only != "loop") {
    if (only == "plants")
      tubeguard::bench::print_plant_comparison(given_steps < 0 ? 600 : given_steps,
                                               given_steps < 0 ? 180 : given_steps);
    else
      tubeguard::bench::print_compile_figure(50);
    return 0;
  }
  FILE* trace = trace_path ? std::fopen(trace_path, "w") : nullptr;
  if (trace_path && !trace) {
    std::perror(trace_path);
    return 1;
  }
  struct Column {
    const char* name;
    SolverConfig::Method method;
    SolverConfig::Linear linear;
  };
  std::vector<Column> solvers;
  const bool all = solver == "all";
  if (all || solver == "ldl" || solver == "both")
    solvers.push_back({"ipopt+ldl", SolverConfig::Method::ipopt, SolverConfig::Linear::ldl});
  if (all || solver == "mumps" || solver == "both")
    solvers.push_back({"ipopt+mumps", SolverConfig::Method::ipopt, SolverConfig::Linear::mumps});
  if (all || solver == "stagewise")
    solvers.push_back({"stagewise", SolverConfig::Method::stagewise, SolverConfig::Linear::ldl});
  std::vector<Figures> figures;
  for (const Column& col : solvers) {
    RunConfig c = scenario();
    c.controller.solver.method = col.method;
    c.controller.solver.linear_solver = col.linear;
    figures.push_back(run(c, steps, figures.empty() ? trace : nullptr));
  }
  if (trace) std::fclose(trace);
  if (steps <= 0) return 0;

  const double n = static_cast<double>(steps);
  const double dt_ms = scenario().plant.dt * 1e3;
  std::printf("scenario        %s sensor attack, N=20, %s, %ld steps\n",
              quadruple ? "quadruple tank" : "paper", tube ? "tube" : "no tube", steps);
  std::printf("%-16s", "solver");
  for (const Column& col : solvers) std::printf("%16s", col.name);
  std::printf("\n");
  auto row = [&](const char* label, auto value) {
    std::printf("%-16s", label);
    for (const Figures& f : figures) std::printf("%16.3f", static_cast<double>(value(f)));
    std::printf("\n");
  };
  row("median solve ms", [](const Figures& f) { return percentile(f.ms, 0.5); });
  row("p90 solve ms", [](const Figures& f) { return percentile(f.ms, 0.9); });
  row("max solve ms", [](const Figures& f) { return *std::max_element(f.ms.begin(), f.ms.end()); });
  row("mean iterations", [&](const Figures& f) { return static_cast<double>(f.iterations) / n; });
  row("solver failures", [](const Figures& f) { return f.failures; });
  row("steps/s", [&](const Figures& f) { return n / (f.wall * 1e-3); });
  row("x real time", [&](const Figures& f) { return n * dt_ms / f.wall; });
  row("wall ms", [](const Figures& f) { return f.wall; });
  row("first alarm s", [](const Figures& f) { return f.first_alarm; });
  row("overflow s", [](const Figures& f) { return f.overflow; });
  std::printf("(first alarm / overflow -1: none)\n");
  if (only.empty()) {
    tubeguard::bench::print_plant_comparison(given_steps < 0 ? 600 : given_steps,
                                             given_steps < 0 ? 180 : given_steps);
    tubeguard::bench::print_compile_figure(50);
  }
  return 0;
}
