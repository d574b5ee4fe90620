// What a model holds (engine::memory_bytes), against the allocator: the service bounds the sum of
// these figures, so they must be what the process really holds, not a guess.
#include <malloc.h>

#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "engine/model.hpp"
#include "engine/plant.hpp"
#include "tests/engine/maximal_model.hpp"

namespace tubeguard::engine {
namespace {

// Bytes the allocator has handed out and not had back (from its heap, and mapped on their own).
std::size_t allocated() {
  const struct mallinfo2 m = mallinfo2();
  return m.uordblks + m.hblkhd;
}

// Within a fifth either way: the allocator's headers and rounding, nothing more.
void expect_near(std::size_t counted, std::size_t measured, const char* what) {
  if (measured == 0) GTEST_SKIP() << "the allocator does not count (a sanitizer's)";
  const double r = static_cast<double>(counted) / static_cast<double>(measured);
  EXPECT_GT(r, 0.8) << what << ": counted " << counted << " bytes, the allocator holds "
                    << measured;
  EXPECT_LT(r, 1.25) << what << ": counted " << counted << " bytes, the allocator holds "
                     << measured;
}

struct Maximal : ::testing::Test {
  static void SetUpTestSuite() { terms = testing::maximal_terms(8, 2); }
  static int terms;
};
int Maximal::terms = 0;

TEST_F(Maximal, BothStepsReachTheTapeBound) {
  const auto m = compile_model(testing::maximal_spec(8, 2, terms));
  const TapeFigures t = tape_figures(*m);
  const std::size_t bound = ModelBounds{}.max_tape;
  EXPECT_LE(t.model_length, bound);
  EXPECT_GT(t.model_length, bound * 95 / 100) << "not a maximal document";
  EXPECT_EQ(t.true_length, t.model_length);
}

TEST_F(Maximal, CompiledBytesAreWhatTheAllocatorHolds) {
  const engine::ModelSpec spec = testing::maximal_spec(8, 2, terms);
  const std::size_t before = allocated();
  auto m = compile_model(spec);
  const std::size_t held = allocated() - before;  // the recording's graph is gone by now
  expect_near(memory_bytes(*m).compiled, held, "the compiled model");
}

TEST_F(Maximal, PlantBytesAreCountedOnThePlantAndAreWhatTheAllocatorHolds) {
  const auto m = compile_model(testing::maximal_spec(8, 2, terms));
  const std::vector<double> params{0.01};
  const std::size_t before = allocated();
  auto plant = make_plant(m, params, 0.1);
  const std::size_t held = allocated() - before;
  const ModelBytes bytes = memory_bytes(*m);
  // The figure admission uses, made before any plant, is the plant's own count exactly.
  EXPECT_EQ(bytes.plant, plant_memory_bytes(*plant));
  expect_near(bytes.plant, held, "a plant");
  // Using it allocates nothing more: the work arrays are sized once.
  std::vector<double> x(8, 0.5), u(2, 0.5), xn(8), fx(64), fu(16), lambda(8, 1.0), h(100);
  const std::size_t used = allocated();
  plant->f(x.data(), u.data(), xn.data());
  plant->jacobian(x.data(), u.data(), fx.data(), fu.data());
  plant->hessian(x.data(), u.data(), lambda.data(), h.data());
  plant->true_step(x.data(), u.data(), xn.data());
  EXPECT_EQ(allocated(), used);
}

// Computed outputs hold tapes of their own (two, each up to the tape bound) and their plant two
// evaluators: counted alike, and held to the allocator.
TEST_F(Maximal, ComputedOutputsAreCountedToo) {
  engine::ModelSpec spec = testing::maximal_spec(8, 2, terms);
  const auto plain = compile_model(spec);
  // Each output the sum of every state's step equation's first term: a long expression.
  std::string sum;
  for (const ModelState& x : spec.states) sum += (sum.empty() ? "" : " + ") + x.name + "^2";
  for (ModelOutput& y : spec.outputs) y.expr = sum + " + " + y.name;
  const std::size_t before = allocated();
  auto m = compile_model(spec);
  const std::size_t held = allocated() - before;
  expect_near(memory_bytes(*m).compiled, held, "the compiled model");
  EXPECT_GT(memory_bytes(*m).compiled, memory_bytes(*plain).compiled);
  EXPECT_GT(memory_bytes(*m).plant, memory_bytes(*plain).plant);
  const std::vector<double> params{0.01};
  auto plant = make_plant(m, params, 0.1);
  ASSERT_EQ(plant->computed_outputs(), static_cast<int>(spec.outputs.size()));
  EXPECT_EQ(memory_bytes(*m).plant, plant_memory_bytes(*plant));
}

}  // namespace
}  // namespace tubeguard::engine
