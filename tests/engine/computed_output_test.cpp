// Outputs computed from the states (y = h(x), not one state): the controller lifts each into a
// variable of its own per stage, tied to h by an equality row. A computed copy of a state runs
// the loop as the state does (to the solver's tolerance); a flow sensor holds the level its
// setpoint means, u_ss included; the filter corrects through h's Jacobian; a checkpoint carries
// the lifted variables and a restored session steps on bit for bit.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <vector>

#include "engine/controller.hpp"
#include "engine/model.hpp"
#include "engine/plant.hpp"
#include "engine/session.hpp"
#include "tests/engine/fixtures.hpp"

namespace tubeguard::engine {
namespace {

using testing::tanks_config;
using testing::vec;

constexpr double kAlpha2 = 0.1544;

RunConfig computing(const char* y1, const char* y2, double sensor_std = 0.0) {
  RunConfig c = tanks_config(sensor_std);
  ModelSpec s = spec(*c.plant.compiled);
  s.outputs[0].expr = y1;
  s.outputs[1].expr = y2;
  c.plant.compiled = compile_model(s);
  return c;
}

// The flow out of tank 2 instead of its level: setpoint and bounds in flow.
RunConfig flow_sensor(double sensor_std = 0.0) {
  RunConfig c = computing("h1", "alpha2 * sqrt(h2)", sensor_std);
  c.controller.setpoint[1] = kAlpha2 * std::sqrt(0.8);
  c.controller.y_bounds[1] = {0.0, kAlpha2};  // the flow of a full tank
  return c;
}

TEST(ComputedOutputs, ThePlantSaysWhichOutputsAreComputedAndEvaluatesThem) {
  const RunConfig c = flow_sensor();
  const auto plant = make_plant(c.plant);
  EXPECT_EQ(plant->computed_outputs(), 1);
  EXPECT_EQ(plant->measured(0), 0);
  EXPECT_EQ(plant->measured(1), -1);
  const double x[] = {0.3, 0.64};
  double y[2], yt[2];
  plant->output(x, y);
  plant->true_output(x, yt);
  EXPECT_EQ(y[0], 0.3);
  EXPECT_NEAR(y[1], kAlpha2 * 0.8, 1e-9);       // the smooth root, sqrt(h + 1e-9)
  EXPECT_EQ(yt[1], kAlpha2 * std::sqrt(0.64));  // the sensor's: exact
  double w[1], jac[2], h[4];
  plant->output_values(x, w, jac);
  EXPECT_EQ(jac[0], 0.0);
  EXPECT_NEAR(jac[1], kAlpha2 * 0.5 / 0.8, 1e-8);
  const double lambda[] = {2.0};
  plant->output_hessian(x, lambda, h);
  EXPECT_EQ(h[0], 0.0);
  EXPECT_NEAR(h[3], -2.0 * kAlpha2 * 0.25 / (0.8 * 0.8 * 0.8), 1e-7);
}

// The same NLP, lifted: solved tightly, the plans agree to the tolerance. (Closed loops do not
// compare step by step: with the tube active the optimum moves by 1e-3 in u for a change of the
// state of 1e-6, so two solves within tolerance part after a few steps, as any two solvers'
// would.)
TEST(ComputedOutputs, ACopyOfAStateGivesTheStatesPlan) {
  RunConfig a = tanks_config(), b = computing("1 * h1", "1 * h2");
  for (RunConfig* c : {&a, &b}) c->controller.solver.tol = 1e-10;
  const auto pa = make_plant(a.plant), pb = make_plant(b.plant);
  Nmpc na(*pa, a.controller), nb(*pb, b.controller);
  const double x0[] = {0.5, 0.4};
  std::vector<double> refs;
  for (int j = 1; j < a.controller.horizon; ++j) refs.insert(refs.end(), {0.55, 0.42});
  ASSERT_TRUE(na.solve(x0, refs.data()).ok);
  ASSERT_TRUE(nb.solve(x0, refs.data()).ok);
  for (int j = 0; j < a.controller.horizon; ++j) EXPECT_NEAR(na.u(j)[0], nb.u(j)[0], 1e-7) << j;
  for (int j = 1; j <= a.controller.horizon; ++j)
    for (int i = 0; i < 2; ++i) EXPECT_NEAR(na.x(j)[i], nb.x(j)[i], 1e-7) << j;
}

TEST(ComputedOutputs, ACopyOfAStateSettlesAsTheStateDoes) {
  Session plain(tanks_config(0.002));
  Session copy(computing("1 * h1", "1 * h2", 0.002));
  int alarms_a = 0, alarms_b = 0;
  Sample a, b;
  for (int k = 0; k < 400; ++k) {
    a = plain.step();
    b = copy.step();
    alarms_a += a.alarm ? 1 : 0;
    alarms_b += b.alarm ? 1 : 0;
  }
  EXPECT_EQ(alarms_a, 0);
  EXPECT_EQ(alarms_b, 0);
  EXPECT_NEAR(a.x[1], 0.787, 0.005);  // 40 s in, still rising to 0.8
  EXPECT_NEAR(b.x[1], a.x[1], 1e-3);
}

TEST(ComputedOutputs, AFlowSensorHoldsTheLevelItsSetpointMeans) {
  const RunConfig c = flow_sensor();
  const auto plant = make_plant(c.plant);
  double u_ss = 0.0;
  plant->steady_input(c.controller.setpoint.data(), &u_ss);
  // At equilibrium the pump's flow is tank 2's outflow: alpha1 u = alpha2 sqrt(0.8).
  EXPECT_NEAR(u_ss, kAlpha2 * std::sqrt(0.8) / 1.75, 1e-12);
  Session s(c);
  Sample last;
  for (int k = 0; k < 600; ++k) last = s.step();
  EXPECT_NEAR(last.x[1], 0.8, 0.01);
  EXPECT_NEAR(last.y[1], c.controller.setpoint[1], 1e-3);
  EXPECT_EQ(last.y[1], kAlpha2 * std::sqrt(last.x[1]));  // no noise: the exact sensor
}

TEST(ComputedOutputs, TheFilterCorrectsThroughTheOutputsJacobian) {
  RunConfig c = flow_sensor(0.002);
  c.controller.estimator.type = EstimatorConfig::Type::ekf;
  c.controller.estimator.process_std = vec({1e-3, 1e-3});
  c.controller.estimator.sensor_std = vec({0.002, 0.002});
  c.plant.x0 = vec({0.0, 0.3});  // the filter starts from h2 = 0: only the flow tells it
  Session s(c);
  double error = 0.0;
  for (int k = 0; k < 300; ++k) {
    const Sample& a = s.step();
    if (k >= 200) error = std::max(error, std::abs(s.controller().x(0)[1] - a.x[1]));
  }
  EXPECT_LT(error, 0.05);
}

bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

TEST(ComputedOutputs, ACheckpointRestoresTheLiftedPlanBitForBit) {
  const RunConfig c = flow_sensor(0.002);
  Session whole(c);
  for (int k = 0; k < 30; ++k) whole.step();
  const std::vector<unsigned char> bytes = whole.save();
  std::vector<double> history;
  whole.history_rows(0, history);
  std::vector<Sample> reference;
  for (int k = 0; k < 30; ++k) reference.push_back(whole.step());
  Session restored(c);
  restored.restore(bytes, history);
  for (std::size_t i = 0; i < reference.size(); ++i) {
    const Sample& r = restored.step();
    for (int j = 0; j < 2; ++j) ASSERT_TRUE(same_bits(reference[i].x[j], r.x[j])) << i;
    ASSERT_TRUE(same_bits(reference[i].u[0], r.u[0])) << i;
  }
}

}  // namespace
}  // namespace tubeguard::engine
