#include "api/run.hpp"

#include "api/result.hpp"

namespace tubeguard::api {

RunResult run_scenario(const Scenario& scenario, const RunHooks& hooks) {
  engine::Session session(scenario.run, hooks.clock);
  if (hooks.between_iterations) session.set_between_iterations(hooks.between_iterations);
  ResultBuilder result(scenario, session.plant());
  for (long k = 0; k < scenario.steps; ++k) {
    const engine::Sample* s = nullptr;
    try {
      s = &session.step();
    } catch (const engine::NonFinite& e) {
      result.fail(e.what());
      break;
    }
    result.add(*s);
    if (hooks.sample) hooks.sample(*s);
    if (hooks.progress) hooks.progress(k + 1, scenario.steps);
  }
  return result.result();
}

}  // namespace tubeguard::api
