// check_model on the built-in model documents and the hand-written plants they replaced, on a
// model with a computed output, on plants made wrong on purpose, and on a linear plant whose ranks
// and eigenvalues are known by construction.
#include "engine/model_check.hpp"

#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <stdexcept>
#include <vector>

#include "engine/model.hpp"
#include "engine/plant.hpp"
#include "tests/engine/fixtures.hpp"
#include "tests/engine/models.hpp"
#include "tests/engine/reference_plants.hpp"

namespace tubeguard::engine {
namespace {

using testing::find_plant;
using testing::ForwardingPlant;
using testing::PlantDescriptor;
using testing::PlantParam;

std::vector<double> defaults(const PlantDescriptor* d) {
  std::vector<double> params;
  for (const PlantParam& p : d->params) params.push_back(p.default_value);
  return params;
}

// The built-in model document's plant.
std::unique_ptr<Plant> make(const char* name) {
  const PlantDescriptor* d = find_plant(name);
  return d->make(defaults(d), d->dt);
}

// The hand-written plant it replaced.
std::unique_ptr<Plant> reference(const char* name) {
  const PlantDescriptor* d = find_plant(name);
  return testing::reference_plant(name, defaults(d), d->dt);
}

// What a model document gives: x0, levels never below 0, levels up to the brim, the pumps' range.
struct DocumentSetup {
  const PlantDescriptor* d;
  std::vector<Interval> clamp, box;
  explicit DocumentSetup(const char* name)
      : d(find_plant(name)),
        clamp(static_cast<std::size_t>(d->nx),
              Interval{0.0, std::numeric_limits<double>::infinity()}),
        box(static_cast<std::size_t>(d->nx), Interval{0.0, 1.0}) {}
  ModelCheckSetup operator()() const {
    ModelCheckSetup s;
    s.x0 = d->x0;
    s.clamp = clamp;
    s.x_box = box;
    s.u_box = d->u_bounds;
    s.tracked_output = d->tracked_output;
    return s;
  }
};

ModelReport check(const Plant& plant, const char* name, std::vector<double> setpoint = {}) {
  const DocumentSetup setup(name);
  if (setpoint.empty()) setpoint = setup.d->setpoint;
  return check_model(plant, setpoint.data(), plant.ny(), setup());
}

class CompiledPlants : public ::testing::TestWithParam<const char*> {};

// The document's tapes and the hand-written plant alike.
TEST_P(CompiledPlants, DerivativesAreThoseOfTheirFunctions) {
  for (const auto& plant : {make(GetParam()), reference(GetParam())}) {
    const ModelReport r = check(*plant, GetParam());
    const DerivativeCheck& d = r.derivatives;
    ASSERT_EQ(d.points.size(), 6u);  // the equilibrium, x0 and 4 samples
    const std::size_t nz = static_cast<std::size_t>(r.dims.nx + r.dims.nu);
    EXPECT_EQ(static_cast<std::size_t>(d.first.compared + d.first.kinks),
              6 * static_cast<std::size_t>(r.dims.nx) * nz);
    EXPECT_EQ(static_cast<std::size_t>(d.second.compared + d.second.kinks), 6 * nz * nz);
    EXPECT_LT(d.first.worst.error, 1e-9) << "at point " << d.first.worst.point << " ("
                                         << d.first.worst.row << ", " << d.first.worst.col << ")";
    EXPECT_LT(d.second.worst.error, 1e-7)
        << "at point " << d.second.worst.point << " (" << d.second.worst.row << ", "
        << d.second.worst.col << ")";
  }
}

// x0 is the empty plant, where the model's root bends at max(h, 0): those entries are counted,
// not compared, and nowhere else is there a kink.
TEST_P(CompiledPlants, TheEmptyPlantIsAKinkAndTheOnlyOne) {
  const auto plant = make(GetParam());
  const ModelReport r = check(*plant, GetParam());
  for (const DerivativeOrder* o : {&r.derivatives.first, &r.derivatives.second}) {
    EXPECT_GT(o->kinks, 0);
    EXPECT_EQ(o->first_kink.point, 1);  // x0
    EXPECT_EQ(r.derivatives.points[1].kind, CheckPoint::Kind::x0);
  }
  const DocumentSetup setup(GetParam());  // owns what the spans of s point to
  ModelCheckSetup s = setup();
  const std::vector<double> inside(static_cast<std::size_t>(r.dims.nx), 0.3);
  s.x0 = inside;
  const ModelReport away = check_model(*plant, r.setpoint.data(), r.dims.ny, s);
  EXPECT_EQ(away.derivatives.first.kinks, 0);
  EXPECT_EQ(away.derivatives.second.kinks, 0);
}

TEST_P(CompiledPlants, EquilibriumIsStableAndTheLinearisationIsThere) {
  const auto plant = make(GetParam());
  const ModelReport r = check(*plant, GetParam());
  ASSERT_TRUE(r.equilibrium.converged) << r.equilibrium.residual;
  for (const int i : r.held) EXPECT_EQ(r.equilibrium.x[plant->measured(i)], r.setpoint[i]);
  EXPECT_EQ(r.held.size(), static_cast<std::size_t>(std::min(r.dims.ny, r.dims.nu)));
  ASSERT_EQ(r.eigenvalues.size(), static_cast<std::size_t>(r.dims.nx));
  for (const Eigenvalue& l : r.eigenvalues) {
    EXPECT_LT(l.modulus, 1.0);
    EXPECT_GT(l.modulus, 0.9);  // slow tanks, sampled fast
  }
  EXPECT_TRUE(r.stable);
  EXPECT_EQ(r.spectral_radius, r.eigenvalues.front().modulus);
  // The model's steady input is the true plant's but for the smoothing of the root (1e-9).
  for (int j = 0; j < r.dims.nu; ++j) EXPECT_NEAR(r.equilibrium.u[j], r.steady_input[j], 1e-8);
}

INSTANTIATE_TEST_SUITE_P(Plants, CompiledPlants,
                         ::testing::Values("coupled_tanks", "quadruple_tank", "quadruple_tank_nmp"),
                         [](const auto& info) { return std::string(info.param); });

TEST(ModelCheck, CoupledTanksAreControllableAndObservableFromTheirOutputs) {
  const auto plant = make("coupled_tanks");
  const ModelReport r = check(*plant, "coupled_tanks");
  EXPECT_EQ(r.controllability_rank, 2);
  EXPECT_EQ(r.observability_rank, 2);
  EXPECT_TRUE(r.controllable());
  EXPECT_TRUE(r.observable());
}

// Two inputs, two of four levels measured: every level can be steered and inferred.
TEST(ModelCheck, QuadrupleTankRanksAreFour) {
  for (const char* name : {"quadruple_tank", "quadruple_tank_nmp"}) {
    const auto plant = make(name);
    const ModelReport r = check(*plant, name);
    EXPECT_EQ(r.controllability_rank, 4) << name;
    EXPECT_EQ(r.observability_rank, 4) << name;
    EXPECT_EQ(r.C.rows(), 2);
    EXPECT_EQ(r.C.cols(), 4);
  }
}

class WrongJacobian final : public ForwardingPlant {
 public:
  using ForwardingPlant::ForwardingPlant;
  void jacobian(const double* x, const double* u, double* fx, double* fu) const override {
    ForwardingPlant::jacobian(x, u, fx, fu);
    fx[1] *= 1.01;  // d f_2 / d h_1, 1% off
  }
};

class WrongHessian final : public ForwardingPlant {
 public:
  using ForwardingPlant::ForwardingPlant;
  void hessian(const double* x, const double* u, const double* l, double* h) const override {
    ForwardingPlant::hessian(x, u, l, h);
    h[4] += 0.5;  // d2 / d h2^2
  }
};

TEST(ModelCheck, AWrongJacobianShowsAsALargeFirstOrderErrorWhereItIs) {
  const WrongJacobian plant(make("coupled_tanks"));
  const ModelReport r = check(plant, "coupled_tanks");
  EXPECT_GT(r.derivatives.first.worst.error, 1e-5);
  EXPECT_EQ(r.derivatives.first.worst.row, 1);
  EXPECT_EQ(r.derivatives.first.worst.col, 0);
  // The Hessian is checked against differences of the (wrong) Jacobian: it shows there too.
  EXPECT_GT(r.derivatives.second.worst.error, 1e-5);
}

TEST(ModelCheck, AWrongHessianShowsAsALargeSecondOrderErrorOnly) {
  const WrongHessian plant(make("coupled_tanks"));
  const ModelReport r = check(plant, "coupled_tanks");
  EXPECT_LT(r.derivatives.first.worst.error, 1e-9);
  EXPECT_GT(r.derivatives.second.worst.error, 0.1);
  EXPECT_EQ(r.derivatives.second.worst.row, 1);
  EXPECT_EQ(r.derivatives.second.worst.col, 1);
}

// The coupled tanks with a flow sensor on tank 2: y2 = alpha2 sqrt(h2), a computed output.
std::unique_ptr<Plant> flow_sensor() {
  ModelSpec s = testing::coupled_tanks_spec();
  s.outputs[1].name = "flow";
  s.outputs[1].expr = "alpha2 * sqrt(h2)";
  const PlantDescriptor* d = find_plant("coupled_tanks");
  return make_plant(compile_model(s), defaults(d), d->dt);
}

// The flow of tank 2 at a level of 0.8, the coupled tanks' setpoint.
const std::vector<double> kFlowSetpoint{0.8, 0.1544 * std::sqrt(0.8)};

// Off the empty tanks, where nothing is a kink: every entry is compared.
ModelReport check_inside(const Plant& plant, std::vector<double> setpoint) {
  const DocumentSetup setup("coupled_tanks");
  ModelCheckSetup s = setup();
  const std::vector<double> inside(2, 0.3);
  s.x0 = inside;
  return check_model(plant, setpoint.data(), plant.ny(), s);
}

// The output's row joins f's: its Jacobian row and its Hessian are checked as f's are.
TEST(ModelCheck, AComputedOutputsDerivativesAreCheckedToo) {
  const auto plain = make("coupled_tanks"), flow = flow_sensor();
  ASSERT_EQ(flow->computed_outputs(), 1);
  const ModelReport a = check_inside(*plain, find_plant("coupled_tanks")->setpoint),
                    b = check_inside(*flow, kFlowSetpoint);
  ASSERT_EQ(b.derivatives.points.size(), 6u);
  EXPECT_EQ(b.derivatives.outputs, (std::vector<int>{1}));
  EXPECT_TRUE(a.derivatives.outputs.empty());
  for (const ModelReport* r : {&a, &b}) {
    EXPECT_EQ(r->derivatives.first.kinks, 0);
    EXPECT_EQ(r->derivatives.second.kinks, 0);
  }
  // 6 points of 3 variables (h1, h2, u): f's 2 rows, and the output's 1 row beside them.
  EXPECT_EQ(a.derivatives.first.compared, 6 * 2 * 3);
  EXPECT_EQ(b.derivatives.first.compared, a.derivatives.first.compared + 6 * 1 * 3);
  EXPECT_EQ(b.derivatives.second.compared, 6 * 3 * 3);  // the Hessian over z, as before
  EXPECT_EQ(b.derivatives.second.compared, a.derivatives.second.compared);
  const DerivativeWorst &w1 = b.derivatives.first.worst, &w2 = b.derivatives.second.worst;
  EXPECT_LT(w1.error, 1e-9) << "at point " << w1.point << " (" << w1.row << ", " << w1.col << ")";
  EXPECT_LT(w2.error, 1e-7) << "at point " << w2.point << " (" << w2.row << ", " << w2.col << ")";
  // As a document's check runs, from the empty tanks: the output's root bends there too.
  const ModelReport c = check(*flow, "coupled_tanks", kFlowSetpoint);
  EXPECT_EQ(c.derivatives.first.compared + c.derivatives.first.kinks, 6 * 3 * 3);
  EXPECT_LT(c.derivatives.first.worst.error, 1e-9);
  EXPECT_LT(c.derivatives.second.worst.error, 1e-7);
}

class WrongOutputJacobian final : public ForwardingPlant {
 public:
  using ForwardingPlant::ForwardingPlant;
  void output_values(const double* x, double* w, double* jac) const override {
    ForwardingPlant::output_values(x, w, jac);
    if (jac) jac[1] *= 1.1;  // d flow / d h2, 10% off
  }
};

class WrongOutputHessian final : public ForwardingPlant {
 public:
  using ForwardingPlant::ForwardingPlant;
  void output_hessian(const double* x, const double* l, double* h) const override {
    ForwardingPlant::output_hessian(x, l, h);
    h[3] += 0.5;  // d2 / d h2^2
  }
};

TEST(ModelCheck, AWrongOutputJacobianShowsAtTheOutputsRow) {
  const WrongOutputJacobian plant(flow_sensor());
  const ModelReport r = check_inside(plant, kFlowSetpoint);
  const DerivativeWorst& w = r.derivatives.first.worst;
  EXPECT_GT(w.error, 1e-3);
  EXPECT_EQ(w.row, 2);  // nx + 0: the first computed output, output 1
  EXPECT_EQ(w.col, 1);  // h2
  EXPECT_NEAR(w.analytic, 1.1 * w.numeric, 1e-6);
  EXPECT_EQ(r.derivatives.outputs[static_cast<std::size_t>(w.row - r.dims.nx)], 1);
  EXPECT_GT(r.derivatives.second.worst.error, 1e-5);  // against differences of the wrong row
}

TEST(ModelCheck, AWrongOutputHessianShowsAsASecondOrderErrorOnly) {
  const WrongOutputHessian plant(flow_sensor());
  const ModelReport r = check_inside(plant, kFlowSetpoint);
  EXPECT_LT(r.derivatives.first.worst.error, 1e-9);
  EXPECT_GT(r.derivatives.second.worst.error, 0.1);
  EXPECT_EQ(r.derivatives.second.worst.row, 1);
  EXPECT_EQ(r.derivatives.second.worst.col, 1);
}

// x+ = A x + B u with A = diag(0.5, 1.2, 0.9) and B = e1: only state 1 is steered, state 2 is
// unstable, and y = x1 sees state 1 alone.
class LinearPlant final : public Plant {
 public:
  int nx() const override { return 3; }
  int nu() const override { return 1; }
  int ny() const override { return 1; }
  int measured(int) const override { return 0; }
  void f(const double* x, const double* u, double* xn) const override {
    xn[0] = 0.5 * x[0] + u[0];
    xn[1] = 1.2 * x[1];
    xn[2] = 0.9 * x[2];
  }
  void jacobian(const double*, const double*, double* fx, double* fu) const override {
    for (int i = 0; i < 9; ++i) fx[i] = 0.0;
    fx[0] = 0.5;
    fx[4] = 1.2;
    fx[8] = 0.9;
    fu[0] = 1.0;
    fu[1] = fu[2] = 0.0;
  }
  void hessian(const double*, const double*, const double*, double* h) const override {
    for (int i = 0; i < 16; ++i) h[i] = 0.0;
  }
  void true_step(const double* x, const double* u, double* xn) const override { f(x, u, xn); }
  void steady_input(const double* sp, double* u) const override { u[0] = 0.5 * sp[0]; }
  double safety_limit(int) const override { return 1e300; }
};

TEST(ModelCheck, ALinearPlantHasTheRanksAndEigenvaluesItIsMadeOf) {
  const LinearPlant plant;
  const double sp[] = {0.4};
  const ModelReport r = check_model(plant, sp, 1);
  ASSERT_TRUE(r.equilibrium.converged);
  EXPECT_DOUBLE_EQ(r.equilibrium.u[0], 0.2);
  EXPECT_EQ(r.controllability_rank, 1);
  EXPECT_EQ(r.observability_rank, 1);
  EXPECT_FALSE(r.controllable());
  EXPECT_FALSE(r.observable());
  ASSERT_EQ(r.eigenvalues.size(), 3u);
  EXPECT_DOUBLE_EQ(r.eigenvalues[0].modulus, 1.2);
  EXPECT_DOUBLE_EQ(r.eigenvalues[1].modulus, 0.9);
  EXPECT_DOUBLE_EQ(r.eigenvalues[2].modulus, 0.5);
  EXPECT_FALSE(r.stable);
  EXPECT_LT(r.derivatives.first.worst.error, 1e-9);
  EXPECT_EQ(r.derivatives.first.kinks, 0);
}

// Tank 2 drains only into itself: h1 = h2 at every equilibrium. The report is whole all the same.
// One input holds one output, the tracked one (h2), as u_ss does: h1 is wherever h2 puts it.
TEST(ModelCheck, TheEquilibriumHoldsTheOutputsUssHolds) {
  const auto plant = make("coupled_tanks");
  const ModelReport r = check(*plant, "coupled_tanks", {0.8, 0.5});
  EXPECT_TRUE(r.equilibrium.converged);
  EXPECT_EQ(r.held, (std::vector<int>{1}));
  EXPECT_NEAR(r.equilibrium.x[1], 0.5, 1e-12);
  EXPECT_GT(std::abs(r.equilibrium.x[0] - 0.8), 0.1);
  EXPECT_NEAR(r.equilibrium.u[0], r.steady_input[0], 1e-9);
}

TEST(ModelCheck, ASetpointWithoutEquilibriumIsReportedAndTheRestIsChecked) {
  const auto plant = make("coupled_tanks");
  const ModelReport r = check(*plant, "coupled_tanks", {0.8, -0.5});  // below empty
  EXPECT_FALSE(r.equilibrium.converged);
  EXPECT_EQ(r.eigenvalues.size(), 2u);
  EXPECT_EQ(r.derivatives.points.size(), 6u);
  EXPECT_LT(r.derivatives.first.worst.error, 1e-9);
}

TEST(ModelCheck, TheSameCheckGivesTheSameBits) {
  const auto plant = make("quadruple_tank_nmp");
  const ModelReport a = check(*plant, "quadruple_tank_nmp"),
                    b = check(*plant, "quadruple_tank_nmp");
  ASSERT_EQ(a.derivatives.points.size(), b.derivatives.points.size());
  for (std::size_t k = 0; k < a.derivatives.points.size(); ++k)
    for (Eigen::Index i = 0; i < a.derivatives.points[k].x.size(); ++i)
      EXPECT_EQ(std::bit_cast<std::uint64_t>(a.derivatives.points[k].x[i]),
                std::bit_cast<std::uint64_t>(b.derivatives.points[k].x[i]));
  EXPECT_EQ(std::bit_cast<std::uint64_t>(a.derivatives.first.worst.error),
            std::bit_cast<std::uint64_t>(b.derivatives.first.worst.error));
  EXPECT_EQ(std::bit_cast<std::uint64_t>(a.derivatives.second.worst.error),
            std::bit_cast<std::uint64_t>(b.derivatives.second.worst.error));
  EXPECT_EQ(std::bit_cast<std::uint64_t>(a.eigenvalues[0].modulus),
            std::bit_cast<std::uint64_t>(b.eigenvalues[0].modulus));
}

TEST(ModelCheck, SamplesComeFromTheSeedAndStayInTheBox) {
  const auto plant = make("quadruple_tank");
  DocumentSetup setup("quadruple_tank");
  ModelCheckSetup s = setup();
  s.samples = 20;
  const double sp[] = {0.6, 0.6};
  const ModelReport a = check_model(*plant, sp, 2, s);
  s.seed += 1;
  const ModelReport b = check_model(*plant, sp, 2, s);
  ASSERT_EQ(a.derivatives.points.size(), 22u);
  EXPECT_NE(a.derivatives.points[2].x[0], b.derivatives.points[2].x[0]);
  for (const CheckPoint& p : a.derivatives.points) {
    if (p.kind != CheckPoint::Kind::sample) continue;
    for (Eigen::Index i = 0; i < p.x.size(); ++i) {
      EXPECT_GT(p.x[i], 0.0);
      EXPECT_LT(p.x[i], 1.0);
    }
    for (Eigen::Index j = 0; j < p.u.size(); ++j) {
      EXPECT_GT(p.u[j], 0.0);
      EXPECT_LT(p.u[j], 1.0);
    }
  }
}

TEST(ModelCheck, SizesThatDoNotFitAreRefused) {
  const auto plant = make("quadruple_tank");
  const double sp[] = {0.6, 0.6};
  EXPECT_THROW(check_model(*plant, sp, 1), std::invalid_argument);
  ModelCheckSetup s;
  const std::vector<double> x0{0.0, 0.0};
  s.x0 = x0;
  EXPECT_THROW(check_model(*plant, sp, 2, s), std::invalid_argument);
  s = {};
  const std::vector<Interval> box{{0.0, 1.0}};
  s.u_box = box;
  EXPECT_THROW(check_model(*plant, sp, 2, s), std::invalid_argument);
}

}  // namespace
}  // namespace tubeguard::engine
