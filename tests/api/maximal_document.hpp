// tests/engine/maximal_model.hpp's model as the document a client would send.
#pragma once

#include <nlohmann/json.hpp>

#include "tests/engine/maximal_model.hpp"

namespace tubeguard::testing {

inline nlohmann::json maximal_document(int nx, int nu, int terms) {
  using nlohmann::json;
  const engine::ModelSpec s = maximal_spec(nx, nu, terms);
  json states = json::array(), inputs = json::array(), params = json::array();
  for (const engine::ModelState& x : s.states)
    states.push_back({{"name", x.name}, {"x0", x.x0}, {"clamp", {0.0, nullptr}}});
  for (const engine::ModelInput& u : s.inputs)
    inputs.push_back({{"name", u.name}, {"bounds", {u.bounds.lo, u.bounds.hi}}});
  for (const engine::ModelParam& p : s.params)
    params.push_back({{"name", p.name}, {"value", p.value}});
  return {
      {"name", s.name},
      {"dt", s.dt},
      {"states", states},
      {"inputs", inputs},
      {"outputs", json::array({{{"name", s.outputs[0].name}, {"setpoint", 0.5}}})},
      {"params", params},
      {"dynamics",
       {{"ode", s.dynamics.equations}, {"integrator", "rk4"}, {"substeps", s.dynamics.substeps}}}};
}

}  // namespace tubeguard::testing
