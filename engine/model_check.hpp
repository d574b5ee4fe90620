// What a user should know of a plant before running it: its equilibrium at a setpoint, the
// linearisation there (x+ = A x + B u, y = C x) with the eigenvalues of A, whether every state
// can be steered (the rank of [B AB .. A^{n-1}B]) and seen from the outputs (the rank of
// [C; CA; ..; CA^{n-1}]), and whether the plant's derivatives are its function's: the Jacobian
// against central differences of F = (f, w), the step and the computed outputs w = h(x), the
// Hessian of lambda^T F against central differences of the Jacobian, at a few deterministic
// points.
//
// Pure and deterministic: the sampled points come from a fixed-seed generator of this file.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <span>
#include <vector>

#include "engine/steady_state.hpp"
#include "engine/types.hpp"

namespace tubeguard::engine {

class Plant;

struct ModelCheckSetup {
  std::span<const double> x0;       // nx: the Newton guess and a point of the check (empty: 0)
  std::span<const Interval> clamp;  // nx: the equilibrium stays inside (empty: unbounded)
  std::span<const Interval> x_box;  // nx: where the sampled points lie (empty: the clamp)
  std::span<const Interval> u_box;  // nu: the inputs' bounds (empty: [0, 1])
  int samples = 4;                  // sampled points beyond the equilibrium and x0
  std::uint64_t seed = 0x5eed;      // of the sampled points and the multipliers lambda
  int tracked_output = 0;           // held first at the equilibrium (held_outputs)
};

// Singular values below this, relative to the largest, count as zero in both ranks.
inline constexpr double kRankTolerance = 1e-10;
// A derivative whose one-sided differences disagree by more than this (relatively) is at a kink
// of f (a max, an empty tank) or where f bends too sharply for a difference to tell: it is
// counted, not compared.
inline constexpr double kKinkTolerance = 1e-2;

struct Eigenvalue {
  double re = 0, im = 0, modulus = 0;
};

// One checked point: the equilibrium, x0, or a sample.
struct CheckPoint {
  enum class Kind { equilibrium, x0, sample };
  Kind kind = Kind::sample;
  int index = 0;  // of the sample (0-based); 0 for the others
  Vec x, u;
};

// The worst entry of one order: |analytic - numeric| / max(1, |analytic|, |numeric|).
// First order: row = the row of F = (f, w) (row >= nx: computed output row - nx, which is output
// DerivativeCheck::outputs[row - nx]), col = the variable of z = (x, u) (col >= nx: input
// col - nx). Second order: row and col = the two variables of z.
struct DerivativeWorst {
  double error = 0;
  int point = -1;  // into DerivativeCheck::points; -1 when nothing was compared
  int row = -1, col = -1;
  double analytic = 0, numeric = 0;
};

// One order of the check over every point.
struct DerivativeOrder {
  DerivativeWorst worst;
  int compared = 0;            // entries compared
  int kinks = 0;               // entries skipped at a kink
  DerivativeWorst first_kink;  // the first of them (error: its one-sided differences' gap)
};

struct DerivativeCheck {
  std::vector<CheckPoint> points;
  std::vector<int> outputs;  // the output each computed output is (the rows of F beyond f)
  DerivativeOrder first, second;
};

struct ModelReport {
  Dims dims;
  Vec setpoint;
  SteadyResult equilibrium;  // of the controller's model f
  std::vector<int> held;     // the outputs it holds at their setpoints (held_outputs)
  Vec steady_input;          // the plant's own u_ss for the setpoint (Plant::steady_input)
  // The linearisation at the equilibrium (at the last iterate when it did not converge).
  Eigen::MatrixXd A, B, C;
  std::vector<Eigenvalue> eigenvalues;  // by modulus, largest first
  double spectral_radius = 0;
  bool stable = false;  // every |lambda| < 1 (discrete time)
  std::vector<double> controllability_singular_values, observability_singular_values;
  int controllability_rank = 0, observability_rank = 0;
  bool controllable() const { return controllability_rank == dims.nx; }
  bool observable() const { return observability_rank == dims.nx; }
  DerivativeCheck derivatives;
};

// Throws std::invalid_argument when ny is not the plant's or a span of the setup has the wrong
// length.
ModelReport check_model(const Plant& plant, const double* setpoint, int ny,
                        const ModelCheckSetup& setup = {});

}  // namespace tubeguard::engine
