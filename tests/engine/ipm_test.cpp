// The stage-wise interior-point method on small problems whose solutions are known.
#include "engine/ipm/ipm.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <vector>

namespace tubeguard::ipm {
namespace {

// min (x0 - 2)² + (x1 - 1)²  s.t.  x0 + x1 = 1,  x0 - x1 <= 0.5,  0 <= x0 <= 10:
// the solution (0.75, 0.25) with both rows active.
class SmallQp : public Problem {
 public:
  Sizes sizes() override { return {2, 2, 4, 2}; }
  void bounds(double* xl, double* xu, double* gl, double* gu) override {
    xl[0] = 0, xu[0] = 10, xl[1] = -kInf * 10, xu[1] = kInf * 10;
    gl[0] = gu[0] = 1.0;
    gl[1] = -kInf * 10, gu[1] = 0.5;
  }
  void stages(int* vs, int* rs) override { vs[0] = vs[1] = rs[0] = rs[1] = 0; }
  void jacobian_structure(int* r, int* c) override {
    const int rr[] = {0, 0, 1, 1}, cc[] = {0, 1, 0, 1};
    std::copy(rr, rr + 4, r), std::copy(cc, cc + 4, c);
  }
  void hessian_structure(int* r, int* c) override { r[0] = c[0] = 0, r[1] = c[1] = 1; }
  bool f(const double* x, bool, double& v) override {
    v = (x[0] - 2) * (x[0] - 2) + (x[1] - 1) * (x[1] - 1);
    return true;
  }
  bool grad_f(const double* x, bool, double* g) override {
    g[0] = 2 * (x[0] - 2), g[1] = 2 * (x[1] - 1);
    return true;
  }
  bool g(const double* x, bool, double* g) override {
    g[0] = x[0] + x[1], g[1] = x[0] - x[1];
    return true;
  }
  bool jacobian(const double*, bool, double* v) override {
    v[0] = 1, v[1] = 1, v[2] = 1, v[3] = -1;
    return true;
  }
  bool hessian(const double*, bool, double sigma, const double*, double* v) override {
    v[0] = v[1] = 2 * sigma;
    return true;
  }
};

TEST(Ipm, ASmallQpIsSolved) {
  SmallQp p;
  Solver s;
  Point pt;
  pt.x = {5.0, 5.0};
  const Result r = s.solve(p, Options{}, pt);
  EXPECT_EQ(r.status, Status::solved) << status_name(r.status) << " after " << r.iterations;
  EXPECT_NEAR(pt.x[0], 0.75, 1e-6);
  EXPECT_NEAR(pt.x[1], 0.25, 1e-6);
  // ∇f + Jᵀλ = 0: (-2.5, -1.5) + λ0 (1, 1) + λ1 (1, -1) = 0 → λ0 = 2, λ1 = 0.5.
  EXPECT_NEAR(pt.lambda[0], 2.0, 1e-6);
  EXPECT_NEAR(pt.lambda[1], 0.5, 1e-6);
  EXPECT_LT(r.iterations, 20);
}

// Hock & Schittkowski's problem 71, Ipopt's hs071 example: min x0 x3 (x0 + x1 + x2) + x2 s.t.
// x0 x1 x2 x3 >= 25, x0² + x1² + x2² + x3² = 40, 1 <= x <= 5.
class Hs071 : public Problem {
 public:
  Sizes sizes() override { return {4, 2, 8, 10}; }
  void bounds(double* xl, double* xu, double* gl, double* gu) override {
    for (int i = 0; i < 4; ++i) xl[i] = 1.0, xu[i] = 5.0;
    gl[0] = 25, gu[0] = 2e19;
    gl[1] = gu[1] = 40;
  }
  void stages(int* vs, int* rs) override {
    std::fill(vs, vs + 4, 0);
    rs[0] = rs[1] = 0;
  }
  void jacobian_structure(int* r, int* c) override {
    for (int e = 0; e < 8; ++e) r[e] = e / 4, c[e] = e % 4;
  }
  void hessian_structure(int* r, int* c) override {
    int e = 0;
    for (int i = 0; i < 4; ++i)
      for (int j = 0; j <= i; ++j) r[e] = i, c[e] = j, ++e;
  }
  bool f(const double* x, bool, double& v) override {
    v = x[0] * x[3] * (x[0] + x[1] + x[2]) + x[2];
    return true;
  }
  bool grad_f(const double* x, bool, double* g) override {
    g[0] = x[0] * x[3] + x[3] * (x[0] + x[1] + x[2]);
    g[1] = x[0] * x[3];
    g[2] = x[0] * x[3] + 1;
    g[3] = x[0] * (x[0] + x[1] + x[2]);
    return true;
  }
  bool g(const double* x, bool, double* g) override {
    g[0] = x[0] * x[1] * x[2] * x[3];
    g[1] = x[0] * x[0] + x[1] * x[1] + x[2] * x[2] + x[3] * x[3];
    return true;
  }
  bool jacobian(const double* x, bool, double* v) override {
    v[0] = x[1] * x[2] * x[3], v[1] = x[0] * x[2] * x[3], v[2] = x[0] * x[1] * x[3];
    v[3] = x[0] * x[1] * x[2];
    for (int i = 0; i < 4; ++i) v[4 + i] = 2 * x[i];
    return true;
  }
  bool hessian(const double* x, bool, double sf, const double* l, double* v) override {
    // Ipopt's hs071_nlp.cpp, lower triangle by rows.
    v[0] = sf * (2 * x[3]) + l[1] * 2;
    v[1] = sf * (x[3]) + l[0] * (x[2] * x[3]);
    v[2] = 0 + l[1] * 2;
    v[3] = sf * (x[3]) + l[0] * (x[1] * x[3]);
    v[4] = 0 + l[0] * (x[0] * x[3]);
    v[5] = 0 + l[1] * 2;
    v[6] = sf * (2 * x[0] + x[1] + x[2]) + l[0] * (x[1] * x[2]);
    v[7] = sf * (x[0]) + l[0] * (x[0] * x[2]);
    v[8] = sf * (x[0]) + l[0] * (x[0] * x[1]);
    v[9] = 0 + l[1] * 2;
    return true;
  }
};

TEST(Ipm, Hs071IsSolvedToIpoptsSolution) {
  Hs071 p;
  Solver s;
  Point pt;
  pt.x = {1.0, 5.0, 5.0, 1.0};
  const Result r = s.solve(p, Options{}, pt);
  EXPECT_EQ(r.status, Status::solved) << status_name(r.status) << " after " << r.iterations;
  const double want[] = {1.0, 4.742999643601108, 3.821149978948624, 1.379408293215574};
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(pt.x[i], want[i], 1e-6) << i;
  EXPECT_NEAR(r.objective, 17.01401724563517, 1e-6);
  EXPECT_LT(r.iterations, 30);
}

// A tol below what rounding lets the error reach: the solve ends at the acceptable level after
// acceptable_iter iterations in a row there, as Ipopt's does, not at its budget.
TEST(Ipm, AnUnreachableTolEndsAtTheAcceptableLevel) {
  Hs071 p;
  Solver s;
  Point pt;
  pt.x = {1.0, 5.0, 5.0, 1.0};
  Options o;
  o.tol = 0.0;
  o.max_iter = 1000;
  const Result r = s.solve(p, o, pt);
  EXPECT_EQ(r.status, Status::acceptable) << status_name(r.status) << " after " << r.iterations;
  EXPECT_LT(r.iterations, 30 + o.acceptable_iter);
  EXPECT_LE(r.kkt_error, o.acceptable_tol);
  EXPECT_NEAR(r.objective, 17.01401724563517, 1e-6);
}

// Two stages joined by a Hessian entry from stage 0 to stage 2: not the structure the method
// solves in O(N), which it says rather than solving slowly.
class Skips : public SmallQp {
 public:
  Sizes sizes() override { return {3, 0, 0, 2}; }
  void bounds(double* xl, double* xu, double*, double*) override {
    for (int i = 0; i < 3; ++i) xl[i] = -2e19, xu[i] = 2e19;
  }
  void stages(int* vs, int*) override { vs[0] = 0, vs[1] = 1, vs[2] = 2; }
  void jacobian_structure(int*, int*) override {}
  void hessian_structure(int* r, int* c) override { r[0] = 2, c[0] = 0, r[1] = 1, c[1] = 1; }
};

TEST(Ipm, StagesThatDoNotJoinAreRefused) {
  Skips p;
  Solver s;
  Point pt;
  pt.x = {0.0, 0.0, 0.0};
  EXPECT_EQ(s.solve(p, Options{}, pt).status, Status::structure);
}

TEST(Ipm, ASecondSolveOfTheSameStructureGivesTheSameBytes) {
  Hs071 p;
  Solver s;
  Point a, b;
  a.x = b.x = {1.0, 5.0, 5.0, 1.0};
  s.solve(p, Options{}, a);
  Solver fresh;
  fresh.solve(p, Options{}, b);
  s.solve(p, Options{}, b = Point{{1.0, 5.0, 5.0, 1.0}, {}, {}, {}});
  Point c{{1.0, 5.0, 5.0, 1.0}, {}, {}, {}};
  fresh.solve(p, Options{}, c);
  EXPECT_EQ(b.x, c.x);
  EXPECT_EQ(b.lambda, c.lambda);
  EXPECT_EQ(a.x, b.x);
}

TEST(Ipm, AWarmStartAtTheSolutionTakesAnIterationOrTwo) {
  Hs071 p;
  Solver s;
  Point pt;
  pt.x = {1.0, 5.0, 5.0, 1.0};
  Options o;
  o.tol = 1e-9;
  ASSERT_EQ(s.solve(p, o, pt).status, Status::solved);
  o.warm = true;
  const Result r = s.solve(p, o, pt);
  EXPECT_EQ(r.status, Status::solved);
  EXPECT_LE(r.iterations, 2);
}

}  // namespace
}  // namespace tubeguard::ipm
