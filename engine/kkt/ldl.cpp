#include "engine/kkt/ldl.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>

namespace tubeguard::kkt {
namespace {

constexpr int kP = kMaxPerturbed;

// C's smallest eigenvalue below this fraction of its scale (1/|Δ|) means A is singular.
constexpr double kSingularC = 1e-12;

// Solves Ã x = b in place, with L unit lower (by columns) and D.
void ldl_solve(long n, const int* lp, const int* li, const double* lx, const double* d, double* x) {
  for (long j = 0; j < n; ++j) {
    const double xj = x[j];
    if (xj != 0.0)
      for (int p = lp[j]; p < lp[j + 1]; ++p) x[li[p]] -= lx[p] * xj;
  }
  // D⁻¹ folded into the backward pass: x[j] is divided before anything reads it there.
  for (long j = n - 1; j >= 0; --j) {
    double xj = x[j] / d[j];
    for (int p = lp[j]; p < lp[j + 1]; ++p) xj -= lx[p] * x[li[p]];
    x[j] = xj;
  }
}

// The nonzero pattern of row k of L, in topological order, at pattern[top..n), from column k
// of a. Returns top, or -1 if the tree does not lead to k.
long row_pattern(const Csc& a, const int* parent, long k, int* flag, int* pattern) {
  long top = a.n;
  flag[k] = static_cast<int>(k);
  for (int q = a.p[k]; q < a.p[k + 1]; ++q) {
    int i = a.i[q];
    long len = 0;
    for (; i < 0 || flag[i] != k; i = parent[i]) {
      if (i < 0) return -1;
      pattern[len++] = i;
      flag[i] = static_cast<int>(k);
    }
    while (len > 0) pattern[--top] = pattern[--len];
  }
  return top;
}

// Row k of L and the pivot d_k, by the up-looking update over row k's pattern.
double eliminate_row(const Symbolic& s, Factors& f, long k, int* lcnt, double* y, double& rowmax) {
  double dk = y[k];
  y[k] = 0.0;
  for (int t = s.rowptr[k]; t < s.rowptr[k + 1]; ++t) {
    const int i = s.rowpat[t];
    const double yi = y[i];
    y[i] = 0.0;
    const int end = s.lp[i] + lcnt[i];
    for (int q = s.lp[i]; q < end; ++q) y[f.li[q]] -= f.lx[q] * yi;
    const double lki = yi / f.d[i];
    dk -= lki * yi;
    f.li[end] = static_cast<int>(k);
    f.lx[end] = lki;
    ++lcnt[i];
    rowmax = std::max(rowmax, std::abs(yi));
  }
  return dk;
}

// The rank-p correction after a factorization that replaced p pivots: W = Ã⁻¹U, C⁻¹, and the
// inertia change. False if A is singular.
bool correct(long n, const Symbolic& s, Factors& f, int& negative) {
  const int p = f.perturbed;
  for (int j = 0; j < p; ++j) {
    double* col = f.w + j * n;
    std::fill(col, col + n, 0.0);
    col[f.upos[j]] = 1.0;
    ldl_solve(n, s.lp, f.li, f.lx, f.d, col);
  }
  Eigen::MatrixXd c(p, p);
  double scale = 0.0;
  for (int i = 0; i < p; ++i) {
    scale = std::max(scale, 1.0 / std::abs(f.delta[i]));
    for (int j = 0; j < p; ++j)
      c(i, j) = (i == j ? 1.0 / f.delta[i] : 0.0) - f.w[j * n + f.upos[i]];
  }
  c = 0.5 * (c + c.transpose()).eval();
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(c);
  if (eig.info() != Eigen::Success) return false;
  const Eigen::VectorXd& lambda = eig.eigenvalues();
  for (int i = 0; i < p; ++i) {
    if (!(std::abs(lambda[i]) > kSingularC * scale)) return false;
    if (lambda[i] < 0.0) ++negative;
    if (f.delta[i] < 0.0) --negative;
  }
  const Eigen::MatrixXd inv =
      eig.eigenvectors() * lambda.cwiseInverse().asDiagonal() * eig.eigenvectors().transpose();
  for (int i = 0; i < p; ++i)
    for (int j = 0; j < p; ++j) f.cinv[i * p + j] = inv(i, j);
  return true;
}

}  // namespace

long etree(const Csc& a, int* parent, int* lnz, int* work) {
  int* flag = work;
  long nnz_l = 0;
  for (int k = 0; k < a.n; ++k) {
    parent[k] = -1;
    lnz[k] = 0;
    flag[k] = k;
    for (int q = a.p[k]; q < a.p[k + 1]; ++q) {
      int i = a.i[q];
      if (i >= k) continue;
      // Up row k's subtree to the first node already visited.
      for (; flag[i] != k; i = parent[i]) {
        if (parent[i] == -1) parent[i] = k;
        ++lnz[i];
        ++nnz_l;
        flag[i] = k;
      }
    }
  }
  return nnz_l;
}

bool symbolic(const Csc& a, const int* parent, const int* lnz, const Symbolic& s, int* work) {
  const long n = a.n;
  int* flag = work;
  int* pattern = work + n;
  s.lp[0] = 0;
  s.rowptr[0] = 0;
  for (long k = 0; k < n; ++k) {
    s.lp[k + 1] = s.lp[k] + lnz[k];
    const long top = row_pattern(a, parent, k, flag, pattern);
    if (top < 0) return false;
    std::copy(pattern + top, pattern + n, s.rowpat + s.rowptr[k]);
    s.rowptr[k + 1] = s.rowptr[k] + static_cast<int>(n - top);
  }
  return true;
}

Factored factor(const Csc& a, const Symbolic& s, double pivtol, Factors& f, int* work, double* y) {
  const long n = a.n;
  int* lcnt = work;
  for (long k = 0; k < n; ++k) {
    lcnt[k] = 0;
    y[k] = 0.0;
  }
  Factored r;
  int p = 0;
  f.perturbed = 0;
  for (long k = 0; k < n; ++k) {
    double rowmax = 0.0;
    scatter_row(a, k, y, rowmax);
    double dk = eliminate_row(s, f, k, lcnt, y, rowmax);
    if (!std::isfinite(dk)) return {false, static_cast<int>(k), 0};
    if (!(std::abs(dk) > pivtol * rowmax) || dk == 0.0) {
      // Static pivoting: replaced by ±its row's scale, and undone exactly in every solve.
      if (p == kP) return {false, static_cast<int>(k), 0};
      const double replaced = std::copysign(rowmax > 0.0 ? rowmax : 1.0, dk == 0.0 ? 1.0 : dk);
      f.upos[p] = static_cast<int>(k);
      f.delta[p] = replaced - dk;
      ++p;
      dk = replaced;
    }
    f.d[k] = dk;
    if (dk < 0.0) ++r.negative;
  }
  f.perturbed = p;
  if (p > 0 && !correct(n, s, f, r.negative)) return {false, static_cast<int>(n - 1), 0};
  r.rank = static_cast<int>(n);
  return r;
}

void solve(int n, const Symbolic& s, const Factors& f, double* x) {
  const long nn = n;
  const int p = f.perturbed;
  ldl_solve(nn, s.lp, f.li, f.lx, f.d, x);
  if (p == 0) return;
  // Woodbury: A⁻¹b = Ã⁻¹b + W C⁻¹ (Ã⁻¹b)[U].
  double z[kP];
  for (int i = 0; i < p; ++i) {
    double sum = 0.0;
    for (int j = 0; j < p; ++j) sum += f.cinv[i * p + j] * x[f.upos[j]];
    z[i] = sum;
  }
  for (int j = 0; j < p; ++j)
    for (long k = 0; k < nn; ++k) x[k] += f.w[j * nn + k] * z[j];
}

}  // namespace tubeguard::kkt
