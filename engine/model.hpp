// A plant written as a model document: its description (ModelSpec, plain values the api fills
// from JSON), compiled once into tapes (CompiledModel, immutable and shared by every session of
// the model), and the Plant that runs them (make_plant). Every plant is one of these: the
// built-in ones are documents too.
//
// The step of the controller's model and of the simulated plant is recorded on a tape with its
// integrator and substeps, so the derivatives Ipopt gets are those of the discretised step
// itself, exactly (engine/expr/expr.hpp). The controller's tape uses the smooth domain rule, the
// simulated plant's the exact one and then the states' clamps.
#pragma once

#include <limits>
#include <memory>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include "engine/types.hpp"

namespace tubeguard::engine {

class Plant;

inline constexpr double kInf = std::numeric_limits<double>::infinity();

struct ModelState {
  std::string name, unit;
  double x0 = 0.0;
  Interval clamp{-kInf, kInf};  // the simulated plant's state never leaves it (a level >= 0)
  double limit = kInf;          // above it is a safety violation (a tank's brim)
};

struct ModelInput {
  std::string name, unit;
  Interval bounds{0.0, 1.0};
  double weight = 0.1;  // the controller's default R
};

struct ModelOutput {
  std::string name, unit;
  std::string expr;  // the state it measures (a state's name)
  double setpoint = 0.0;
  Interval bounds{-kInf, kInf};  // the controller's default y_bounds
};

struct ModelParam {
  std::string name, unit;
  double value = 0.0;
  Interval range{-kInf, kInf};  // an override outside it is an error
  bool positive = false;        // and also one <= 0
};

// A named subexpression the equations may use by name.
struct ModelDefine {
  std::string name;
  std::string expr;
};

struct ModelDynamics {
  enum class Kind { ode, map };
  enum class Integrator { euler, rk4 };
  Kind kind = Kind::ode;
  Integrator integrator = Integrator::euler;
  int substeps = 1;
  std::vector<std::string> equations;  // one per state: dx/dt (ode) or x+ (map)
};

struct ModelSpec {
  std::string name, summary, source;
  std::vector<ModelState> states;
  std::vector<ModelInput> inputs;
  std::vector<ModelOutput> outputs;
  std::vector<ModelParam> params;
  std::vector<ModelDefine> defines;
  double dt = 0.1;
  double smoothing = 1e-6;  // abs/min/max in the controller's copy (expr.hpp)
  ModelDynamics dynamics;
  std::optional<ModelDynamics> true_dynamics;  // the simulated plant, when it is not the model
  int tracked_output = 0;  // which output the tracking-error expectation watches by default
};

struct ModelBounds {
  std::size_t max_nodes = 10'000;  // of the document's expressions, each parsed once
  int max_depth = 64;
  int max_count = 64;  // states, inputs, outputs, params, defines, each
  int max_substeps = 100;
  std::size_t max_tape = 100'000;  // entries of a recorded step
  std::size_t max_text = 65'536;   // bytes of one expression
};

// An error in a document, at `where` (a path inside the model: "dynamics.ode[1]",
// "outputs[0].expr", "defines[2].expr", "states[1].name") and `position` (1-based in that
// expression's text, 0 when it is not about a character).
class ModelError : public std::runtime_error {
 public:
  ModelError(std::string where, int position, const std::string& message);
  const std::string& where() const { return where_; }
  int position() const { return position_; }
  const std::string& message() const { return message_; }

 private:
  std::string where_;
  int position_;
  std::string message_;
};

class CompiledModel;

// Checks the names (unique, not reserved: dt, pi, the functions), parses every expression and
// records the two steps. Throws ModelError.
std::shared_ptr<const CompiledModel> compile_model(ModelSpec spec, const ModelBounds& bounds = {});

const ModelSpec& spec(const CompiledModel& model);
Dims dims(const CompiledModel& model);
int measured(const CompiledModel& model, int output);  // the state the output reads
// Figures of the recorded steps: tape lengths (all, and what depends on x and u).
struct TapeFigures {
  std::size_t model_length, model_varying, true_length, true_varying;
};
TapeFigures tape_figures(const CompiledModel& model);

// The bytes a model holds, from its arrays' sizes (the same on every run): `compiled`, the
// compiled model's (its two tapes and its description), shared by every plant of it; `plant`,
// what each plant of it holds of its own (its two evaluators' work arrays, engine/expr). A
// session holds one plant (its controller, estimator and detectors all read that one).
struct ModelBytes {
  std::size_t compiled = 0, plant = 0;
};
ModelBytes memory_bytes(const CompiledModel& model);
// What a plant made by make_plant holds of its own, counted on the plant itself (what
// memory_bytes(model).plant says); 0 for a plant of another kind.
std::size_t plant_memory_bytes(const Plant& plant);

// A plant of the model with these parameter values (in the order of spec().params) and step.
std::unique_ptr<Plant> make_plant(std::shared_ptr<const CompiledModel> model,
                                  std::span<const double> params, double dt);

}  // namespace tubeguard::engine
