// The stage-wise interior-point method (engine/ipm/ipm.hpp) in the closed loop, beside Ipopt.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "engine/session.hpp"
#include "tests/engine/fixtures.hpp"

namespace tubeguard::engine {
namespace {

using testing::attack;
using testing::tanks_config;
using testing::vec;

std::vector<Sample> run(RunConfig c, SolverConfig::Method method, int steps) {
  c.controller.solver.method = method;
  Session s(c);
  std::vector<Sample> out;
  for (int k = 0; k < steps; ++k) out.push_back(s.step());
  return out;
}

// The paper's tanks at the setpoint with an actuator attack from 5 s: the tube and the
// output bounds both change activity, and the warm starts of every step are exercised.
RunConfig steady_with_attack() {
  RunConfig c = tanks_config();
  c.plant.x0 = vec({0.8, 0.8});
  c.attacks.push_back(attack(Channel::actuator, 0, 5.0, Bias{0.05}));
  return c;
}

// The paper's tanks at the setpoint: every step a warm start from the shifted plan, primal and
// dual, with the tube active once the references fill.
TEST(Stagewise, AtSteadyStateTheClosedLoopIsIpopts) {
  RunConfig c = tanks_config();
  c.plant.x0 = vec({0.8, 0.8});
  c.controller.solver.tol = 1e-9;
  const auto a = run(c, SolverConfig::Method::ipopt, 100);
  const auto b = run(c, SolverConfig::Method::stagewise, 100);
  long it_a = 0, it_b = 0;
  for (std::size_t k = 0; k < a.size(); ++k) {
    ASSERT_TRUE(a[k].solver_ok) << k;
    ASSERT_EQ(b[k].solver_status, 0) << "step " << k << ": solved";
    ASSERT_NEAR(a[k].u[0], b[k].u[0], 1e-6) << "step " << k;
    ASSERT_NEAR(a[k].x[0], b[k].x[0], 1e-6) << "step " << k;
    it_a += a[k].iterations;
    it_b += b[k].iterations;
  }
  EXPECT_LE(it_b, it_a + it_a / 5) << "about Ipopt's iterations, warm started";
}

// The same from the setpoint with an actuator attack from 5 s: the tube and the output bounds
// change activity, and the warm starts have to follow. Where they do (steps 53 and 54), the
// two methods' points, each within tol of a KKT point, are up to 1.2e-5 apart in u, and the
// loops, 2e-6 apart in x after it, draw together again.
TEST(Stagewise, UnderAnActuatorAttackTheClosedLoopIsIpopts) {
  RunConfig c = steady_with_attack();
  c.controller.solver.tol = 1e-9;
  const auto a = run(c, SolverConfig::Method::ipopt, 150);
  const auto b = run(c, SolverConfig::Method::stagewise, 150);
  for (std::size_t k = 0; k < a.size(); ++k) {
    ASSERT_TRUE(a[k].solver_ok) << k;
    ASSERT_EQ(b[k].solver_status, 0) << "step " << k << ": solved";
    ASSERT_NEAR(a[k].u[0], b[k].u[0], 5e-5) << "step " << k;
    ASSERT_NEAR(a[k].x[0], b[k].x[0], 5e-5) << "step " << k;
    if (k >= 100) {
      EXPECT_NEAR(a[k].u[0], b[k].u[0], 1e-6) << "step " << k;
    }
  }
}

// The paper's run from empty tanks, the sensor of tank 1 ramped down from 50 s, without noise:
// the same alarm and overflow as Ipopt's to the sample. (A few of the stage-wise method's
// solves in the transients still end unconverged, where Ipopt's restoration phase has no
// counterpart yet; the bound is what it reaches today.)
TEST(Stagewise, ThePapersRunAlarmsAndOverflowsWhenIpoptsDoes) {
  RunConfig c = tanks_config();
  c.attacks.push_back(attack(Channel::sensor, 0, 50.0, Ramp{-0.02, -0.3}));
  auto first = [](const std::vector<Sample>& run, auto pred) {
    for (const Sample& s : run)
      if (pred(s)) return s.t;
    return -1.0;
  };
  const auto a = run(c, SolverConfig::Method::ipopt, 700);
  const auto b = run(c, SolverConfig::Method::stagewise, 700);
  auto alarm = [](const Sample& s) { return s.alarm; };
  auto overflow = [](const Sample& s) { return s.x[0] > 1.0 || s.x[1] > 1.0; };
  ASSERT_GT(first(a, alarm), 50.0);
  EXPECT_NEAR(first(a, alarm), first(b, alarm), 0.1 + 1e-9);
  ASSERT_GT(first(a, overflow), 50.0);
  EXPECT_NEAR(first(a, overflow), first(b, overflow), 0.1 + 1e-9);
  const auto unsolved =
      std::count_if(b.begin(), b.end(), [](const Sample& s) { return s.solver_status != 0; });
  EXPECT_EQ(unsolved, 0) << "of 700: every solve converges, as Ipopt's do";
}

TEST(Stagewise, TheSameRunGivesTheSameBytes) {
  const RunConfig c = steady_with_attack();
  const auto a = run(c, SolverConfig::Method::stagewise, 80);
  const auto b = run(c, SolverConfig::Method::stagewise, 80);
  for (std::size_t k = 0; k < a.size(); ++k) {
    ASSERT_EQ(a[k].u[0], b[k].u[0]) << k;
    ASSERT_EQ(a[k].iterations, b[k].iterations) << k;
  }
}

TEST(Stagewise, AnIterationBudgetBoundsTheWorkOfEveryStep) {
  RunConfig c = steady_with_attack();
  c.controller.solver.max_iter = 2;
  for (const Sample& s : run(c, SolverConfig::Method::stagewise, 120)) {
    ASSERT_TRUE(s.solver_ok) << "the budget's point is the answer";
    ASSERT_LE(s.iterations, 2);
  }
}

}  // namespace
}  // namespace tubeguard::engine
