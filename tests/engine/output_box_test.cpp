// The soft output bounds as one constraint family: its sizes, bounds, values, Jacobian and slack
// start agree with each other; hard bounds are the outputs' own and add nothing to the NLP.
#include "engine/output_box.hpp"

#include <gtest/gtest.h>

#include <optional>
#include <vector>

namespace tubeguard::engine {
namespace {

const std::vector<Interval> kBounds{{0.0, 1.0}, {0.2, 0.8}};

OutputBox box(bool soft) { return OutputBox(kBounds, soft ? std::optional(1e4) : std::nullopt); }

struct Entry {
  int row, var;
  double value;
  bool operator==(const Entry&) const = default;
};
std::vector<Entry> entries(const OutputBox& b) {
  std::vector<Entry> e;
  b.jacobian([&](int row, int var, double v) { e.push_back({row, var, v}); });
  return e;
}

TEST(OutputBox, SoftBoundsAreOneRowAndTwoSlacksPerOutput) {
  const OutputBox soft = box(true);
  EXPECT_EQ(soft.rows(), 2);
  EXPECT_EQ(soft.slacks(), 4);
  EXPECT_EQ(soft.nnz_jac(), 6);
  // Row i: y_i + s_lo,i - s_hi,i, the slacks after the ny outputs.
  EXPECT_EQ(entries(soft),
            (std::vector<Entry>{
                {0, 0, 1.0}, {0, 2, 1.0}, {0, 3, -1.0}, {1, 1, 1.0}, {1, 4, 1.0}, {1, 5, -1.0}}));
  double lo[2], hi[2];
  soft.bounds(lo, hi);
  EXPECT_EQ(lo[0], 0.0);
  EXPECT_EQ(hi[0], 1.0);
  EXPECT_EQ(lo[1], 0.2);
  EXPECT_EQ(hi[1], 0.8);
  EXPECT_EQ(soft.variable_bounds(1).lo, -OutputBox::kInf);
  EXPECT_EQ(soft.variable_bounds(1).hi, OutputBox::kInf);
}

TEST(OutputBox, HardBoundsAreTheOutputsOwnAndAddNoRows) {
  const OutputBox hard = box(false);
  EXPECT_EQ(hard.rows(), 0);
  EXPECT_EQ(hard.slacks(), 0);
  EXPECT_EQ(hard.nnz_jac(), 0);
  EXPECT_TRUE(entries(hard).empty());
  EXPECT_EQ(hard.variable_bounds(1).lo, 0.2);
  EXPECT_EQ(hard.variable_bounds(1).hi, 0.8);
  EXPECT_FALSE(hard.same_shape(box(true)));
  EXPECT_TRUE(hard.same_shape(box(false)));
}

// The starting slacks are the smallest that make each row feasible: zero inside the box, the
// overshoot outside it.
TEST(OutputBox, SlackStartIsTheSmallestFeasible) {
  const OutputBox soft = box(true);
  const double y[] = {1.25, 0.1};
  double s[4], g[2], lo[2], hi[2];
  soft.slack_start(y, s);
  EXPECT_EQ(s[0], 0.0);
  EXPECT_EQ(s[1], 0.25);
  EXPECT_DOUBLE_EQ(s[2], 0.1);
  EXPECT_EQ(s[3], 0.0);
  soft.values(y, s, g);
  soft.bounds(lo, hi);
  for (int i = 0; i < 2; ++i) {
    EXPECT_GE(g[i], lo[i]) << "row " << i;
    EXPECT_LE(g[i], hi[i]) << "row " << i;
  }
  EXPECT_EQ(g[0], 1.0);
}

}  // namespace
}  // namespace tubeguard::engine
