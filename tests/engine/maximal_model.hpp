// The largest model a document can make the engine hold: nx states and nu inputs, rk4 over as many
// substeps as the bounds take (100), each equation a sum of products of states and inputs (every
// one with a second derivative, so that the Hessian's per-direction lists are full), grown term
// by term to the longest step the tape bound (100,000 entries) accepts, within one term's
// entries (about 1,300). The true plant is the
// model, so both tapes are that long.
#pragma once

#include <string>
#include <vector>

#include "engine/model.hpp"

namespace tubeguard::testing {

// `terms` products over the nx equations (the first ones one more when they do not divide).
inline engine::ModelSpec maximal_spec(int nx, int nu, int terms) {
  using engine::kInf;
  engine::ModelSpec s;
  s.name = "maximal";
  s.dt = 0.1;
  for (int i = 0; i < nx; ++i)
    s.states.push_back({"x" + std::to_string(i), "", 0.5, {0.0, kInf}, kInf});
  for (int j = 0; j < nu; ++j) s.inputs.push_back({"u" + std::to_string(j), "", {0.0, 1.0}, 0.1});
  s.outputs.push_back({"x0", "", "x0", 0.5, {-kInf, kInf}});
  s.params.push_back({"k", "", 0.01, {-kInf, kInf}, false});
  const int nz = nx + nu;
  auto var = [nx](int v) {
    return v < nx ? "x" + std::to_string(v) : "u" + std::to_string(v - nx);
  };
  for (int i = 0; i < nx; ++i) {
    std::string e = "-x" + std::to_string(i);
    const int own = terms / nx + (i < terms % nx ? 1 : 0);
    for (int t = 0; t < own; ++t) {
      const int a = (i + t) % nz, b = (i + 3 * t + 1) % nz;
      e += " + k*" + std::to_string(t + 1) + "*" + var(a) + "*" + var(b);
    }
    s.dynamics.equations.push_back(e);
  }
  s.dynamics.kind = engine::ModelDynamics::Kind::ode;
  s.dynamics.integrator = engine::ModelDynamics::Integrator::rk4;
  s.dynamics.substeps = engine::ModelBounds{}.max_substeps;
  return s;
}

inline bool model_compiles(const engine::ModelSpec& s) {
  try {
    engine::compile_model(s);
    return true;
  } catch (const engine::ModelError&) {
    return false;
  }
}

// The most terms whose step fits the tape bound.
inline int maximal_terms(int nx, int nu) {
  int lo = 0, hi = 1;
  while (model_compiles(maximal_spec(nx, nu, hi))) hi *= 2;
  while (hi - lo > 1) {
    const int mid = lo + (hi - lo) / 2;
    (model_compiles(maximal_spec(nx, nu, mid)) ? lo : hi) = mid;
  }
  return lo;
}

}  // namespace tubeguard::testing
