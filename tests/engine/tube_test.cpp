// The tube as one constraint family: its sizes, bounds, values, Jacobian, Hessian and slack
// start agree with each other and with the distance the session reports.
#include "engine/tube.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

namespace tubeguard::engine {
namespace {

Tube tube(TubeNorm norm, bool soft, double radius = 0.1, int ny = 2) {
  TubeConfig c;
  c.norm = norm;
  c.radius = radius;
  if (!soft) c.soft_penalty.reset();
  return Tube(c, ny);
}

// Every entry as (row, var, value).
struct Entry {
  int row, var;
  double value;
};
std::vector<Entry> entries(const Tube& t, const double* x, const double* r) {
  std::vector<Entry> e;
  t.jacobian(x, r, [&](int row, int var, double v) { e.push_back({row, var, v}); });
  return e;
}

TEST(Tube, SizesOfEachForm) {
  EXPECT_EQ(tube(TubeNorm::l2, true).rows(), 1);
  EXPECT_EQ(tube(TubeNorm::l2, true).slacks(), 1);
  EXPECT_EQ(tube(TubeNorm::l2, true).nnz_jac(), 3);
  EXPECT_EQ(tube(TubeNorm::l2, false).slacks(), 0);
  EXPECT_EQ(tube(TubeNorm::l2, false).nnz_jac(), 2);
  EXPECT_EQ(tube(TubeNorm::linf, true).rows(), 2);
  EXPECT_EQ(tube(TubeNorm::linf, true).slacks(), 4);
  EXPECT_EQ(tube(TubeNorm::linf, true).nnz_jac(), 6);
  EXPECT_EQ(tube(TubeNorm::linf, false).slacks(), 0);
  EXPECT_EQ(tube(TubeNorm::linf, false).nnz_jac(), 2);
  for (TubeNorm n : {TubeNorm::l2, TubeNorm::linf})
    for (bool soft : {true, false}) {
      const double x[] = {0.3, 0.4}, r[] = {0.5, 0.5};
      EXPECT_EQ(static_cast<int>(entries(tube(n, soft), x, r).size()), tube(n, soft).nnz_jac());
      EXPECT_EQ(static_cast<int>(entries(tube(n, soft), nullptr, r).size()),
                tube(n, soft).nnz_jac());
    }
}

TEST(Tube, DistanceInEachNorm) {
  const double y[] = {0.3, 0.9}, r[] = {0.0, 0.5};
  EXPECT_DOUBLE_EQ(tube(TubeNorm::l2, true).distance(y, r), 0.5);
  EXPECT_DOUBLE_EQ(tube(TubeNorm::linf, true).distance(y, r), 0.4);
}

TEST(Tube, BoundsAreTheRadiusAroundTheReference) {
  const double r[] = {0.5, 0.2};
  double lo[2], hi[2];
  tube(TubeNorm::l2, true).bounds(r, lo, hi);
  EXPECT_LE(lo[0], -1e19);
  EXPECT_EQ(hi[0], 0.0);
  tube(TubeNorm::linf, false).bounds(r, lo, hi);
  EXPECT_DOUBLE_EQ(lo[0], 0.4);
  EXPECT_DOUBLE_EQ(hi[0], 0.6);
  EXPECT_DOUBLE_EQ(lo[1], 0.1);
  EXPECT_DOUBLE_EQ(hi[1], 0.3);
}

// A point inside the tube satisfies the hard rows; outside, the l2 row reads about
// distance - radius near the edge.
TEST(Tube, HardRowsHoldInsideTheTube) {
  const double r[] = {0.5, 0.5}, inside[] = {0.55, 0.45}, edge[] = {0.6 + 1e-4, 0.5};
  for (TubeNorm n : {TubeNorm::l2, TubeNorm::linf}) {
    const Tube t = tube(n, false);
    double g[2], lo[2], hi[2];
    t.bounds(r, lo, hi);
    t.values(inside, nullptr, r, g);
    for (int i = 0; i < t.rows(); ++i) {
      EXPECT_LE(lo[i], g[i]);
      EXPECT_LE(g[i], hi[i]);
    }
  }
  double g;
  tube(TubeNorm::l2, false).values(edge, nullptr, r, &g);
  EXPECT_NEAR(g, 1e-4, 1e-7);
}

TEST(Tube, SlackStartIsTheSmallestThatMakesTheSoftRowsHold) {
  const double r[] = {0.5, 0.5}, x[] = {0.8, 0.35};
  for (TubeNorm n : {TubeNorm::l2, TubeNorm::linf}) {
    const Tube t = tube(n, true);
    double s[4], g[2], lo[2], hi[2];
    t.slack_start(x, r, s);
    t.bounds(r, lo, hi);
    t.values(x, s, r, g);
    for (int i = 0; i < t.slacks(); ++i) EXPECT_GE(s[i], 0.0);
    for (int i = 0; i < t.rows(); ++i) {
      EXPECT_LE(lo[i], g[i] + 1e-12);
      EXPECT_LE(g[i], hi[i] + 1e-12);
    }
    // The active side of every row sits on its bound.
    if (n == TubeNorm::l2) {
      EXPECT_NEAR(g[0], 0.0, 1e-12);
    } else {
      EXPECT_NEAR(g[0], hi[0], 1e-12);
      EXPECT_NEAR(g[1], lo[1], 1e-12);
    }
  }
}

// The Jacobian against central differences of the values, and the Hessian diagonal against
// central differences of the Jacobian.
TEST(Tube, JacobianAndHessianMatchFiniteDifferences) {
  const double r[] = {0.5, 0.5}, h = 1e-6;
  for (TubeNorm n : {TubeNorm::l2, TubeNorm::linf})
    for (bool soft : {true, false}) {
      const Tube t = tube(n, soft);
      const int nv = 2 + t.slacks();
      std::vector<double> v = {0.62, 0.41, 0.03, 0.02, 0.01, 0.04};
      auto eval = [&](const std::vector<double>& p, double* g) {
        t.values(p.data(), p.data() + 2, r, g);
      };
      std::vector<double> fd(t.rows() * nv, 0.0), exact(t.rows() * nv, 0.0);
      for (int var = 0; var < nv; ++var) {
        std::vector<double> a = v, b = v;
        a[var] += h;
        b[var] -= h;
        double ga[2], gb[2];
        eval(a, ga);
        eval(b, gb);
        for (int row = 0; row < t.rows(); ++row) fd[row * nv + var] = (ga[row] - gb[row]) / (2 * h);
      }
      for (const Entry& e : entries(t, v.data(), r)) exact[e.row * nv + e.var] += e.value;
      for (int q = 0; q < t.rows() * nv; ++q) EXPECT_NEAR(exact[q], fd[q], 1e-6) << q;

      const double lam[] = {0.7, -0.3};
      for (int i = 0; i < 2; ++i) {
        std::vector<double> a = v, b = v;
        a[i] += h;
        b[i] -= h;
        double d = 0.0;
        for (const Entry& e : entries(t, a.data(), r))
          if (e.var == i) d += lam[e.row] * e.value;
        for (const Entry& e : entries(t, b.data(), r))
          if (e.var == i) d -= lam[e.row] * e.value;
        EXPECT_NEAR(t.hessian_diagonal(lam), d / (2 * h), 1e-6);
      }
    }
}

}  // namespace
}  // namespace tubeguard::engine
