// The compiled model's insides, shared by its compiler (model.cpp) and its plant
// (model_plant.cpp); nothing outside engine/ includes it.
#pragma once

#include <memory>
#include <vector>

#include "engine/expr/expr.hpp"
#include "engine/model.hpp"

namespace tubeguard::engine {

class CompiledModel {
 public:
  ModelSpec spec;
  std::shared_ptr<const expr::Tape> model_step, true_step;
  std::vector<int> measured;  // the state each output reads, -1 for an expression
  // The outputs that are expressions of the states (their indices, in order) on tapes over x:
  // the controller's smooth copy and the simulated sensor's exact one (null when there are none).
  std::vector<int> computed;
  std::shared_ptr<const expr::Tape> model_out, true_out;
};

}  // namespace tubeguard::engine
