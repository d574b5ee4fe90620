// The KKT solver's kernel (engine/kkt/ldl.hpp) driven directly, with workspaces owned here: the
// elimination tree, the factors and solutions of small matrices known by hand or by a dense
// Eigen reference, the static pivots and their Woodbury correction, and one workspace reused.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cstring>
#include <limits>
#include <vector>

#include "engine/kkt/ldl.hpp"

namespace {

using namespace tubeguard;
using Eigen::MatrixXd;
using Eigen::VectorXd;

// A dense symmetric matrix as the kernel takes it (its upper triangle by columns: every nonzero
// and the whole diagonal), and every array of the kernel's, owned here.
class Kernel {
 public:
  explicit Kernel(const MatrixXd& m) : n_(static_cast<int>(m.rows())) {
    const auto n = static_cast<std::size_t>(n_);
    p_.push_back(0);
    for (int j = 0; j < n_; ++j) {
      for (int i = 0; i <= j; ++i)
        if (i == j || m(i, j) != 0.0) i_.push_back(i);
      p_.push_back(static_cast<int>(i_.size()));
    }
    x_.resize(i_.size());
    parent.resize(n), lnz.resize(n), work_.resize(2 * n);
    nnz_l = kkt::etree(csc(), parent.data(), lnz.data(), work_.data());
    const auto nnz = static_cast<std::size_t>(nnz_l);
    lp.resize(n + 1), rowptr.resize(n + 1), rowpat.resize(nnz);
    symbolic_ok = kkt::symbolic(csc(), parent.data(), lnz.data(), symbolic(), work_.data());
    li.resize(nnz), lx.resize(nnz), d.resize(n), upos.resize(kkt::kMaxPerturbed);
    delta.resize(kkt::kMaxPerturbed), w.resize(kkt::kMaxPerturbed * n);
    cinv.resize(kkt::kMaxPerturbed * kkt::kMaxPerturbed), y_.resize(n);
  }

  // Every array the factorization writes, filled with bytes no factorization leaves.
  void poison() {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    for (std::vector<double>* v : {&lx, &d, &delta, &w, &cinv, &y_}) v->assign(v->size(), nan);
    for (std::vector<int>* v : {&li, &upos, &work_}) v->assign(v->size(), -7);
  }

  kkt::Factored factor(const MatrixXd& m, double pivtol = 1e-8) {
    for (int j = 0; j < n_; ++j)
      for (int q = p_[j]; q < p_[j + 1]; ++q) x_[q] = m(i_[q], j);
    factors_ = {li.data(),    lx.data(), d.data(),    upos.data(),
                delta.data(), w.data(),  cinv.data(), 0};
    return kkt::factor(csc(), symbolic(), pivtol, factors_, work_.data(), y_.data());
  }
  int perturbed() const { return factors_.perturbed; }

  VectorXd solve(VectorXd b) const {
    kkt::solve(n_, symbolic(), factors_, b.data());
    return b;
  }

  std::vector<int> parent, lnz, lp, rowptr, rowpat, li, upos;
  std::vector<double> lx, d, delta, w, cinv;
  long nnz_l = 0;
  bool symbolic_ok = false;

 private:
  kkt::Csc csc() const { return {n_, p_.data(), i_.data(), x_.data()}; }
  kkt::Symbolic symbolic() const {
    auto* self = const_cast<Kernel*>(this);
    return {self->lp.data(), self->rowptr.data(), self->rowpat.data()};
  }

  int n_;
  std::vector<int> p_, i_, work_;
  std::vector<double> x_, y_;
  kkt::Factors factors_;
};

int negative_eigenvalues(const MatrixXd& m) {
  const VectorXd ev = Eigen::SelfAdjointEigenSolver<MatrixXd>(m).eigenvalues();
  return static_cast<int>((ev.array() < 0.0).count());
}

// Factors m and solves with it, against the dense reference: inertia and solution.
void expect_agrees(const MatrixXd& m, int perturbed, const char* what) {
  Kernel k(m);
  ASSERT_TRUE(k.symbolic_ok) << what;
  const kkt::Factored f = k.factor(m);
  ASSERT_TRUE(f.ok) << what;
  EXPECT_EQ(f.rank, m.rows()) << what;
  EXPECT_EQ(f.negative, negative_eigenvalues(m)) << what;
  EXPECT_EQ(k.perturbed(), perturbed) << what;
  VectorXd b(m.rows());
  for (int i = 0; i < m.rows(); ++i) b[i] = 1.0 + 0.5 * i;
  const VectorXd x = k.solve(b), ref = m.fullPivLu().solve(b);
  EXPECT_LE((x - ref).norm(), 1e-14 * ref.norm()) << what << ": " << x.transpose();
}

MatrixXd tridiagonal(int n, double diag, double off) {
  MatrixXd m = MatrixXd::Zero(n, n);
  for (int i = 0; i < n; ++i) {
    m(i, i) = diag;
    if (i + 1 < n) m(i, i + 1) = m(i + 1, i) = off;
  }
  return m;
}

// Blocks [0, 1; 1, 0] on the diagonal: each one's first pivot is zero.
MatrixXd swaps(int blocks) {
  MatrixXd m = MatrixXd::Zero(2 * blocks, 2 * blocks);
  for (int b = 0; b < blocks; ++b) m(2 * b, 2 * b + 1) = m(2 * b + 1, 2 * b) = 1.0;
  return m;
}

TEST(KktKernel, TheEliminationTreeOfATridiagonalMatrixIsAPathAndOfAnArrowAStar) {
  const Kernel path(tridiagonal(5, 2.0, 1.0));
  EXPECT_EQ(path.parent, (std::vector<int>{1, 2, 3, 4, -1}));
  EXPECT_EQ(path.lnz, (std::vector<int>{1, 1, 1, 1, 0}));
  EXPECT_EQ(path.nnz_l, 4);
  MatrixXd arrow = MatrixXd::Identity(5, 5);
  arrow.row(4).setOnes();
  arrow.col(4).setOnes();
  const Kernel star(arrow);
  EXPECT_EQ(star.parent, (std::vector<int>{4, 4, 4, 4, -1}));
  EXPECT_EQ(star.nnz_l, 4);
  // The arrow the other way round fills in: L is dense below its diagonal.
  MatrixXd reversed = MatrixXd::Identity(5, 5);
  reversed.row(0).setOnes();
  reversed.col(0).setOnes();
  const Kernel filled(reversed);
  EXPECT_EQ(filled.parent, (std::vector<int>{1, 2, 3, 4, -1}));
  EXPECT_EQ(filled.lnz, (std::vector<int>{4, 3, 2, 1, 0}));
  EXPECT_EQ(filled.nnz_l, 10);
}

TEST(KktKernel, FactorsOfATwoByTwoMatrixAreTheOnesByHand) {
  MatrixXd m(2, 2);
  m << 4.0, 2.0, 2.0, 3.0;  // L = [1, 0; 1/2, 1], D = diag(4, 2)
  Kernel k(m);
  const kkt::Factored f = k.factor(m);
  ASSERT_TRUE(f.ok);
  EXPECT_EQ(k.lx, (std::vector<double>{0.5}));
  EXPECT_EQ(k.d, (std::vector<double>{4.0, 2.0}));
  EXPECT_EQ(f.negative, 0);
  VectorXd b(2);
  b << 8.0, 7.0;  // x = (1.25, 1.5)
  EXPECT_EQ(k.solve(b), (VectorXd(2) << 1.25, 1.5).finished());
}

TEST(KktKernel, SmallDefiniteAndIndefiniteMatricesAgreeWithDenseReference) {
  expect_agrees(tridiagonal(6, 4.0, 1.0), 0, "definite tridiagonal");
  expect_agrees(tridiagonal(6, 0.5, 1.0), 0, "indefinite tridiagonal");
  MatrixXd kkt(3, 3);  // [H, Jᵀ; J, 0]: its zero diagonal last, where the pivot is -1
  kkt << 2.0, 0.0, 1.0, 0.0, 2.0, 1.0, 1.0, 1.0, 0.0;
  expect_agrees(kkt, 0, "saddle point");
}

TEST(KktKernel, ZeroPivotsAreReplacedAndUndoneByTheWoodburyCorrection) {
  expect_agrees(swaps(1), 1, "one zero pivot");
  expect_agrees(swaps(5), 5, "five zero pivots");
  MatrixXd mixed = swaps(3);
  mixed.bottomRightCorner(2, 2) = tridiagonal(2, -3.0, 1.0);
  mixed(0, 5) = mixed(5, 0) = 0.5;
  expect_agrees(mixed, 2, "zero pivots coupled to the rest");
}

TEST(KktKernel, MorePivotsReplacedThanTheCorrectionHoldsIsSingular) {
  const MatrixXd m = swaps(kkt::kMaxPerturbed + 1);
  Kernel k(m);
  const kkt::Factored f = k.factor(m);
  EXPECT_FALSE(f.ok);
  EXPECT_EQ(f.rank, 2 * kkt::kMaxPerturbed);  // the first pivot of the block one too many
}

TEST(KktKernel, ASingularMatrixIsReportedSingularAtItsLastPivot) {
  MatrixXd m(2, 2);
  m << 1.0, 1.0, 1.0, 1.0;  // its last pivot 0, replaced: C = 0
  Kernel k(m);
  const kkt::Factored f = k.factor(m);
  EXPECT_FALSE(f.ok);
  EXPECT_EQ(f.rank, 1);
}

TEST(KktKernel, SymbolicRefusesATreeThatIsNotTheMatrixs) {
  const MatrixXd m = tridiagonal(4, 2.0, 1.0);
  Kernel k(m);
  const std::vector<int> roots(4, -1), counts(4, 0);
  std::vector<int> work(8);
  const kkt::Symbolic s{k.lp.data(), k.rowptr.data(), k.rowpat.data()};
  std::vector<int> p{0, 1, 3, 5, 7}, i{0, 0, 1, 1, 2, 2, 3};
  const kkt::Csc a{4, p.data(), i.data(), nullptr};
  EXPECT_FALSE(kkt::symbolic(a, roots.data(), counts.data(), s, work.data()));
}

// One workspace, refactored with other values (after a factorization with replaced pivots, and
// over bytes no factorization leaves), gives what a fresh one gives, bit for bit.
TEST(KktKernel, RefactoringInOneWorkspaceGivesTheFreshFactorizationBitForBit) {
  MatrixXd first = swaps(3);
  first(0, 2) = first(2, 0) = 0.25;
  MatrixXd second = first;
  second.diagonal() << 3.0, -2.0, 4.0, -5.0, 6.0, -7.0;
  VectorXd b(6);
  b << 1.0, -2.0, 3.0, -4.0, 5.0, -6.0;

  Kernel reused(first);
  reused.poison();
  ASSERT_TRUE(reused.factor(first).ok);
  ASSERT_EQ(reused.perturbed(), 3);
  const kkt::Factored again = reused.factor(second);
  const VectorXd x_reused = reused.solve(b);

  Kernel fresh(second);
  const kkt::Factored once = fresh.factor(second);
  const VectorXd x_fresh = fresh.solve(b);
  ASSERT_TRUE(again.ok && once.ok);
  EXPECT_EQ(reused.perturbed(), 0);
  EXPECT_EQ(again.negative, once.negative);
  EXPECT_EQ(reused.li, fresh.li);
  EXPECT_EQ(std::memcmp(reused.lx.data(), fresh.lx.data(), fresh.lx.size() * sizeof(double)), 0);
  EXPECT_EQ(std::memcmp(reused.d.data(), fresh.d.data(), fresh.d.size() * sizeof(double)), 0);
  EXPECT_EQ(std::memcmp(x_reused.data(), x_fresh.data(), 6 * sizeof(double)), 0);
  EXPECT_LE((second * x_fresh - b).norm(), 1e-14 * b.norm());
}

}  // namespace
