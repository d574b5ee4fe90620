// What keeps a hostile configuration from escaping the engine: settings Ipopt refuses stop the
// controller's construction, an interrupt stops a solve within one iteration, and a step whose
// numbers overflow throws instead of handing out inf or NaN.
#include <gtest/gtest.h>

#include <atomic>
#include <memory>
#include <stdexcept>
#include <string>

#include "engine/controller.hpp"
#include "engine/session.hpp"
#include "tests/engine/fixtures.hpp"

namespace tubeguard::engine {
namespace {

using testing::attack;
using testing::ForwardingPlant;
using testing::tanks_config;

std::string ConstructionError(ControllerConfig c) {
  const auto plant = make_plant(tanks_config().plant);
  try {
    Nmpc nmpc(*plant, std::move(c));
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "";
}

// The coupled tanks, counting the Hessian evaluations (one per Ipopt iteration; the controller
// evaluates none of its own) and raising a flag at the first.
class CountingPlant final : public ForwardingPlant {
 public:
  CountingPlant(std::unique_ptr<Plant> inner, std::atomic<bool>* raise_at_first_hessian)
      : ForwardingPlant(std::move(inner)), flag_(raise_at_first_hessian) {}
  void hessian(const double* x, const double* u, const double* l, double* h) const override {
    if (hessians_ == 0 && flag_) *flag_ = true;
    ++hessians_;
    ForwardingPlant::hessian(x, u, l, h);
  }

  // Stage Hessians per Ipopt iteration: one per stage of the horizon.
  mutable int hessians_ = 0;

 private:
  std::atomic<bool>* flag_;
};

// ---------------------------------------------------------------------------------------------
// Ipopt settings.

TEST(NmpcOptions, DefaultSettingsAreAllAccepted) {
  EXPECT_EQ(ConstructionError(tanks_config().controller), "");
}

TEST(NmpcOptions, ValueIpoptRefusesMakesTheConstructorThrowNamingTheOption) {
  ControllerConfig c = tanks_config().controller;
  c.solver.tol = -1.0;
  EXPECT_EQ(ConstructionError(c), "Ipopt refused the value of option tol");
  c = tanks_config().controller;
  c.solver.max_cpu_time = 0.0;
  EXPECT_EQ(ConstructionError(c), "Ipopt refused the value of option max_cpu_time");
  c = tanks_config().controller;
  c.solver.mu_init = 0.0;
  EXPECT_EQ(ConstructionError(c), "Ipopt refused the value of option mu_init");
  c = tanks_config().controller;
  c.solver.max_iter = -1;
  EXPECT_EQ(ConstructionError(c), "Ipopt refused the value of option max_iter");
}

// ---------------------------------------------------------------------------------------------
// Interrupt.

TEST(NmpcInterrupt, RaisedFlagStopsTheSolveBeforeItsFirstIteration) {
  std::atomic<bool> stop{true};
  CountingPlant plant(make_plant(tanks_config().plant), nullptr);
  Nmpc nmpc(plant, tanks_config().controller);
  nmpc.set_interrupt(&stop);
  const double x0[2] = {0.0, 0.0};
  EXPECT_THROW(nmpc.solve(x0, nullptr), Interrupted);
  EXPECT_EQ(plant.hessians_, 0) << "expected Ipopt to stop before its first iteration";
}

TEST(NmpcInterrupt, FlagRaisedDuringASolveStopsItWithinOneIteration) {
  const int N = tanks_config().controller.horizon;
  const double x0[2] = {0.0, 0.0};
  {
    // Without the flag, the same cold solve runs for several iterations.
    CountingPlant plant(make_plant(tanks_config().plant), nullptr);
    Nmpc nmpc(plant, tanks_config().controller);
    const SolveStats stats = nmpc.solve(x0, nullptr);
    ASSERT_TRUE(stats.ok);
    ASSERT_GT(stats.iterations, 3);
    ASSERT_GT(plant.hessians_, 3 * N);
  }
  std::atomic<bool> stop{false};
  CountingPlant plant(make_plant(tanks_config().plant), &stop);  // raised in iteration 0
  Nmpc nmpc(plant, tanks_config().controller);
  nmpc.set_interrupt(&stop);
  EXPECT_THROW(nmpc.solve(x0, nullptr), Interrupted);
  EXPECT_EQ(plant.hessians_, N) << "expected one iteration's Hessian (N stages), no more";
}

TEST(SessionInterrupt, RaisedFlagThrowsInterruptedAndLeavesNoStep) {
  std::atomic<bool> stop{true};
  Session s(tanks_config());
  s.set_interrupt(&stop);
  EXPECT_THROW(s.step(), Interrupted);
  EXPECT_EQ(s.k(), 0) << "expected the interrupted step not to count";
}

TEST(SessionInterrupt, FreshSessionWithTheFlagClearedStepsLikeOneWithout) {
  std::atomic<bool> stop{true};
  {
    Session s(tanks_config(0.002, 3));
    s.set_interrupt(&stop);
    EXPECT_THROW(s.step(), Interrupted);
  }
  stop = false;
  Session with(tanks_config(0.002, 3)), without(tanks_config(0.002, 3));
  with.set_interrupt(&stop);
  for (int k = 0; k < 5; ++k) {
    const Sample a = with.step();
    const Sample b = without.step();
    EXPECT_EQ(a.u[0], b.u[0]) << "k=" << k;
    EXPECT_EQ(a.iterations, b.iterations) << "k=" << k;
    EXPECT_TRUE(a.solver_ok) << "k=" << k;
  }
  EXPECT_EQ(with.k(), 5);
}

// ---------------------------------------------------------------------------------------------
// Non-finite steps.

TEST(SessionNonFinite, MeasurementThatOverflowsThrowsNamingItAndLeavesNoStep) {
  RunConfig c = tanks_config();
  c.attacks.push_back(attack(Channel::sensor, 0, 0.2, Bias{1e308}));
  c.attacks.push_back(attack(Channel::sensor, 0, 0.2, Bias{1e308}));  // together: inf
  Session s(c);
  s.step();
  s.step();
  try {
    s.step();
    ADD_FAILURE() << "expected NonFinite at k=2";
  } catch (const NonFinite& e) {
    EXPECT_STREQ(e.what(), "the measurement y became non-finite at step 2 (t = 0.2 s)");
  }
  EXPECT_EQ(s.k(), 2);
}

TEST(SessionNonFinite, NoiseOfAHugeDeviationThrowsRatherThanReportingInf) {
  // The value that once put inf into the samples CSV.
  RunConfig c = tanks_config(1e308, 7);
  Session s(c);
  int steps = 0;
  EXPECT_THROW(
      {
        for (; steps < 10; ++steps) s.step();
      },
      NonFinite);
  EXPECT_LT(steps, 10);
}

TEST(SessionNonFinite, TrueStateThatOverflowsThrowsNamingIt) {
  RunConfig c = tanks_config();
  c.plant.x0 = testing::vec({1.7e308, 0.0});
  c.plant.params = {1e308, 0.1544};  // a full pump adds 1e307 to tank 1: beyond DBL_MAX
  c.attacks.push_back(attack(Channel::actuator, 0, 0.0, Bias{1.0}));
  Session s(c);
  try {
    s.step();
    ADD_FAILURE() << "expected NonFinite at k=0";
  } catch (const NonFinite& e) {
    EXPECT_STREQ(e.what(), "the true state x became non-finite at step 0 (t = 0 s)");
  }
}

TEST(SessionNonFinite, ResidualThatOverflowsThrowsNamingIt) {
  // Each component finite, the distance between them not.
  RunConfig c = tanks_config();
  c.attacks.push_back(attack(Channel::sensor, 0, 0.1, Bias{1.5e308}));
  c.attacks.push_back(attack(Channel::sensor, 1, 0.1, Bias{1.5e308}));
  Session s(c);
  s.step();
  try {
    s.step();
    ADD_FAILURE() << "expected NonFinite at k=1";
  } catch (const NonFinite& e) {
    EXPECT_STREQ(e.what(), "the residual became non-finite at step 1 (t = 0.1 s)");
  }
}

TEST(NmpcStatus, TimedOutIsTheMaxCpuTimeStatusOnly) {
  // Ipopt's Maximum_CpuTime_Exceeded is -4; Maximum_Iterations_Exceeded -1.
  EXPECT_TRUE(Nmpc::timed_out(-4));
  EXPECT_STREQ(Nmpc::status_name(-4), "max_cpu_time");
  EXPECT_FALSE(Nmpc::timed_out(-1));
  EXPECT_FALSE(Nmpc::timed_out(0));
}

}  // namespace
}  // namespace tubeguard::engine
