#include "engine/model_check.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <complex>
#include <limits>
#include <stdexcept>

#include "engine/plant.hpp"

namespace tubeguard::engine {
namespace {

// SplitMix64 (Steele, Lea, Flood 2014): a fixed sequence for a seed, whatever the library.
class Sampler {
 public:
  explicit Sampler(std::uint64_t seed) : state_(seed) {}
  double uniform() {  // in [0, 1)
    std::uint64_t z = (state_ += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    z ^= z >> 31;
    return static_cast<double>(z >> 11) * 0x1.0p-53;
  }
  // Inside the box, off its edges by 5% of its width (a bound is often a kink: an empty tank).
  double inside(Interval box) { return box.lo + (0.05 + 0.9 * uniform()) * (box.hi - box.lo); }

 private:
  std::uint64_t state_;
};

constexpr double kUnbounded = std::numeric_limits<double>::infinity();

double relative(double a, double b) {
  return std::abs(a - b) / std::max({1.0, std::abs(a), std::abs(b)});
}

// The step of the central differences: the cube root of the machine epsilon balances their
// truncation (h^2) against the rounding of f (eps / h).
double difference_step(double z) { return 6.0554544523933395e-6 * std::max(1.0, std::abs(z)); }

// A bound that is not finite is x0 +- max(1, |x0|).
Interval finite(Interval box, double x0) {
  const double reach = std::max(1.0, std::abs(x0));
  if (!std::isfinite(box.lo)) box.lo = std::min(x0, box.hi) - reach;
  if (!std::isfinite(box.hi)) box.hi = std::max(x0, box.lo) + reach;
  return box;
}

int rank(const Eigen::MatrixXd& m, std::vector<double>& singular_values) {
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(m);
  const Eigen::VectorXd& s = svd.singularValues();
  singular_values.assign(s.data(), s.data() + s.size());
  if (s.size() == 0 || !(s[0] > 0.0)) return 0;
  int r = 0;
  for (Eigen::Index i = 0; i < s.size(); ++i) r += s[i] > kRankTolerance * s[0] ? 1 : 0;
  return r;
}

// The plant's functions at z = (x, u), as the checks read them: F(z) = (f(x, u), w(x)), the step
// and the computed outputs, so that h's derivatives are checked as f's are.
class Functions {
 public:
  explicit Functions(const Plant& plant)
      : plant_(plant),
        nx_(plant.nx()),
        nu_(plant.nu()),
        ne_(plant.computed_outputs()),
        fx_(nx_, nx_),
        fu_(nx_, nu_),
        w_(ne_),
        wx_(ne_, nx_),
        hw_(nx_, nx_) {}
  int nz() const { return nx_ + nu_; }
  int rows() const { return nx_ + ne_; }

  Eigen::VectorXd f(const Eigen::VectorXd& z) const {
    Eigen::VectorXd F(rows());
    plant_.f(z.data(), z.data() + nx_, F.data());
    if (ne_ > 0) plant_.output_values(z.data(), F.data() + nx_, nullptr);
    return F;
  }
  // J = [fx fu; wx 0], rows() x nz.
  Eigen::MatrixXd jacobian(const Eigen::VectorXd& z) {
    plant_.jacobian(z.data(), z.data() + nx_, fx_.data(), fu_.data());
    Eigen::MatrixXd J(rows(), nz());
    if (ne_ == 0) {
      J << fx_, fu_;
    } else {
      plant_.output_values(z.data(), w_.data(), wx_.data());
      J << fx_, fu_, wx_, Eigen::MatrixXd::Zero(ne_, nu_);
    }
    return J;
  }
  // g = J^T lambda, the gradient of lambda^T F.
  Eigen::VectorXd gradient(const Eigen::VectorXd& z, const Eigen::VectorXd& lambda) {
    return jacobian(z).transpose() * lambda;
  }
  // f's part of lambda^T F over z, plus w's, which lies in the x block.
  Eigen::MatrixXd hessian(const Eigen::VectorXd& z, const Eigen::VectorXd& lambda) {
    Eigen::MatrixXd H(nz(), nz());
    plant_.hessian(z.data(), z.data() + nx_, lambda.data(), H.data());
    if (ne_ > 0) {
      plant_.output_hessian(z.data(), lambda.data() + nx_, hw_.data());
      H.topLeftCorner(nx_, nx_) += hw_;
    }
    return H;
  }

 private:
  const Plant& plant_;
  int nx_, nu_, ne_;
  Eigen::MatrixXd fx_, fu_;
  Eigen::VectorXd w_;
  Eigen::MatrixXd wx_, hw_;
};

// Compares analytic[:, c] with central differences of fn along variable c, for every c,
// skipping the entries whose one-sided differences disagree.
template <class Fn>
void compare(const Eigen::MatrixXd& analytic, const Eigen::VectorXd& z, int point, Fn&& fn,
             DerivativeOrder& order) {
  const Eigen::VectorXd at = fn(z);
  for (Eigen::Index c = 0; c < z.size(); ++c) {
    const double h = difference_step(z[c]);
    Eigen::VectorXd zp = z, zm = z;
    zp[c] += h;
    zm[c] -= h;
    const Eigen::VectorXd up = fn(zp), down = fn(zm);
    for (Eigen::Index r = 0; r < analytic.rows(); ++r) {
      const double forward = (up[r] - at[r]) / (zp[c] - z[c]);
      const double backward = (at[r] - down[r]) / (z[c] - zm[c]);
      const double numeric = (up[r] - down[r]) / (zp[c] - zm[c]);
      const double a = analytic(r, c);
      const double gap = relative(forward, backward);
      if (!(gap <= kKinkTolerance)) {
        if (order.kinks++ == 0)
          order.first_kink = {gap, point, static_cast<int>(r), static_cast<int>(c), a, numeric};
        continue;
      }
      ++order.compared;
      const double e = relative(a, numeric);
      if (!(e <= order.worst.error) || order.worst.point < 0)
        order.worst = {e, point, static_cast<int>(r), static_cast<int>(c), a, numeric};
    }
  }
}

void check_sizes(const Plant& plant, int ny, const ModelCheckSetup& s) {
  const auto nx = static_cast<std::size_t>(plant.nx()), nu = static_cast<std::size_t>(plant.nu());
  if (ny != plant.ny()) throw std::invalid_argument("check_model: ny is not the plant's");
  if (!s.x0.empty() && s.x0.size() != nx)
    throw std::invalid_argument("check_model: x0 needs one value per state");
  if (!s.clamp.empty() && s.clamp.size() != nx)
    throw std::invalid_argument("check_model: clamp needs one interval per state");
  if (!s.x_box.empty() && s.x_box.size() != nx)
    throw std::invalid_argument("check_model: x_box needs one interval per state");
  if (!s.u_box.empty() && s.u_box.size() != nu)
    throw std::invalid_argument("check_model: u_box needs one interval per input");
  if (s.samples < 0) throw std::invalid_argument("check_model: samples must be >= 0");
  if (s.tracked_output < 0 || s.tracked_output >= ny)
    throw std::invalid_argument("check_model: tracked_output is not an output");
}

std::vector<Eigenvalue> eigenvalues(const Eigen::MatrixXd& A) {
  const Eigen::EigenSolver<Eigen::MatrixXd> solver(A, false);
  std::vector<Eigenvalue> out;
  for (Eigen::Index i = 0; i < solver.eigenvalues().size(); ++i) {
    const std::complex<double> l = solver.eigenvalues()[i];
    out.push_back({l.real(), l.imag(), std::abs(l)});
  }
  std::sort(out.begin(), out.end(), [](const Eigenvalue& a, const Eigenvalue& b) {
    if (a.modulus != b.modulus) return a.modulus > b.modulus;
    if (a.re != b.re) return a.re > b.re;
    return a.im > b.im;
  });
  return out;
}

// The plant's computed outputs at a point: their values and gradients, by output index.
class ComputedOutputs {
 public:
  explicit ComputedOutputs(const Plant& plant)
      : plant_(plant),
        nx_(plant.nx()),
        ne_(plant.computed_outputs()),
        w_(static_cast<std::size_t>(ne_)),
        wj_(static_cast<std::size_t>(ne_) * static_cast<std::size_t>(nx_)) {}
  int count() const { return ne_; }

  // The held outputs' values at x (those of computed outputs) and, with grad, their gradients
  // (a row of nx per held output), as SteadyProblem::outputs takes them.
  void held(const double* x, const std::vector<int>& held, double* y, double* grad) {
    plant_.output_values(x, w_.data(), wj_.data());
    for (std::size_t k = 0; k < held.size(); ++k) {
      if (plant_.measured(held[k]) >= 0) continue;
      const int e = index(held[k]);
      y[k] = w_[static_cast<std::size_t>(e)];
      for (int c = 0; grad && c < nx_; ++c)
        grad[static_cast<std::ptrdiff_t>(k) * nx_ + c] = gradient(e, c);
    }
  }

  // C = dy/dx at x: a measured state's row selects it, a computed output's is its gradient.
  Eigen::MatrixXd output_matrix(const double* x) {
    const int ny = plant_.ny();
    Eigen::MatrixXd C = Eigen::MatrixXd::Zero(ny, nx_);
    if (ne_ > 0) plant_.output_values(x, w_.data(), wj_.data());
    for (int i = 0; i < ny; ++i) {
      if (const int m = plant_.measured(i); m >= 0) {
        C(i, m) = 1.0;
        continue;
      }
      const int e = index(i);
      for (int c = 0; c < nx_; ++c) C(i, c) = gradient(e, c);
    }
    return C;
  }

 private:
  // A computed output's place among the computed ones.
  int index(int output) const {
    int e = 0;
    for (int i = 0; i < output; ++i) e += plant_.measured(i) < 0 ? 1 : 0;
    return e;
  }
  double gradient(int e, int c) const {
    return wj_[static_cast<std::size_t>(c) * static_cast<std::size_t>(ne_) +
               static_cast<std::size_t>(e)];
  }

  const Plant& plant_;
  int nx_, ne_;
  std::vector<double> w_, wj_;
};

}  // namespace

// One report in its order (equilibrium, linearisation, ranks, derivative check): its steps
// share the equilibrium and the matrices, which splitting would pass around.
// NOLINTNEXTLINE(readability-function-size)
ModelReport check_model(const Plant& plant, const double* setpoint, int ny,
                        const ModelCheckSetup& setup) {
  check_sizes(plant, ny, setup);
  const int nx = plant.nx(), nu = plant.nu();
  ModelReport report;
  report.dims = plant.dims();
  report.setpoint = Eigen::Map<const Eigen::VectorXd>(setpoint, ny);

  std::vector<double> x0(static_cast<std::size_t>(nx), 0.0);
  if (!setup.x0.empty()) x0.assign(setup.x0.begin(), setup.x0.end());
  std::vector<Interval> x_box(static_cast<std::size_t>(nx), Interval{-kUnbounded, kUnbounded});
  if (!setup.x_box.empty())
    x_box.assign(setup.x_box.begin(), setup.x_box.end());
  else if (!setup.clamp.empty())
    x_box.assign(setup.clamp.begin(), setup.clamp.end());
  for (std::size_t i = 0; i < x_box.size(); ++i) x_box[i] = finite(x_box[i], x0[i]);
  std::vector<Interval> u_box(static_cast<std::size_t>(nu), Interval{0.0, 1.0});
  if (!setup.u_box.empty()) u_box.assign(setup.u_box.begin(), setup.u_box.end());
  std::vector<double> u_mid(static_cast<std::size_t>(nu));
  for (std::size_t j = 0; j < u_box.size(); ++j) {
    u_box[j] = finite(u_box[j], 0.0);
    u_mid[j] = 0.5 * (u_box[j].lo + u_box[j].hi);
  }

  // The equilibrium of the controller's model, holding the outputs u_ss holds.
  const std::vector<int> held = held_outputs(ny, nu, setup.tracked_output);
  report.held = held;
  std::vector<int> measured;
  std::vector<double> target;
  for (const int i : held) {
    measured.push_back(plant.measured(i));
    target.push_back(setpoint[i]);
  }
  ComputedOutputs computed(plant);
  SteadyProblem problem;
  problem.nx = nx;
  problem.nu = nu;
  problem.measured = measured;
  problem.setpoint = target;
  problem.clamp = setup.clamp;
  if (computed.count() > 0)
    problem.outputs = [&](const double* x, double* y, double* grad) {
      computed.held(x, held, y, grad);
    };
  problem.step = [&plant](const double* x, const double* u, double* xn, double* fx, double* fu) {
    plant.f(x, u, xn);
    plant.jacobian(x, u, fx, fu);
  };
  problem.value = [&plant](const double* x, const double* u, double* xn) { plant.f(x, u, xn); };
  report.equilibrium = solve_steady(problem, x0.data(), u_mid.data());
  report.steady_input = Vec::Zero(nu);
  plant.steady_input(setpoint, report.steady_input.data());

  // The linearisation there.
  const SteadyResult& eq = report.equilibrium;
  report.A.resize(nx, nx);
  report.B.resize(nx, nu);
  plant.jacobian(eq.x.data(), eq.u.data(), report.A.data(), report.B.data());
  report.C = computed.output_matrix(eq.x.data());
  report.eigenvalues = eigenvalues(report.A);
  report.spectral_radius = report.eigenvalues.empty() ? 0.0 : report.eigenvalues.front().modulus;
  report.stable = report.spectral_radius < 1.0;

  Eigen::MatrixXd K(nx, nx * nu), O(ny * nx, nx);
  Eigen::MatrixXd AkB = report.B, CAk = report.C;
  for (int k = 0; k < nx; ++k) {
    K.middleCols(static_cast<Eigen::Index>(k) * nu, nu) = AkB;
    O.middleRows(static_cast<Eigen::Index>(k) * ny, ny) = CAk;
    AkB = report.A * AkB;
    CAk = CAk * report.A;
  }
  report.controllability_rank = rank(K, report.controllability_singular_values);
  report.observability_rank = rank(O, report.observability_singular_values);

  // The derivative check.
  DerivativeCheck& d = report.derivatives;
  d.points.push_back({CheckPoint::Kind::equilibrium, 0, eq.x, eq.u});
  d.points.push_back({CheckPoint::Kind::x0, 0, Eigen::Map<const Eigen::VectorXd>(x0.data(), nx),
                      Eigen::Map<const Eigen::VectorXd>(u_mid.data(), nu)});
  Sampler sampler(setup.seed);
  for (int s = 0; s < setup.samples; ++s) {
    CheckPoint p{CheckPoint::Kind::sample, s, Vec(nx), Vec(nu)};
    for (int i = 0; i < nx; ++i) p.x[i] = sampler.inside(x_box[static_cast<std::size_t>(i)]);
    for (int j = 0; j < nu; ++j) p.u[j] = sampler.inside(u_box[static_cast<std::size_t>(j)]);
    d.points.push_back(p);
  }
  for (int i = 0; i < ny; ++i)
    if (plant.measured(i) < 0) d.outputs.push_back(i);
  Functions fn(plant);
  for (std::size_t k = 0; k < d.points.size(); ++k) {
    const int point = static_cast<int>(k);
    Eigen::VectorXd z(fn.nz());
    z << d.points[k].x, d.points[k].u;
    // f's multipliers first, then w's: without computed outputs, the draws of f alone.
    Eigen::VectorXd lambda(fn.rows());
    for (int i = 0; i < fn.rows(); ++i) lambda[i] = 2.0 * sampler.uniform() - 1.0;
    compare(
        fn.jacobian(z), z, point, [&](const Eigen::VectorXd& v) { return fn.f(v); }, d.first);
    compare(
        fn.hessian(z, lambda), z, point,
        [&](const Eigen::VectorXd& v) { return fn.gradient(v, lambda); }, d.second);
  }
  return report;
}

}  // namespace tubeguard::engine
