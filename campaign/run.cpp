#include "campaign/run.hpp"

#include <algorithm>

#include "campaign/observer.hpp"

namespace tubeguard::campaign {

RunRecord run_campaign_run(const Campaign& c, long index, const api::RunHooks& hooks,
                           const std::function<std::shared_ptr<void>(const api::Scenario&)>& hold) {
  api::Scenario s = api::parse_scenario(run_document(c, index));
  const std::shared_ptr<void> held = hold ? hold(s) : nullptr;
  engine::SolverConfig& solver = s.run.controller.solver;
  if (c.max_solve_seconds > 0.0)
    solver.max_cpu_time = std::min(solver.max_cpu_time, c.max_solve_seconds);
  if (c.max_solve_iterations > 0)
    solver.max_iter = std::min(solver.max_iter, c.max_solve_iterations);
  Observer observer(c, s);
  api::RunHooks run_hooks = hooks;
  run_hooks.sample = [&observer, &hooks](const engine::Sample& x) {
    observer.add(x);
    if (hooks.sample) hooks.sample(x);
  };
  const api::RunOutcome result = api::run_scenario(s, run_hooks).outcome;
  RunRecord r;
  r.index = index;
  r.seed = c.seed_of(index);
  r.failure = result.failure;
  r.steps = result.steps;
  observer.fill(r, result, s.steps);
  if (result.overflow) r.overflow_t = result.overflow->t;
  r.max_level = result.max_true_level;
  r.solver_failures = result.solver.failures;
  r.mean_iterations = result.solver.mean_iterations;
  r.median_solve_ms = result.solver.median_ms;
  return r;
}

}  // namespace tubeguard::campaign
