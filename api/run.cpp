#include "api/run.hpp"

#include <algorithm>
#include <cmath>

#include "api/result.hpp"

namespace tubeguard::api {

namespace {

// Step k: of the plant simulated, or of the recorded one (its measurement, or its miss with the
// input the plant was given then).
const engine::Sample& step(engine::Session& session, const Scenario& scenario, long k) {
  if (!scenario.recorded) return session.step();
  const Exchange& e = scenario.recorded->exchanges[static_cast<std::size_t>(k)];
  if (e.missed) return session.miss(e.u.data());
  return session.step_external(e.y.data(), e.x_true.empty() ? nullptr : e.x_true.data());
}

// Where the replayed controller's inputs part from those the plant was given: from there on the
// recorded measurements are not what the plant would have answered these inputs with.
struct ReplayComparison {
  long steps = 0, missed = 0, differing = 0;
  long first_difference = -1;
  double max_difference = 0.0;
  void compare(const engine::Sample& s, const Exchange& e) {
    ++steps;
    missed += e.missed ? 1 : 0;
    double d = 0.0;
    for (std::size_t c = 0; c < e.u.size(); ++c)
      d = std::max(d, std::abs(s.u_applied[static_cast<int>(c)] - e.u[c]));
    max_difference = std::max(max_difference, d);
    if (d > kInputTolerance) {
      ++differing;
      if (first_difference < 0) first_difference = s.k;
    }
  }
  nlohmann::json json(double dt) const {
    nlohmann::json first = nullptr;
    if (first_difference >= 0)
      first = {{"k", first_difference}, {"t", engine::step_time(first_difference, dt)}};
    return {{"steps", steps},
            {"missed", missed},
            {"inputs_differ", differing},
            {"first_input_difference", first},
            {"max_input_difference", max_difference},
            {"note", differing == 0 ? "the replayed inputs are those the plant was given"
                                    : "from first_input_difference on the replayed controller "
                                      "answers otherwise than the recorded one: the measurements "
                                      "are what the detectors would have seen, not what the plant "
                                      "would have done"}};
  }
  static constexpr double kInputTolerance = 1e-9;
};

}  // namespace

RunResult run_scenario(const Scenario& scenario, const RunHooks& hooks) {
  engine::Session session(scenario.run, hooks.clock);
  if (hooks.between_iterations) session.set_between_iterations(hooks.between_iterations);
  ResultBuilder result(scenario, session.plant());
  ReplayComparison replay;
  for (long k = 0; k < scenario.steps; ++k) {
    const engine::Sample* s = nullptr;
    try {
      s = &step(session, scenario, k);
    } catch (const engine::NonFinite& e) {
      result.fail(e.what());
      break;
    }
    result.add(*s);
    if (scenario.recorded)
      replay.compare(*s, scenario.recorded->exchanges[static_cast<std::size_t>(k)]);
    if (hooks.sample) hooks.sample(*s);
    if (hooks.progress) hooks.progress(k + 1, scenario.steps);
  }
  RunResult r = result.result();
  if (scenario.recorded) r.document["replay"] = replay.json(scenario.run.plant.dt);
  return r;
}

}  // namespace tubeguard::api
