// The KKT solver (engine/kkt) through its MA27 adapter, driven as Ipopt drives it: solutions and
// inertia against a dense Eigen reference, on random symmetric indefinite matrices, on the KKT
// matrices of real controller solves, and on singular ones; the protocol's workspace requests,
// stale workspaces and bad indices. kkt_kernel_test.cpp drives the kernel itself.
#include <HSLLoader.h>
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include "engine/kkt/ma27.hpp"
#include "engine/session.hpp"
#include "fixtures.hpp"

namespace {

using namespace tubeguard;
using Eigen::MatrixXd;
using Eigen::VectorXd;

struct Pattern {
  int n = 0;
  std::vector<int> irn, icn;  // 1-based, lower triangle, as Ipopt gives them
};

// Ipopt's side of the protocol (Ma27TSolverInterface): analysis, workspace from INFO(5)/(6),
// factorization retried with the sizes asked for, then solves.
class Ma27 {
 public:
  explicit Ma27(const Pattern& p) : p_(p) {
    kkt::tubeguard_ma27id(icntl_, cntl_);
    int n = p_.n, nz = static_cast<int>(p_.irn.size());
    ikeep_.assign(3 * static_cast<std::size_t>(n), -1);
    std::vector<int> iw(2 * (2 * static_cast<std::size_t>(nz) + 3 * n + 1)), iw1(2 * n);
    int liw = static_cast<int>(iw.size()), iflag = 0, info[kkt::kInfo];
    double ops = 0;
    kkt::tubeguard_ma27ad(&n, &nz, p_.irn.data(), p_.icn.data(), iw.data(), &liw, ikeep_.data(),
                          iw1.data(), &nsteps_, &iflag, icntl_, cntl_, info, &ops);
    analysis_ = info[0];
    iw_.resize(static_cast<std::size_t>(std::max(info[5], 1)));
    a_.resize(static_cast<std::size_t>(std::max(info[4], nz)));
  }
  int analysis() const { return analysis_; }
  int retries() const { return retries_; }
  // Another solver's workspace as this one's, as Ipopt's reallocated IW may hold stale bytes.
  void take_workspace(const Ma27& other) {
    const std::size_t size = std::max(iw_.size(), other.iw_.size());
    iw_ = other.iw_;
    iw_.resize(size);
  }
  void shrink() {  // too little workspace, so that the factorization asks for more
    iw_.resize(4);
    a_.resize(p_.irn.size());
  }

  // INFO(1) of the factorization; `negative` gets INFO(15).
  int factor(const std::vector<double>& values, int& negative, double pivtol = 1e-8) {
    for (;;) {
      std::copy(values.begin(), values.end(), a_.begin());
      int n = p_.n, nz = static_cast<int>(p_.irn.size()), la = static_cast<int>(a_.size());
      int liw = static_cast<int>(iw_.size()), info[kkt::kInfo];
      std::vector<int> iw1(2 * static_cast<std::size_t>(n));
      cntl_[0] = pivtol;
      kkt::tubeguard_ma27bd(&n, &nz, p_.irn.data(), p_.icn.data(), a_.data(), &la, iw_.data(), &liw,
                            ikeep_.data(), &nsteps_, &maxfrt_, iw1.data(), icntl_, cntl_, info);
      if (info[0] == -3) {
        iw_.resize(static_cast<std::size_t>(info[1]));
      } else if (info[0] == -4) {
        a_.resize(static_cast<std::size_t>(info[1]));
      } else {
        negative = info[14];
        return info[0];
      }
      ++retries_;
    }
  }

  VectorXd solve(VectorXd b) {
    int n = p_.n, la = static_cast<int>(a_.size()), liw = static_cast<int>(iw_.size());
    std::vector<double> w(static_cast<std::size_t>(maxfrt_));
    std::vector<int> iw1(static_cast<std::size_t>(nsteps_));
    kkt::tubeguard_ma27cd(&n, a_.data(), &la, iw_.data(), &liw, w.data(), &maxfrt_, b.data(),
                          iw1.data(), &nsteps_, icntl_, cntl_);
    return b;
  }

 private:
  Pattern p_;
  int icntl_[kkt::kIcntl];
  double cntl_[kkt::kCntl];
  std::vector<int> ikeep_, iw_;
  std::vector<double> a_;
  int nsteps_ = 0, maxfrt_ = 0, analysis_ = 0, retries_ = 0;
};

MatrixXd dense(const Pattern& p, const std::vector<double>& v) {
  MatrixXd m = MatrixXd::Zero(p.n, p.n);
  for (std::size_t e = 0; e < v.size(); ++e) {
    const int i = p.irn[e] - 1, j = p.icn[e] - 1;
    m(i, j) += v[e];
    if (i != j) m(j, i) += v[e];
  }
  return m;
}

// Counted on S·m·S, S a positive diagonal equilibrating m (Ruiz): the same inertia (Sylvester),
// but eigenvalues the dense solver resolves even where Σ spans twenty decades.
int negative_eigenvalues(MatrixXd m) {
  for (int it = 0; it < 20; ++it) {
    VectorXd s(m.rows());
    for (int i = 0; i < m.rows(); ++i) {
      const double r = m.row(i).cwiseAbs().maxCoeff();
      s[i] = r > 0.0 ? 1.0 / std::sqrt(r) : 1.0;
    }
    m = s.asDiagonal() * m * s.asDiagonal();
  }
  const VectorXd ev = Eigen::SelfAdjointEigenSolver<MatrixXd>(m).eigenvalues();
  return static_cast<int>((ev.array() < 0.0).count());
}

double condition(const MatrixXd& m) {
  const VectorXd sv = Eigen::JacobiSVD<MatrixXd>(m).singularValues();
  return sv[0] / sv[sv.size() - 1];
}

// Factors and solves, and checks both against the dense matrix. A generated matrix that is
// numerically singular (condition over 1e12) must be reported singular; an interior-point one
// (`ill_conditioned`: near its bounds Σ spans many decades) must factor, with the inertia of
// the dense reference and a solution of small backward error.
void expect_agrees(const Pattern& p, const std::vector<double>& v, const std::string& what,
                   bool ill_conditioned = false) {
  Ma27 s(p);
  ASSERT_EQ(s.analysis(), 0) << what;
  int negative = -1;
  const MatrixXd m = dense(p, v);
  const double cond = condition(m);
  const int flag = s.factor(v, negative);
  if (!(cond < 1e12) && !ill_conditioned) {
    EXPECT_EQ(flag, 3) << what << ", cond " << cond;
    return;
  }
  ASSERT_EQ(flag, 0) << what << ", cond " << cond;
  EXPECT_EQ(negative, negative_eigenvalues(m)) << what;
  std::mt19937 rng(5);
  std::normal_distribution<double> g;
  VectorXd b(p.n);
  for (int i = 0; i < p.n; ++i) b[i] = g(rng);
  const VectorXd x = s.solve(b), ref = m.fullPivLu().solve(b);
  // Backward error at working precision, and a forward error as good as the conditioning allows.
  EXPECT_LE((m * x - b).norm(), 1e-12 * m.norm() * std::max(1.0, x.norm())) << what;
  if (cond < 1e12) {
    EXPECT_LE((x - ref).norm(), 1e-13 * cond * std::max(1.0, ref.norm()))
        << what << ", cond " << cond;
  }
}

// An interior-point KKT pattern [H, Jᵀ; J, D]: H with its diagonal and `couplings` random
// off-diagonal pairs, J with `per_row` entries per constraint, D the constraints' diagonal.
Pattern kkt_pattern(int n, int m, int couplings, int per_row, std::mt19937& rng) {
  Pattern p;
  p.n = n + m;
  std::uniform_int_distribution<int> var(0, n - 1);
  for (int i = 0; i < n; ++i) p.irn.push_back(i + 1), p.icn.push_back(i + 1);
  for (int c = 0; c < couplings; ++c) {
    const int a = var(rng), b = var(rng);
    if (a == b) continue;
    p.irn.push_back(std::max(a, b) + 1);
    p.icn.push_back(std::min(a, b) + 1);
  }
  for (int r = 0; r < m; ++r) {
    p.irn.push_back(n + r + 1), p.icn.push_back(n + r + 1);
    for (int k = 0; k < per_row; ++k) p.irn.push_back(n + r + 1), p.icn.push_back(var(rng) + 1);
  }
  return p;
}

std::vector<double> random_values(const Pattern& p, std::mt19937& rng, int n_primal,
                                  double diag_shift) {
  std::normal_distribution<double> g;
  std::vector<double> v(p.irn.size());
  for (std::size_t e = 0; e < v.size(); ++e) {
    const bool diag = p.irn[e] == p.icn[e];
    v[e] = g(rng);
    if (diag && p.irn[e] <= n_primal) v[e] = std::abs(v[e]) + diag_shift;
    if (diag && p.irn[e] > n_primal) v[e] = 0.0;  // Ipopt's δc = 0
  }
  return v;
}

TEST(KktSolver, RandomInteriorPointSystemsAgreeWithDenseReference) {
  std::mt19937 rng(11);
  for (int t = 0; t < 60; ++t) {
    const int n = 5 + t % 23, m = 1 + t % 9;
    const Pattern p = kkt_pattern(n, std::min(m, n), 2 * n, 3, rng);
    // Positive, small and indefinite primal blocks (the last needs Ipopt's inertia check).
    const double shift = t % 3 == 0 ? 1.0 : t % 3 == 1 ? 1e-6 : -0.5;
    expect_agrees(p, random_values(p, rng, n, shift), "case " + std::to_string(t));
  }
}

TEST(KktSolver, ZeroDiagonalsAndTwoByTwoPivotsAreSolvedExactly) {
  // [[0, 1], [1, 0]]: no 1×1 pivot exists in either order.
  expect_agrees({2, {1, 2, 2}, {1, 1, 2}}, {0.0, 1.0, 0.0}, "2x2 swap");
  // A KKT matrix whose Hessian is zero: every primal pivot is replaced and corrected.
  std::mt19937 rng(3);
  for (int n = 1; n <= 6; ++n) {
    Pattern p = kkt_pattern(n, n, 0, n, rng);
    std::vector<double> v = random_values(p, rng, n, 0.0);
    for (std::size_t e = 0; e < v.size(); ++e)
      if (p.irn[e] == p.icn[e]) v[e] = 0.0;
    // Make J nonsingular: a strong diagonal in the constraint block's columns.
    for (int r = 0; r < n; ++r)
      p.irn.push_back(n + r + 1), p.icn.push_back(r + 1), v.push_back(4.0);
    expect_agrees(p, v, "zero Hessian, n = " + std::to_string(n));
  }
}

TEST(KktSolver, SingularMatricesAreReportedAsMa27Does) {
  int negative = 0;
  {  // all zero
    Ma27 s({3, {1, 2, 3}, {1, 2, 3}});
    EXPECT_EQ(s.factor({0.0, 0.0, 0.0}, negative), 3);
  }
  {  // two identical constraint rows: J rank deficient
    const Pattern p{4, {1, 2, 3, 3, 4, 4}, {1, 2, 1, 2, 1, 2}};
    Ma27 s(p);
    EXPECT_EQ(s.factor({1.0, 1.0, 1.0, 2.0, 1.0, 2.0}, negative), 3);
    // ...and with Ipopt's δc > 0 on the constraint block, the same pattern is fine.
    const Pattern q{4, {1, 2, 3, 3, 4, 4, 3, 4}, {1, 2, 1, 2, 1, 2, 3, 4}};
    expect_agrees(q, {1.0, 1.0, 1.0, 2.0, 1.0, 2.0, -1e-8, -1e-8}, "regularized");
  }
  {  // a pivot of 1e-10 relative to its row in a well-conditioned matrix: replaced, corrected
    const Pattern p{3, {1, 2, 2, 3, 3}, {1, 1, 2, 2, 3}};
    expect_agrees(p, {1.0, 1.0, 1.0 + 1e-10, 1.0, 3.0}, "tiny pivot");
  }
}

TEST(KktSolver, AsksForMoreWorkspaceAsMa27DoesAndStillSolves) {
  std::mt19937 rng(8);
  const Pattern p = kkt_pattern(30, 10, 40, 4, rng);
  const std::vector<double> v = random_values(p, rng, 30, 1.0);
  Ma27 s(p);
  s.shrink();
  int negative = -1;
  ASSERT_EQ(s.factor(v, negative), 0);
  EXPECT_GE(s.retries(), 1);
  const MatrixXd m = dense(p, v);
  EXPECT_EQ(negative, negative_eigenvalues(m));
  const VectorXd b = VectorXd::Ones(p.n);
  EXPECT_LE((m * s.solve(b) - b).norm(), 1e-9 * m.norm() * 40);
}

// Ipopt keeps IW from one factorization to the next, and the symbolic part the first one leaves
// there serves the others: refactoring in the same workspace gives the bits of a fresh one. A
// workspace another pattern of the same size left is not taken for this one's.
TEST(KktSolver, RefactoringInTheSameWorkspaceGivesTheFreshResultBitForBit) {
  std::mt19937 rng(17);
  const Pattern p = kkt_pattern(30, 12, 50, 4, rng);
  auto same = [&](Ma27& a, Ma27& b, const std::vector<double>& v, const std::string& what) {
    int na = -1, nb = -1;
    ASSERT_EQ(a.factor(v, na), b.factor(v, nb)) << what;
    EXPECT_EQ(na, nb) << what;
    const VectorXd rhs = VectorXd::LinSpaced(p.n, -1.0, 2.0);
    const VectorXd xa = a.solve(rhs), xb = b.solve(rhs);
    EXPECT_EQ(std::memcmp(xa.data(), xb.data(), sizeof(double) * rhs.size()), 0) << what;
  };
  Ma27 reused(p);
  for (int t = 0; t < 6; ++t) {
    const double shift[] = {1.0, 1e-6, -0.5};
    Ma27 fresh(p);
    same(reused, fresh, random_values(p, rng, 30, shift[t % 3]),
         "factorization " + std::to_string(t));
  }
  // The same sizes, one coupling moved: another ordering and structure of L.
  Pattern q = p;
  for (std::size_t e = 0; e < q.irn.size(); ++e)
    if (q.irn[e] != q.icn[e] && q.irn[e] <= 30) {
      q.irn[e] = q.irn[e] == 30 ? 29 : 30;
      q.icn[e] = q.icn[e] == 1 ? 2 : 1;
      break;
    }
  // The same entries in another order: the same L, but each entry's place in A differs.
  Pattern r = p;
  std::swap(r.irn[1], r.irn[r.irn.size() - 2]);
  std::swap(r.icn[1], r.icn[r.icn.size() - 2]);
  for (const Pattern* other : {&q, &r}) {
    const std::vector<double> v = random_values(*other, rng, 30, 1.0);
    Ma27 stale(*other), fresh(*other);
    stale.take_workspace(reused);
    same(stale, fresh, v, other == &q ? "stale workspace, moved entry" : "stale, reordered");
    EXPECT_EQ(stale.retries(), 0);
  }
}

TEST(KktSolver, IndicesOutOfRangeAreReportedNotRead) {
  Ma27 s({2, {1, 3, 2}, {1, 1, 0}});
  EXPECT_EQ(s.analysis(), 1);
}

// ---- The controller's own KKT matrices ------------------------------------------------------

// What Ipopt hands the solver during real solves, recorded on the way through.
struct Recorded {
  Pattern pattern;
  std::vector<std::vector<double>> values;
};
Recorded* g_recording = nullptr;  // the test's own, set only while it runs

extern "C" {
void rec_ad(int* n, int* nz, const int* irn, const int* icn, int* iw, int* liw, int* ikeep,
            int* iw1, int* nsteps, int* iflag, int* icntl, double* cntl, int* info, double* ops) {
  // The NLP changes shape once the tube's references exist: the newest pattern is kept.
  if (g_recording && (g_recording->pattern.n != *n ||
                      g_recording->pattern.irn.size() != static_cast<std::size_t>(*nz))) {
    g_recording->pattern = {*n, std::vector<int>(irn, irn + *nz), std::vector<int>(icn, icn + *nz)};
    g_recording->values.clear();
  }
  kkt::tubeguard_ma27ad(n, nz, irn, icn, iw, liw, ikeep, iw1, nsteps, iflag, icntl, cntl, info,
                        ops);
}
void rec_bd(int* n, int* nz, const int* irn, const int* icn, double* a, int* la, int* iw, int* liw,
            int* ikeep, int* nsteps, int* maxfrt, int* iw1, int* icntl, double* cntl, int* info) {
  if (g_recording && g_recording->values.size() < 400) g_recording->values.emplace_back(a, a + *nz);
  kkt::tubeguard_ma27bd(n, nz, irn, icn, a, la, iw, liw, ikeep, nsteps, maxfrt, iw1, icntl, cntl,
                        info);
}
}

TEST(KktSolver, TheControllersKktMatricesAgreeWithDenseReference) {
  kkt::install();  // first, so that the sessions below do not install over the recorder
  Recorded rec;
  g_recording = &rec;
  LSL_setMA27(&rec_ad, &rec_bd, &kkt::tubeguard_ma27cd, &kkt::tubeguard_ma27id);
  engine::RunConfig c = engine::testing::tanks_config(0.002, 3);
  c.plant.x0 = engine::testing::vec({0.8, 0.8});
  c.attacks.push_back(engine::testing::attack(engine::Channel::sensor, 1, 1.0, engine::Bias{0.05}));
  engine::Session session(c);
  for (int k = 0; k < 60; ++k) session.step();
  g_recording = nullptr;
  LSL_setMA27(&kkt::tubeguard_ma27ad, &kkt::tubeguard_ma27bd, &kkt::tubeguard_ma27cd,
              &kkt::tubeguard_ma27id);
  ASSERT_GT(rec.pattern.n, 100);
  ASSERT_GE(rec.values.size(), 30u);
  for (std::size_t i = 0; i < rec.values.size(); i += 10)
    expect_agrees(rec.pattern, rec.values[i], "recorded matrix " + std::to_string(i), true);
  // The same pattern with random values, indefinite ones included.
  std::mt19937 rng(21);
  std::normal_distribution<double> g;
  for (int t = 0; t < 5; ++t) {
    std::vector<double> v = rec.values.back();
    for (double& x : v)
      if (x != 0.0) x *= 1.0 + 0.3 * g(rng);
    expect_agrees(rec.pattern, v, "perturbed recorded matrix " + std::to_string(t), true);
  }
}

}  // namespace
