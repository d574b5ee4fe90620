// The stage-wise method's planned factorization (engine/ipm/ldl_plan.hpp) against engine/kkt's
// kernel it plans: the same factors to the bit on block-tridiagonal KKT matrices of the
// method's shape, the same inertia, and a refusal wherever the kernel replaces a pivot.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cstring>
#include <random>
#include <vector>

#include "engine/ipm/ldl_plan.hpp"

namespace {

using namespace tubeguard;
using Eigen::MatrixXd;

// A KKT matrix of `stages` stages, each nv variables then nr rows, joined to the next stage:
// W + σI over the variables (σ < 0 makes it indefinite), the rows' Jacobian, −c on the rows.
MatrixXd stage_kkt(int stages, int nv, int nr, double sigma, double c, unsigned seed) {
  std::mt19937 gen(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const int b = nv + nr, n = stages * b;
  MatrixXd m = MatrixXd::Zero(n, n);
  for (int s = 0; s < stages; ++s) {
    const int v0 = s * b, r0 = v0 + nv;
    for (int i = 0; i < nv; ++i) {
      m(v0 + i, v0 + i) = 2.0 + sigma + u(gen);
      if (i + 1 < nv) m(v0 + i, v0 + i + 1) = m(v0 + i + 1, v0 + i) = 0.5 * u(gen);
    }
    for (int r = 0; r < nr; ++r) {
      m(r0 + r, r0 + r) = -c;
      for (int i = 0; i < nv; ++i)
        if ((r + i) % 2 == 0) m(r0 + r, v0 + i) = m(v0 + i, r0 + r) = u(gen);
      if (s > 0)  // a row that reaches the previous stage's variables, as the dynamics do
        m(r0 + r, v0 - b + r % nv) = m(v0 - b + r % nv, r0 + r) = -1.0;
    }
  }
  return m;
}

// Both factorizations of m over one pattern, with their own factors.
struct Both {
  int n;
  std::vector<int> p, i, parent, lnz, work, lp, rowptr, rowpat;
  std::vector<int> li_k, li_p, upos = std::vector<int>(kkt::kMaxPerturbed);
  std::vector<double> x, lx_k, lx_p, d_k, d_p, y, delta = std::vector<double>(kkt::kMaxPerturbed);
  std::vector<double> w,
      cinv = std::vector<double>(static_cast<std::size_t>(kkt::kMaxPerturbed) * kkt::kMaxPerturbed);
  tubeguard::ipm::LdlPlan plan;

  explicit Both(const MatrixXd& m) : n(static_cast<int>(m.rows())) {
    const auto un = static_cast<std::size_t>(n);
    p.push_back(0);
    for (int j = 0; j < n; ++j) {
      for (int r = 0; r <= j; ++r)
        if (r == j || m(r, j) != 0.0) i.push_back(r), x.push_back(m(r, j));
      p.push_back(static_cast<int>(i.size()));
    }
    parent.resize(un), lnz.resize(un), work.resize(2 * un);
    const auto nnz =
        static_cast<std::size_t>(kkt::etree(csc(), parent.data(), lnz.data(), work.data()));
    lp.resize(un + 1), rowptr.resize(un + 1), rowpat.resize(nnz);
    EXPECT_TRUE(kkt::symbolic(csc(), parent.data(), lnz.data(), sym(), work.data()));
    li_k.resize(nnz), li_p.resize(nnz), lx_k.resize(nnz), lx_p.resize(nnz);
    d_k.resize(un), d_p.resize(un), y.assign(un, 0.0),
        w.resize(static_cast<std::size_t>(kkt::kMaxPerturbed) * un);
  }
  kkt::Csc csc() const { return {n, p.data(), i.data(), x.data()}; }
  kkt::Symbolic sym() { return {lp.data(), rowptr.data(), rowpat.data()}; }
  kkt::Factors factors(std::vector<int>& li, std::vector<double>& lx, std::vector<double>& d) {
    return {li.data(), lx.data(), d.data(), upos.data(), delta.data(), w.data(), cinv.data(), 0};
  }
};

bool same_bytes(const std::vector<double>& a, const std::vector<double>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(double)) == 0;
}

TEST(LdlPlan, GivesTheKernelsFactorsToTheBit) {
  for (const double sigma : {0.0, -2.5}) {
    for (unsigned seed = 1; seed <= 5; ++seed) {
      Both b(stage_kkt(6, 4, 3, sigma, 1e-3, seed));
      kkt::Factors fk = b.factors(b.li_k, b.lx_k, b.d_k);
      kkt::Factors fp = b.factors(b.li_p, b.lx_p, b.d_p);
      std::vector<double> yk(b.y.size());
      const kkt::Factored want = kkt::factor(b.csc(), b.sym(), 1e-8, fk, b.work.data(), yk.data());
      ASSERT_TRUE(want.ok);
      ASSERT_EQ(fk.perturbed, 0) << "no pivot replaced";
      b.plan.build(b.csc(), b.sym(), fp);
      for (int again = 0; again < 2; ++again) {  // the plan serves any number of factorizations
        int negative = -1;
        ASSERT_TRUE(b.plan.factor(b.csc(), b.sym(), 1e-8, fp, b.y.data(), negative));
        EXPECT_EQ(negative, want.negative);
        EXPECT_EQ(b.li_p, b.li_k);
        EXPECT_TRUE(same_bytes(b.lx_p, b.lx_k));
        EXPECT_TRUE(same_bytes(b.d_p, b.d_k));
        EXPECT_EQ(b.y, std::vector<double>(b.y.size(), 0.0)) << "y left clear";
      }
    }
  }
}

// The rows' count of negative pivots where the variables' block is positive definite (the
// inertia the method asks for), and more where it is not.
TEST(LdlPlan, CountsTheInertia) {
  Both b(stage_kkt(5, 3, 2, 0.0, 1e-2, 7));
  kkt::Factors f = b.factors(b.li_p, b.lx_p, b.d_p);
  b.plan.build(b.csc(), b.sym(), f);
  int negative = 0;
  ASSERT_TRUE(b.plan.factor(b.csc(), b.sym(), 1e-8, f, b.y.data(), negative));
  EXPECT_EQ(negative, 5 * 2);
  const MatrixXd m = stage_kkt(5, 3, 2, -2.5, 1e-2, 7);
  Both c(m);
  kkt::Factors g = c.factors(c.li_p, c.lx_p, c.d_p);
  c.plan.build(c.csc(), c.sym(), g);
  ASSERT_TRUE(c.plan.factor(c.csc(), c.sym(), 1e-8, g, c.y.data(), negative));
  const Eigen::SelfAdjointEigenSolver<MatrixXd> eig(m);
  EXPECT_EQ(negative, (eig.eigenvalues().array() < 0.0).count());
  EXPECT_GT(negative, 5 * 2);
}

// A zero pivot (an equality row's, with δ_c = 0, before any variable reaches it): the kernel
// replaces it; the plan refuses, for the caller to factor with the kernel.
TEST(LdlPlan, RefusesWhereTheKernelWouldReplaceAPivot) {
  MatrixXd m(3, 3);
  m << 0.0, 1.0, 0.0, 1.0, 2.0, 1.0, 0.0, 1.0, 3.0;
  Both b(m);
  kkt::Factors fk = b.factors(b.li_k, b.lx_k, b.d_k);
  std::vector<double> yk(3);
  const kkt::Factored want = kkt::factor(b.csc(), b.sym(), 1e-8, fk, b.work.data(), yk.data());
  ASSERT_TRUE(want.ok);
  ASSERT_EQ(fk.perturbed, 1);
  kkt::Factors fp = b.factors(b.li_p, b.lx_p, b.d_p);
  b.plan.build(b.csc(), b.sym(), fp);
  int negative = 0;
  EXPECT_FALSE(b.plan.factor(b.csc(), b.sym(), 1e-8, fp, b.y.data(), negative));
}

}  // namespace
