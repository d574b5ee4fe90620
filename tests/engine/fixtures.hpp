// Shared builders for the engine tests: the paper's coupled-tanks run, built in code.
#pragma once

#include <initializer_list>
#include <memory>
#include <string>
#include <vector>

#include "engine/config.hpp"
#include "engine/plant.hpp"
#include "engine/types.hpp"
#include "tests/engine/models.hpp"

namespace tubeguard::engine::testing {

// A plant that forwards everything to another; a test overrides the one call it alters.
class ForwardingPlant : public Plant {
 public:
  explicit ForwardingPlant(std::unique_ptr<Plant> inner) : inner_(std::move(inner)) {}
  int nx() const override { return inner_->nx(); }
  int nu() const override { return inner_->nu(); }
  int ny() const override { return inner_->ny(); }
  int measured(int i) const override { return inner_->measured(i); }
  int computed_outputs() const override { return inner_->computed_outputs(); }
  void output_values(const double* x, double* w, double* jac) const override {
    inner_->output_values(x, w, jac);
  }
  void output_hessian(const double* x, const double* l, double* h) const override {
    inner_->output_hessian(x, l, h);
  }
  void true_output_values(const double* x, double* w) const override {
    inner_->true_output_values(x, w);
  }
  void f(const double* x, const double* u, double* xn) const override { inner_->f(x, u, xn); }
  void jacobian(const double* x, const double* u, double* fx, double* fu) const override {
    inner_->jacobian(x, u, fx, fu);
  }
  void hessian(const double* x, const double* u, const double* l, double* h) const override {
    inner_->hessian(x, u, l, h);
  }
  void true_step(const double* x, const double* u, double* xn) const override {
    inner_->true_step(x, u, xn);
  }
  void steady_input(const double* sp, double* u) const override { inner_->steady_input(sp, u); }
  void project(double* x) const override { inner_->project(x); }
  double safety_limit(int i) const override { return inner_->safety_limit(i); }

 private:
  std::unique_ptr<Plant> inner_;
};

inline Vec vec(std::initializer_list<double> values) {
  Vec v(static_cast<Eigen::Index>(values.size()));
  Eigen::Index i = 0;
  for (double x : values) v[i++] = x;
  return v;
}

inline std::string str(const Vec& v) {
  std::string s = "[";
  for (Eigen::Index i = 0; i < v.size(); ++i) {
    if (i) s += ", ";
    s += std::to_string(v[i]);
  }
  return s + "]";
}

// The paper's scenario: coupled tanks from empty, setpoint 0.8 in both, tube radius 0.01
// (l2, soft 1e4), CUSUM delta 0.01 threshold 0.1, no noise, no attack, no event.
inline RunConfig tanks_config(double sensor_std = 0.0, std::uint64_t seed = 7) {
  RunConfig c;
  c.plant.model = "coupled_tanks";
  c.plant.compiled = builtin("coupled_tanks");
  c.plant.params = {1.75, 0.1544};
  c.plant.dt = 0.1;
  c.plant.x0 = Vec::Zero(2);

  c.controller.horizon = 20;
  c.controller.setpoint = vec({0.8, 0.8});
  c.controller.Q = vec({1.0, 1.0});
  c.controller.R = vec({0.1});
  c.controller.terminal_weight = 10.0;
  c.controller.u_bounds = {{0.0, 1.0}};
  c.controller.y_bounds = {{0.0, 1.0}, {0.0, 1.0}};
  c.controller.y_bounds_penalty = 1e4;
  c.controller.tube.enabled = true;
  c.controller.tube.radius = 0.01;
  c.controller.tube.norm = TubeNorm::l2;
  c.controller.tube.soft_penalty = 1e4;

  c.detector.delta = 0.01;
  c.detector.threshold = 0.1;

  c.noise.sensor_std = Vec::Constant(2, sensor_std);
  c.noise.seed = seed;
  return c;
}

// The quadruple tank (minimum phase) at its steady state for the default setpoint, both levels
// at 0.6, with the scenario defaults of its document (dt 0.5, R 0.1, inputs and outputs in
// [0, 1]) and the paper's tube and detector.
inline RunConfig quadruple_config(double sensor_std = 0.0, std::uint64_t seed = 7) {
  RunConfig c = tanks_config(sensor_std, seed);
  c.plant.model = "quadruple_tank";
  c.plant.compiled = builtin("quadruple_tank");
  c.plant.params.clear();
  for (const ModelParam& p : spec(*c.plant.compiled).params) c.plant.params.push_back(p.value);
  c.plant.dt = spec(*c.plant.compiled).dt;
  c.plant.x0 = vec({0.6, 0.6, 0.0732, 0.0724});
  c.controller.setpoint = vec({0.6, 0.6});
  c.controller.R = vec({0.1, 0.1});
  c.controller.u_bounds = {{0.0, 1.0}, {0.0, 1.0}};
  return c;
}

inline AttackConfig attack(Channel channel, int index, double start, Profile profile,
                           std::optional<double> end = std::nullopt) {
  AttackConfig a;
  a.channel = channel;
  a.index = index;
  a.start = start;
  a.end = end;
  a.profile = std::move(profile);
  return a;
}

}  // namespace tubeguard::engine::testing
