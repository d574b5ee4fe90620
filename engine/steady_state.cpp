#include "engine/steady_state.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace tubeguard::engine {
namespace {

// The equations at one point z = (x, u): their residual r and Jacobian J.
class Equations {
 public:
  explicit Equations(const SteadyProblem& p)
      : p_(p),
        nx_(p.nx),
        nr_(p.nx + static_cast<int>(p.measured.size())),
        xn_(nx_),
        fx_(nx_, nx_),
        fu_(nx_, p.nu),
        r_(nr_),
        J_(Eigen::MatrixXd::Zero(nr_, p.nx + p.nu)) {
    for (int i = nx_; i < nr_; ++i)
      if (const int m = p.measured[static_cast<std::size_t>(i - nx_)]; m >= 0) J_(i, m) = 1.0;
    for (const int m : p.measured) computed_ = computed_ || m < 0;
    if (computed_) {
      y_.resize(static_cast<Eigen::Index>(p.measured.size()));
      grad_.resize(static_cast<Eigen::Index>(p.measured.size()) * nx_);
    }
  }

  // Evaluates at z, the Jacobian too when asked for (or when the problem has no value alone);
  // returns the residual's norm.
  double at(const Eigen::VectorXd& z, bool with_jacobian) {
    const double* x = z.data();
    jacobian_ = with_jacobian || !p_.value;
    if (jacobian_) {
      p_.step(x, x + nx_, xn_.data(), fx_.data(), fu_.data());
      J_.topLeftCorner(nx_, nx_) = Eigen::MatrixXd::Identity(nx_, nx_) - fx_;
      J_.topRightCorner(nx_, p_.nu) = -fu_;
    } else {
      p_.value(x, x + nx_, xn_.data());
    }
    r_.head(nx_) = z.head(nx_) - xn_;
    if (computed_) p_.outputs(x, y_.data(), jacobian_ ? grad_.data() : nullptr);
    for (int i = nx_; i < nr_; ++i) {
      const auto k = static_cast<std::size_t>(i - nx_);
      const int m = p_.measured[k];
      r_[i] = (m >= 0 ? z[m] : y_[i - nx_]) - p_.setpoint[k];
      if (m < 0 && jacobian_)
        for (int c = 0; c < nx_; ++c) J_(i, c) = grad_[(i - nx_) * nx_ + c];
    }
    return r_.norm();  // NaN when anything is: no comparison takes it for a decrease
  }

  const Eigen::VectorXd& r() const { return r_; }
  const Eigen::MatrixXd& J() const { return J_; }
  bool has_jacobian() const { return jacobian_; }  // J is of the last point evaluated

 private:
  const SteadyProblem& p_;
  int nx_, nr_;
  Eigen::VectorXd xn_;
  Eigen::MatrixXd fx_, fu_;
  Eigen::VectorXd r_;
  Eigen::MatrixXd J_;
  bool jacobian_ = false;
  bool computed_ = false;     // some held output is computed (p.outputs)
  Eigen::VectorXd y_, grad_;  // their values and gradients
};

void check(const SteadyProblem& p) {
  const auto nx = static_cast<std::size_t>(p.nx);
  if (p.nx < 1 || p.nu < 0 || p.nx > kMaxDim || p.nu > kMaxDim)
    throw std::invalid_argument("solve_steady: nx must be in 1..kMaxDim, nu in 0..kMaxDim");
  if (p.setpoint.size() != p.measured.size())
    throw std::invalid_argument("solve_steady: one setpoint per measured state");
  if (!p.clamp.empty() && p.clamp.size() != nx)
    throw std::invalid_argument("solve_steady: one clamp per state, or none");
  for (int m : p.measured) {
    if (m < -1 || m >= p.nx)
      throw std::invalid_argument("solve_steady: measured state out of range");
    if (m < 0 && !p.outputs)
      throw std::invalid_argument("solve_steady: a computed output needs outputs");
  }
  if (!p.step) throw std::invalid_argument("solve_steady: no step");
}

// The clamps keep the iterates strictly inside, as an interior-point method does: a state on a
// bound (an empty tank) may sit at a kink of the step where a derivative vanishes (the smooth
// root's at h <= 0) and Gauss-Newton would never move it. So the start is moved a little inside
// and each step goes at most kToBoundary of the way to a bound; an equilibrium on a bound is
// approached geometrically.
constexpr double kToBoundary = 0.995;
constexpr double kInside = 1e-3;  // of max(1, |bound|), and at most half the clamp's width

void start_inside(const SteadyProblem& p, Eigen::VectorXd& z) {
  for (std::size_t i = 0; i < p.clamp.size(); ++i) {
    const auto k = static_cast<Eigen::Index>(i);
    const Interval c = p.clamp[i];
    const double half = 0.5 * (c.hi - c.lo);
    if (z[k] <= c.lo) z[k] = c.lo + std::min(kInside * std::max(1.0, std::abs(c.lo)), half);
    if (z[k] >= c.hi) z[k] = c.hi - std::min(kInside * std::max(1.0, std::abs(c.hi)), half);
  }
}

// The longest t <= 1 for which z - t dz stays strictly inside (a clamp of no width is fixed).
double to_boundary(const SteadyProblem& p, const Eigen::VectorXd& z, const Eigen::VectorXd& dz) {
  double t = 1.0;
  for (std::size_t i = 0; i < p.clamp.size(); ++i) {
    const auto k = static_cast<Eigen::Index>(i);
    const Interval c = p.clamp[i];
    if (!(c.lo < c.hi)) continue;
    if (dz[k] > 0.0) t = std::min(t, kToBoundary * (z[k] - c.lo) / dz[k]);
    if (dz[k] < 0.0) t = std::min(t, kToBoundary * (z[k] - c.hi) / dz[k]);
  }
  return t;
}

void clamp(const SteadyProblem& p, Eigen::VectorXd& z) {
  for (std::size_t i = 0; i < p.clamp.size(); ++i) {
    const auto k = static_cast<Eigen::Index>(i);
    z[k] = std::clamp(z[k], p.clamp[i].lo, p.clamp[i].hi);
  }
}

// Below the rounding of the step. At an equilibrium the computed residual x - step(x, u) is the
// exact one plus the rounding of x + (the step's increment), and of the increment's own terms: a
// sawtooth of up to half an ulp of each state, which no Newton step sees past (on the tanks it
// leaves u tens of ulps off). The sawtooth averages to zero over its period, so the residual at z
// is estimated as the mean of r(z + d_k) - J d_k over points z + d_k whose linearised residuals
// spread evenly over kDitherWidth ulps of every state, and one Gauss-Newton step is taken on that
// estimate. The count is prime to the width, so that no two points share a phase. On the
// quadruple tanks, 61 points over 16 ulps leave u within 9 ulps of the closed forms (4 at the
// scenarios' setpoints); 499 over 64 within 6 (2), at eight times the evaluations, and more
// points gain nothing: the rest is the rounding of the closed forms themselves. Changing these
// moves last bits of u_ss, and so the golden sums.
constexpr int kDitherPoints = 61;
constexpr double kDitherWidth = 16.0;

Eigen::VectorXd refine(const SteadyProblem& p, Equations& eq, const Eigen::VectorXd& z) {
  eq.at(z, true);
  const Eigen::MatrixXd J = eq.J();
  Eigen::CompleteOrthogonalDecomposition<Eigen::MatrixXd> cod;
  cod.setThreshold(kSteadyRankThreshold);
  cod.compute(J);
  Eigen::VectorXd ulp = Eigen::VectorXd::Zero(J.rows());
  for (int i = 0; i < p.nx; ++i) {
    const double a = std::abs(z[i]);
    ulp[i] = std::nextafter(a, std::numeric_limits<double>::infinity()) - a;
  }
  const Eigen::VectorXd unit = cod.solve(ulp);  // the move of z that shifts r by one ulp
  Eigen::VectorXd sum = Eigen::VectorXd::Zero(J.rows());
  for (int k = 0; k < kDitherPoints; ++k) {
    const double offset = kDitherWidth * ((k + 0.5) / kDitherPoints - 0.5);
    Eigen::VectorXd zk = z + offset * unit;
    clamp(p, zk);
    eq.at(zk, false);
    sum += eq.r() - J * (zk - z);
  }
  Eigen::VectorXd refined = z - cod.solve(sum / kDitherPoints);
  clamp(p, refined);
  return refined;
}

}  // namespace

SteadyResult solve_steady(const SteadyProblem& p, const double* x_guess, const double* u_guess) {
  check(p);
  const int nz = p.nx + p.nu;
  Eigen::VectorXd z(nz);
  for (int i = 0; i < p.nx; ++i) z[i] = x_guess[i];
  for (int j = 0; j < p.nu; ++j) z[p.nx + j] = u_guess[j];
  double scale = 1.0;
  for (std::size_t k = 0; k < p.measured.size(); ++k) {
    if (p.measured[k] >= 0) z[p.measured[k]] = p.setpoint[k];
    scale = std::max(scale, std::abs(p.setpoint[k]));
  }
  clamp(p, z);
  start_inside(p, z);

  Equations eq(p);
  Eigen::CompleteOrthogonalDecomposition<Eigen::MatrixXd> cod;
  cod.setThreshold(kSteadyRankThreshold);
  double norm = eq.at(z, true);
  int iterations = 0;
  while (iterations < kSteadyMaxIterations && norm > 0.0 && std::isfinite(norm)) {
    if (!eq.has_jacobian()) eq.at(z, true);
    cod.compute(eq.J());
    const Eigen::VectorXd dz = cod.solve(eq.r());  // z - dz: the Gauss-Newton step
    Eigen::VectorXd trial(nz);
    double t = to_boundary(p, z, dz), trial_norm = norm;
    int h = 0;
    for (; h <= kSteadyMaxHalvings; ++h, t *= 0.5) {
      trial = z - t * dz;
      clamp(p, trial);
      trial_norm = eq.at(trial, false);
      if (trial_norm < norm) break;
    }
    if (h > kSteadyMaxHalvings) break;  // no decrease along the step: as good as it gets
    z = trial;
    norm = trial_norm;
    ++iterations;
  }

  const double tolerance = kSteadyTolerance * scale;
  if (std::isfinite(norm) && norm <= tolerance) {
    const Eigen::VectorXd refined = refine(p, eq, z);
    const double refined_norm = eq.at(refined, false);
    if (refined_norm <= tolerance) {
      z = refined;
      norm = refined_norm;
    }
  }

  SteadyResult result;
  result.x = z.head(p.nx);
  result.u = z.tail(p.nu);
  result.residual = norm;
  result.iterations = iterations;
  result.converged = std::isfinite(norm) && norm <= tolerance;
  return result;
}

std::vector<int> held_outputs(int ny, int nu, int tracked) {
  std::vector<int> held;
  for (int k = -1; k < ny && static_cast<int>(held.size()) < std::max(nu, 1); ++k) {
    const int i = k < 0 ? tracked : k;
    if (k >= 0 && i == tracked) continue;
    held.push_back(i);
  }
  return held;
}

}  // namespace tubeguard::engine
