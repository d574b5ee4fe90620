// Running a scenario to completion, transport-free: the CLI's `run` and the API's runs both
// come through here, so the two give the same numbers.
#pragma once

#include <functional>
#include <nlohmann/json.hpp>

#include "api/result.hpp"
#include "api/scenario.hpp"
#include "engine/session.hpp"

namespace tubeguard::api {

struct RunHooks {
  engine::Session::Clock clock;                       // times solves, if given
  std::function<void(const engine::Sample&)> sample;  // every sample, in order
  std::function<void(long done, long total)> progress;
  std::function<void()> between_iterations;  // of every solve (Nmpc::set_between_iterations)
};

// Returns the contract's result document and its numbers, typed. A step whose numbers become
// non-finite ends the run there: the result says so and is not ok (nothing non-finite is handed
// to the hooks).
RunResult run_scenario(const Scenario& scenario, const RunHooks& hooks = {});

}  // namespace tubeguard::api
