// What the contract says of the controller's problem where the plant's physics and the
// document's numbers disagree: a steady input outside the input bounds, and predictions below an
// empty tank.
#include <gtest/gtest.h>

#include <memory>

#include "engine/controller.hpp"
#include "engine/session.hpp"
#include "fixtures.hpp"

namespace tubeguard::engine {
namespace {

using testing::tanks_config;
using testing::vec;

// The tank-2 setpoint whose u_ss = alpha2 sqrt(s) / alpha1 is `u_ss` (coupled tanks).
double setpoint_for(double u_ss) {
  const double a = u_ss * 1.75 / 0.1544;
  return a * a;
}

// Tank 1 wanted empty (Q = (1, 0)) against an input pulled towards u_ss by R: the first input
// of the plan from (0.5, 0.5), interior to the bounds [0, 1].
double first_input(double u_ss) {
  RunConfig c = tanks_config();
  const std::unique_ptr<Plant> plant = make_plant(c.plant);
  c.controller.setpoint = vec({0.0, setpoint_for(u_ss)});
  c.controller.Q = vec({1.0, 0.0});
  c.controller.R = vec({10.0});
  Nmpc m(*plant, c.controller);
  const double x0[2] = {0.5, 0.5};
  EXPECT_TRUE(m.solve(x0, nullptr).ok) << "u_ss " << u_ss;
  return m.u(0)[0];
}

// The cost's u_ss is the plant's steady input as it is: clipped to u_bounds, a u_ss of 2 would
// be the u_ss of 1 and give the same plan.
TEST(Controller, TheCostsSteadyInputIsNotClippedToTheInputBounds) {
  const double at_bound = first_input(1.0), beyond = first_input(2.0);
  EXPECT_GT(at_bound, 0.05);
  EXPECT_LT(beyond, 0.95) << "interior, or the bound hides the difference";
  EXPECT_GT(beyond, at_bound + 0.05) << "R pulls harder towards a u_ss of 2 than of 1";
}

// The first solve's starting plan, and the plan that stands in for a failed first solve, hold
// u_ss clipped to the bounds.
TEST(Controller, AFailedFirstSolveHoldsTheSteadyInputClippedToTheBounds) {
  RunConfig c = tanks_config();
  const std::unique_ptr<Plant> plant = make_plant(c.plant);
  c.controller.setpoint = vec({0.0, setpoint_for(2.0)});
  c.controller.solver.max_iter = 1;
  Nmpc m(*plant, c.controller);
  const double x0[2] = {0.5, 0.5};
  ASSERT_FALSE(m.solve(x0, nullptr).ok) << "one iteration must not converge here";
  for (int j = 0; j < m.horizon(); ++j) EXPECT_EQ(m.u(j)[0], 1.0) << "stage " << j;
}

// The predictions follow the model f unclamped: from a nearly empty tank 1 that the input cannot
// refill (u <= 1e-4) in a 10 s step, the predicted level is well below 0, where the true plant
// stops at 0. Only the initial state of a solve is clipped.
TEST(Controller, PredictionsAreNotClampedAtEmpty) {
  RunConfig c = tanks_config();
  c.plant.dt = 10.0;
  const std::unique_ptr<Plant> plant = make_plant(c.plant);
  c.controller.setpoint = vec({0.0, 0.0});
  c.controller.u_bounds = {{0.0, 1e-4}};
  c.controller.y_bounds = {{-1.0, 1.0}, {-1.0, 1.0}};
  Nmpc m(*plant, c.controller);
  const double x0[2] = {0.01, 0.0};
  ASSERT_TRUE(m.solve(x0, nullptr).ok);
  double model[2], truth[2];
  plant->f(x0, m.u(0), model);
  plant->true_step(x0, m.u(0), truth);
  EXPECT_LT(m.x(1)[0], -0.14) << "0.01 - 10 (0.1544 sqrt(0.01) - 1.75 u)";
  EXPECT_NEAR(m.x(1)[0], model[0], 1e-6) << "the model's step";
  EXPECT_EQ(truth[0], 0.0) << "the true plant clamps";
  for (int j = 1; j <= m.horizon(); ++j) EXPECT_LT(m.x(j)[0], 0.0) << "stage " << j;
}

}  // namespace
}  // namespace tubeguard::engine
