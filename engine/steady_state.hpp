// The equilibrium of a discrete-time step at an output setpoint: the (x, u) with
//   x = step(x, u)                 (nx equations)
//   y_i(x) = setpoint[i]           (ny equations: x[measured[i]], or a computed output)
// in nx + nu unknowns, by Gauss-Newton with the minimum-norm least-squares step (a complete
// orthogonal decomposition of the Jacobian), so that an underdetermined system (more inputs
// than outputs) gives the smallest step and a singular one (no input sets the outputs apart)
// a finite least-squares answer. A backtracking line search on the residual's norm keeps every
// accepted step a decrease, which bounds the work when there is no equilibrium. Clamps are kept
// as an interior-point method keeps its bounds (a start on a bound moves a little inside, a step
// goes at most 99.5% of the way to one), so that a state starting at a kink of the step (an
// empty tank) still moves. At an equilibrium, one last step on the residual averaged over 61
// points spread over 16 ulps of each state sees below the rounding of x + (the step's
// increment), which otherwise leaves the inputs tens of ulps off (steady_state.cpp, refine).
//
// The step is the caller's: to reach the true plant's equilibrium (its exact root, its clamp)
// from an empty plant, solve on the controller's smooth model first and then on the true step
// from there (tests/engine/steady_state_test.cpp, model_then_true).
//
// Deterministic: no randomness, a fixed iteration and halving budget, the same answer for the
// same inputs.
#pragma once

#include <functional>
#include <span>
#include <vector>

#include "engine/types.hpp"

namespace tubeguard::engine {

struct SteadyProblem {
  int nx = 0, nu = 0;
  std::span<const int> measured;  // ny: the state each output reads, -1: computed
  // The held outputs at x (one value per entry of measured; those of states are not read) and,
  // when grad is not null, their gradients over x (grad[k * nx + i], a row per entry). Needed
  // when some output is computed.
  std::function<void(const double* x, double* y, double* grad)> outputs;
  std::span<const double> setpoint;  // ny
  // x+ = step(x, u), and its Jacobians fx (nx x nx) and fu (nx x nu), column-major.
  std::function<void(const double* x, const double* u, double* xn, double* fx, double* fu)> step;
  // Optional: x+ alone, the same as step's. The line search and the last step's hundreds of
  // points need no Jacobian; without it they take step's.
  std::function<void(const double* x, const double* u, double* xn)> value;
  std::span<const Interval> clamp;  // nx: the iterates stay inside (empty: unbounded)
};

struct SteadyResult {
  Vec x, u;
  double residual = 0;  // the Euclidean norm of the equations' residual at (x, u)
  int iterations = 0;   // Gauss-Newton steps taken
  bool converged = false;
};

// The budget and the tolerance of solve_steady.
inline constexpr int kSteadyMaxIterations = 50;
inline constexpr int kSteadyMaxHalvings = 40;
inline constexpr double kSteadyTolerance = 1e-13;  // times max(1, |setpoint|_inf)
// Singular values below this, relative to the largest, count as zero (the rank of the COD).
inline constexpr double kSteadyRankThreshold = 1e-10;

// From the guess (x: the setpoint on measured states, the guess elsewhere; u: the guess),
// inside the clamps. At most kSteadyMaxIterations steps, each the Gauss-Newton step halved until
// the residual's norm decreases (at most kSteadyMaxHalvings times); the iteration stops when the
// residual is zero or no halving decreases it. Converged when the final residual is at most
// kSteadyTolerance relative to the setpoint's scale. Throws std::invalid_argument on sizes that
// do not fit (nx, nu above kMaxDim, spans of the wrong length, a measured index out of range).
SteadyResult solve_steady(const SteadyProblem& p, const double* x_guess, const double* u_guess);

// Which outputs an equilibrium holds at their setpoints: with more outputs than inputs not every
// setpoint is one, so the tracked output first, then the others in order, as many as there are
// inputs (at least one). The plants' u_ss and the model checker both take this rule.
std::vector<int> held_outputs(int ny, int nu, int tracked);

}  // namespace tubeguard::engine
