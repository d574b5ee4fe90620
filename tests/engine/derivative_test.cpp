// Ipopt's own derivative checker (first and second order) on the NLP the controller assembles,
// for every shape it builds: {l2, linf} tube x {soft, hard} tube x {soft, hard} output bounds, on
// the coupled tanks (every state an output) and on the quadruple tank (two outputs of four
// states, two inputs). A wrong entry of the Jacobian or of the Hessian of any row shows as a
// checker error.
#include <gtest/gtest.h>

#include <memory>
#include <ostream>
#include <string>
#include <vector>

#include "engine/controller.hpp"
#include "engine/session.hpp"
#include "tests/engine/fixtures.hpp"

namespace tubeguard::engine {
namespace {

using testing::ForwardingPlant;
using testing::tanks_config;

constexpr const char* kNoErrors = "No errors detected by derivative checker.";

struct Shape {
  TubeNorm norm;
  bool soft_tube;
  bool soft_bounds;
};

std::string name(const Shape& s) {
  return std::string(s.norm == TubeNorm::l2 ? "l2" : "linf") +
         (s.soft_tube ? "_soft_tube" : "_hard_tube") +
         (s.soft_bounds ? "_soft_bounds" : "_hard_bounds");
}
std::string param_name(const ::testing::TestParamInfo<Shape>& info) { return name(info.param); }
void PrintTo(const Shape& s, std::ostream* os) { *os << name(s); }

ControllerConfig controller(const Shape& s, int nu = 1) {
  ControllerConfig c = tanks_config().controller;
  c.R = Vec::Constant(nu, 0.1);
  c.u_bounds.assign(static_cast<std::size_t>(nu), Interval{0.0, 1.0});
  c.horizon = 5;
  c.tube.norm = s.norm;
  c.tube.radius = 0.05;
  if (!s.soft_tube) c.tube.soft_penalty.reset();  // else the paper's penalties, 1e4
  if (!s.soft_bounds) c.y_bounds_penalty.reset();
  c.solver.max_iter = 0;  // the check runs before the first iteration; no solve is needed
  return c;
}

// A start inside the output bounds and away from empty tanks (where the model's square root
// bends sharply), with references off its rollout in both outputs: every tube row, and each of
// its derivatives, is away from zero, and a soft tube's slacks start positive.
// The quadruple tank's upper tanks start part full, so that their square roots bend too.
std::string check(const Plant& plant, const ControllerConfig& c) {
  Nmpc nmpc(plant, c);
  const double x0[] = {0.5, 0.4, 0.3, 0.2};
  std::vector<double> refs;
  for (int j = 1; j < c.horizon; ++j) refs.insert(refs.end(), {0.58, 0.34 - 0.01 * j});
  return nmpc.check_derivatives(x0, refs.data());
}

class DerivativeCheck : public ::testing::TestWithParam<Shape> {};

TEST_P(DerivativeCheck, FindsNoErrorInTheAssembledNlp) {
  const auto plant = make_plant(tanks_config().plant);
  const std::string report = check(*plant, controller(GetParam()));
  EXPECT_NE(report.find(kNoErrors), std::string::npos) << report;
}

TEST_P(DerivativeCheck, FindsNoErrorInTheQuadrupleTanksNlp) {
  PlantConfig pc;
  pc.model = "quadruple_tank_nmp";
  pc.compiled = testing::builtin(pc.model);
  for (const ModelParam& p : spec(*pc.compiled).params) pc.params.push_back(p.value);
  pc.dt = 0.5;
  const auto plant = make_plant(pc);
  const std::string report = check(*plant, controller(GetParam(), /*nu=*/2));
  EXPECT_NE(report.find(kNoErrors), std::string::npos) << report;
}

// The coupled tanks with computed outputs: one of both states beside a measured one, or both
// outputs computed (the lifted variables, their rows, the cost and tube on them).
std::unique_ptr<Plant> tanks_computing(const char* y1, const char* y2) {
  PlantConfig pc = tanks_config().plant;
  ModelSpec s = spec(*pc.compiled);
  s.outputs[0].expr = y1;
  s.outputs[1].expr = y2;
  pc.compiled = compile_model(s);
  return make_plant(pc);
}

TEST_P(DerivativeCheck, FindsNoErrorWithAComputedOutputBesideAMeasuredOne) {
  const auto plant = tanks_computing("h1", "h2 + 0.5 * h1 * h2");
  ASSERT_EQ(plant->computed_outputs(), 1);
  const std::string report = check(*plant, controller(GetParam()));
  EXPECT_NE(report.find(kNoErrors), std::string::npos) << report;
}

TEST_P(DerivativeCheck, FindsNoErrorWithEveryOutputComputed) {
  // Near the states (as the check's references are), so that the soft tube's slacks and with
  // them the objective stay as small as in the other tests: the checker's forward differences
  // round in proportion to it.
  const auto plant = tanks_computing("h1 + 0.1 * h1^2 - 0.05 * sin(h2)",
                                     "h2 + 0.2 * (sqrt(h2 + 0.1) - sqrt(0.5))");
  ASSERT_EQ(plant->computed_outputs(), 2);
  const std::string report = check(*plant, controller(GetParam()));
  EXPECT_NE(report.find(kNoErrors), std::string::npos) << report;
}

INSTANTIATE_TEST_SUITE_P(
    EveryShape, DerivativeCheck,
    ::testing::Values(Shape{TubeNorm::l2, true, true}, Shape{TubeNorm::l2, true, false},
                      Shape{TubeNorm::l2, false, true}, Shape{TubeNorm::l2, false, false},
                      Shape{TubeNorm::linf, true, true}, Shape{TubeNorm::linf, true, false},
                      Shape{TubeNorm::linf, false, true}, Shape{TubeNorm::linf, false, false}),
    param_name);

// The coupled tanks with one entry of the model's Jacobian off by 10%.
class WrongJacobianPlant final : public ForwardingPlant {
 public:
  using ForwardingPlant::ForwardingPlant;
  void jacobian(const double* x, const double* u, double* fx, double* fu) const override {
    ForwardingPlant::jacobian(x, u, fx, fu);
    fx[1] *= 1.1;
  }
};

TEST(DerivativeCheckSelfTest, ReportsAWrongJacobianEntry) {
  const WrongJacobianPlant plant(make_plant(tanks_config().plant));
  const std::string report = check(plant, controller({TubeNorm::l2, true, true}));
  EXPECT_EQ(report.find(kNoErrors), std::string::npos) << report;
  EXPECT_NE(report.find("Derivative checker detected"), std::string::npos) << report;
  EXPECT_NE(report.find("* jac_g"), std::string::npos) << report;
}

}  // namespace
}  // namespace tubeguard::engine
