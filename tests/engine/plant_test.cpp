// The coupled-tanks plant: registration, exact derivatives of the controller's model, and the
// true plant's physics (clamped at empty, free to overflow).
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <memory>
#include <random>
#include <stdexcept>

#include "engine/plant.hpp"
#include "engine/session.hpp"
#include "tests/engine/fixtures.hpp"

namespace tubeguard::engine {
namespace {

constexpr double kAlpha1 = 1.75, kAlpha2 = 0.1544, kDt = 0.1;

std::unique_ptr<Plant> tanks(double dt = kDt) {
  const PlantDescriptor* d = find_plant("coupled_tanks");
  if (!d) return nullptr;
  const std::array<double, 2> params{kAlpha1, kAlpha2};
  return d->make(params, dt);
}

// |a - b| within a relative tolerance (with a tiny absolute floor for entries that are 0).
::testing::AssertionResult near_rel(double expected, double got, double rel, const char* what) {
  const double tol = rel * std::max(std::abs(expected), std::abs(got)) + 1e-10;
  if (std::abs(expected - got) <= tol) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure()
         << what << ": expected " << expected << " (finite differences), got " << got << " (|diff| "
         << std::abs(expected - got) << " > tol " << tol << ")";
}

TEST(CoupledTanksPlant, IsRegisteredWithTheContractDefaults) {
  const PlantDescriptor* d = find_plant("coupled_tanks");
  ASSERT_NE(d, nullptr) << "expected coupled_tanks in the registry, got nullptr";
  EXPECT_EQ(d->name, "coupled_tanks");
  EXPECT_EQ(d->nx, 2);
  EXPECT_EQ(d->nu, 1);
  ASSERT_EQ(d->params.size(), 2u);
  EXPECT_EQ(d->params[0].name, "alpha1");
  EXPECT_EQ(d->params[0].default_value, 1.75);
  EXPECT_TRUE(d->params[0].positive);
  EXPECT_EQ(d->params[1].name, "alpha2");
  EXPECT_EQ(d->params[1].default_value, 0.1544);
  EXPECT_TRUE(d->params[1].positive);
  EXPECT_EQ(d->x0, (std::vector<double>{0.0, 0.0}));
  EXPECT_EQ(d->setpoint, (std::vector<double>{0.8, 0.8}));
  ASSERT_EQ(d->u_bounds.size(), 1u);
  EXPECT_EQ(d->u_bounds[0].lo, 0.0);
  EXPECT_EQ(d->u_bounds[0].hi, 1.0);
  ASSERT_EQ(d->y_bounds.size(), 2u);
  for (const Interval& b : d->y_bounds) {
    EXPECT_EQ(b.lo, 0.0);
    EXPECT_EQ(b.hi, 1.0);
  }
  EXPECT_EQ(d->tracked_output, 1) << "expected tank 2 (index 1) to be tracked";
  ASSERT_NE(d->make, nullptr);

  auto p = tanks();
  ASSERT_NE(p, nullptr);
  EXPECT_EQ(p->nx(), 2);
  EXPECT_EQ(p->nu(), 1);
  EXPECT_EQ(p->safety_limit(0), 1.0);
  EXPECT_EQ(p->safety_limit(1), 1.0);
}

TEST(CoupledTanksPlant, AppearsInAllPlants) {
  const auto plants = all_plants();
  const bool found = std::any_of(plants.begin(), plants.end(), [](const PlantDescriptor* d) {
    return d->name == "coupled_tanks";
  });
  EXPECT_TRUE(found) << "expected coupled_tanks among " << plants.size() << " plants";
  EXPECT_TRUE(std::is_sorted(plants.begin(), plants.end(),
                             [](auto* a, auto* b) { return a->name < b->name; }));
}

TEST(CoupledTanksPlant, UnknownModelIsNotFound) {
  EXPECT_EQ(find_plant("quadruple_tanks_typo"), nullptr);
  PlantConfig c;
  c.model = "no_such_plant";
  EXPECT_THROW(make_plant(c), std::invalid_argument);
}

TEST(CoupledTanksPlant, ModelIsTheForwardEulerStepOfThePaper) {
  auto p = tanks();
  const double x[2] = {0.49, 0.25}, u[1] = {0.3};
  double xn[2];
  p->f(x, u, xn);
  const double s1 = std::sqrt(0.49 + 1e-9), s2 = std::sqrt(0.25 + 1e-9);
  EXPECT_NEAR(xn[0], 0.49 + kDt * (kAlpha1 * 0.3 - kAlpha2 * s1), 1e-15);
  EXPECT_NEAR(xn[1], 0.25 + kDt * kAlpha2 * (s1 - s2), 1e-15);
}

TEST(CoupledTanksPlant, JacobianMatchesFiniteDifferences) {
  auto p = tanks();
  std::mt19937_64 gen(12345);
  std::uniform_real_distribution<double> level(1e-3, 1.5), input(0.0, 1.0);
  for (int trial = 0; trial < 500; ++trial) {
    double z[3] = {level(gen), level(gen), input(gen)};  // (h1, h2, u)
    double fx[4], fu[2];
    p->jacobian(z, z + 2, fx, fu);
    for (int c = 0; c < 3; ++c) {
      const double step = 1e-5 * std::max(std::abs(z[c]), 1e-2);
      double zp[3] = {z[0], z[1], z[2]}, zm[3] = {z[0], z[1], z[2]};
      zp[c] += step;
      zm[c] -= step;
      double fp[2], fm[2];
      p->f(zp, zp + 2, fp);
      p->f(zm, zm + 2, fm);
      for (int i = 0; i < 2; ++i) {
        const double fd = (fp[i] - fm[i]) / (2.0 * step);
        const double got = c < 2 ? fx[c * 2 + i] : fu[i];
        EXPECT_TRUE(near_rel(fd, got, 1e-6, "d f_i / d z_c"))
            << "i=" << i << " c=" << c << " at h=(" << z[0] << ", " << z[1] << "), u=" << z[2];
      }
    }
  }
}

TEST(CoupledTanksPlant, HessianMatchesFiniteDifferencesOfTheJacobian) {
  auto p = tanks();
  std::mt19937_64 gen(777);
  std::uniform_real_distribution<double> level(1e-3, 1.5), input(0.0, 1.0), mult(-5.0, 5.0);
  for (int trial = 0; trial < 500; ++trial) {
    double z[3] = {level(gen), level(gen), input(gen)};
    const double lambda[2] = {mult(gen), mult(gen)};
    double h[9];
    p->hessian(z, z + 2, lambda, h);
    // Column c of the Hessian of sum_i lambda_i f_i is d/dz_c of sum_i lambda_i grad f_i.
    for (int c = 0; c < 3; ++c) {
      const double step = 1e-4 * std::max(std::abs(z[c]), 1e-2);
      double zp[3] = {z[0], z[1], z[2]}, zm[3] = {z[0], z[1], z[2]};
      zp[c] += step;
      zm[c] -= step;
      double fxp[4], fup[2], fxm[4], fum[2];
      p->jacobian(zp, zp + 2, fxp, fup);
      p->jacobian(zm, zm + 2, fxm, fum);
      for (int r = 0; r < 3; ++r) {
        // d f_i / d z_r at z+ and z-.
        double gp = 0.0, gm = 0.0;
        for (int i = 0; i < 2; ++i) {
          gp += lambda[i] * (r < 2 ? fxp[r * 2 + i] : fup[i]);
          gm += lambda[i] * (r < 2 ? fxm[r * 2 + i] : fum[i]);
        }
        const double fd = (gp - gm) / (2.0 * step);
        EXPECT_TRUE(near_rel(fd, h[c * 3 + r], 1e-6, "H(r, c)"))
            << "r=" << r << " c=" << c << " at h=(" << z[0] << ", " << z[1] << "), u=" << z[2]
            << ", lambda=(" << lambda[0] << ", " << lambda[1] << ")";
      }
    }
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < r; ++c)
        EXPECT_EQ(h[c * 3 + r], h[r * 3 + c])
            << "expected a symmetric Hessian at (" << r << ", " << c << ")";
  }
}

TEST(CoupledTanksPlant, ModelAndDerivativesStayFiniteAtAndBelowEmpty) {
  auto p = tanks();
  for (double h1 : {-0.5, -1e-12, 0.0, 1e-12}) {
    for (double h2 : {-0.2, 0.0, 0.3}) {
      const double x[2] = {h1, h2}, u[1] = {0.5}, lambda[2] = {1.0, -2.0};
      double xn[2], fx[4], fu[2], h[9];
      p->f(x, u, xn);
      p->jacobian(x, u, fx, fu);
      p->hessian(x, u, lambda, h);
      for (double v : xn) EXPECT_TRUE(std::isfinite(v)) << "f at h=(" << h1 << ", " << h2 << ")";
      for (double v : fx) EXPECT_TRUE(std::isfinite(v)) << "fx at h=(" << h1 << ", " << h2 << ")";
      for (double v : fu) EXPECT_TRUE(std::isfinite(v)) << "fu at h=(" << h1 << ", " << h2 << ")";
      for (double v : h) EXPECT_TRUE(std::isfinite(v)) << "H at h=(" << h1 << ", " << h2 << ")";
    }
  }
}

TEST(CoupledTanksPlant, TruePlantNeverGoesBelowEmpty) {
  // A long step drains more than the tank holds: the true level clamps at 0.
  auto p = tanks(/*dt=*/10.0);
  {
    const double x[2] = {0.01, 0.5}, u[1] = {0.0};
    double xn[2];
    p->true_step(x, u, xn);
    EXPECT_EQ(xn[0], 0.0) << "expected tank 1 clamped at 0, got " << xn[0];
    EXPECT_EQ(xn[1], 0.0) << "expected tank 2 clamped at 0, got " << xn[1];
  }
  auto q = tanks();
  std::mt19937_64 gen(99);
  std::uniform_real_distribution<double> level(-0.2, 1.5), input(0.0, 1.0);
  for (int trial = 0; trial < 2000; ++trial) {
    const double x[2] = {level(gen), level(gen)}, u[1] = {input(gen)};
    double xn[2], xl[2];
    q->true_step(x, u, xn);
    p->true_step(x, u, xl);
    for (int i = 0; i < 2; ++i) {
      EXPECT_GE(xn[i], 0.0) << "dt 0.1: x=(" << x[0] << ", " << x[1] << "), u=" << u[0];
      EXPECT_GE(xl[i], 0.0) << "dt 10: x=(" << x[0] << ", " << x[1] << "), u=" << u[0];
    }
  }
}

TEST(CoupledTanksPlant, TruePlantIsNotClampedAboveTheBrim) {
  auto p = tanks();
  const double x[2] = {0.99, 1.2}, u[1] = {1.0};
  double xn[2];
  p->true_step(x, u, xn);
  const double expected0 = 0.99 + kDt * (kAlpha1 - kAlpha2 * std::sqrt(0.99));
  const double expected1 = 1.2 + kDt * kAlpha2 * (std::sqrt(0.99) - std::sqrt(1.2));
  EXPECT_GT(xn[0], 1.0) << "expected an overflow above 1.0, got " << xn[0];
  EXPECT_NEAR(xn[0], expected0, 1e-15);
  EXPECT_GT(xn[1], 1.0) << "expected tank 2 left above 1.0, got " << xn[1];
  EXPECT_NEAR(xn[1], expected1, 1e-15);
}

TEST(CoupledTanksPlant, TrueStepEqualsModelAwayFromEmpty) {
  auto p = tanks();
  std::mt19937_64 gen(4242);
  std::uniform_real_distribution<double> level(1e-3, 1.5), input(0.0, 1.0);
  for (int trial = 0; trial < 2000; ++trial) {
    const double x[2] = {level(gen), level(gen)}, u[1] = {input(gen)};
    double xt[2], xm[2];
    p->true_step(x, u, xt);
    p->f(x, u, xm);
    for (int i = 0; i < 2; ++i)
      EXPECT_NEAR(xt[i], xm[i], 1e-8)
          << "component " << i << " at x=(" << x[0] << ", " << x[1] << "), u=" << u[0]
          << ": expected the true step " << xt[i] << ", got the model " << xm[i];
  }
}

TEST(CoupledTanksPlant, SteadyInputIsTheContractFormula) {
  auto p = tanks();
  for (double s : {0.0, 0.1, 0.5, 0.8, 1.0}) {
    const double sp[2] = {s, s};
    double u[1];
    p->steady_input(sp, u);
    EXPECT_DOUBLE_EQ(u[0], kAlpha2 * std::sqrt(s) / kAlpha1) << "setpoint " << s;
  }
}

TEST(CoupledTanksPlant, SteadyInputHoldsTheTruePlantAtTheSetpoint) {
  auto p = tanks();
  for (double s : {0.05, 0.3, 0.5, 0.8, 0.95}) {
    const double sp[2] = {s, s};
    double u[1], xn[2];
    p->steady_input(sp, u);
    p->true_step(sp, u, xn);
    EXPECT_NEAR(xn[0], s, 1e-12) << "setpoint " << s << ": expected h1+ = " << s << ", got "
                                 << xn[0];
    EXPECT_NEAR(xn[1], s, 1e-12) << "setpoint " << s << ": expected h2+ = " << s << ", got "
                                 << xn[1];
  }
}

// The model smooths sqrt(h) into sqrt(h + 1e-9) but u_ss is the contract's exact-sqrt formula,
// so f(sp, u_ss) misses sp by dt alpha2 (sqrt(s) - sqrt(s + 1e-9)) ~ dt alpha2 1e-9 / (2 sqrt s):
// 8.6e-12 at s = 0.8. That is the bound checked here (it is below Ipopt's tolerance).
TEST(CoupledTanksPlant, SteadyInputHoldsTheModelAtTheSetpoint) {
  auto p = tanks();
  for (double s : {0.05, 0.3, 0.5, 0.8, 0.95}) {
    const double sp[2] = {s, s};
    double u[1], xn[2];
    p->steady_input(sp, u);
    p->f(sp, u, xn);
    const double smoothing_gap = kDt * kAlpha2 * 1e-9 / (2.0 * std::sqrt(s));
    EXPECT_NEAR(xn[0], s, 1.01 * smoothing_gap + 1e-15)
        << "setpoint " << s << ": expected h1+ = " << s << ", got " << xn[0];
    EXPECT_NEAR(xn[1], s, 1e-12) << "setpoint " << s << ": expected h2+ = " << s << ", got "
                                 << xn[1];
  }
}

TEST(CoupledTanksPlant, ProjectClampsNegativeLevelsToZeroOnly) {
  auto p = tanks();
  const std::array<std::array<double, 2>, 4> in{
      {{-0.3, 0.4}, {0.2, -1e-9}, {-1.0, -2.0}, {1.3, 0.7}}};
  const std::array<std::array<double, 2>, 4> out{{{0.0, 0.4}, {0.2, 0.0}, {0.0, 0.0}, {1.3, 0.7}}};
  for (std::size_t t = 0; t < in.size(); ++t) {
    double x[2] = {in[t][0], in[t][1]};
    p->project(x);
    EXPECT_EQ(x[0], out[t][0]) << "case " << t << ": expected " << out[t][0] << ", got " << x[0];
    EXPECT_EQ(x[1], out[t][1]) << "case " << t << ": expected " << out[t][1] << ", got " << x[1];
  }
}

}  // namespace
}  // namespace tubeguard::engine
