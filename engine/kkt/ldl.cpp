#include "engine/kkt/ldl.hpp"

#include <HSLLoader.h>
#include <camd.h>

#include <Eigen/Dense>
#include <algorithm>
#include <climits>
#include <cmath>
#include <cstring>
#include <new>
#include <vector>

namespace tubeguard::kkt {
namespace {

static_assert(sizeof(ipfint) == sizeof(int), "Ipopt's Fortran integer is not an int");

constexpr int kMagic = 0x6b6b7431;
constexpr int kSymbolicMagic = 0x6b6b7432;
constexpr int kP = kMaxPerturbed;

// MA27's answers, as Ipopt reads them.
constexpr int kOk = 0, kOutOfRange = 1, kSingular = 3;
constexpr int kBadN = -1, kBadNz = -2, kLiwSmall = -3, kLaSmall = -4, kNoMemory = -7;
constexpr int kMismatch = -8;  // IKEEP, IW or A do not come from this solver's earlier calls

// C's smallest eigenvalue below this fraction of its scale (1/|Δ|) means A is singular.
constexpr double kSingularC = 1e-12;

// IW after a factorization: a header, then the arrays below in this order. hSymbolic marks the
// symbolic part (everything up to the numeric values: permutation, structure of L, the
// entries' places and each row's pattern) as computed for the inputs copied at its end.
enum Header { hMagic, hSymbolic, hN, hNz, hNnzL, hPerturbed, hSize };

// Where each array lives in IW (ints) and A (doubles), from N, NZ and nnz(L).
struct Layout {
  long n, nz, nnz_l;
  // IW: kept for the solves, then scratch of the factorization.
  long perm() const { return hSize; }
  long lp() const { return perm() + n; }
  long li() const { return lp() + n + 1; }
  long upos() const { return li() + nnz_l; }
  long pinv() const { return upos() + kP; }
  long lcnt() const { return pinv() + n; }
  long colptr() const { return lcnt() + n; }
  long erow() const { return colptr() + n + 1; }
  long eidx() const { return erow() + nz; }
  // Row k of L's pattern, in the order the up-looking update visits it, at rowpat[rowptr[k]..).
  long rowptr() const { return eidx() + nz; }
  long rowpat() const { return rowptr() + n + 1; }
  // The inputs the symbolic part was computed for: IRN, ICN and IKEEP.
  long inputs() const { return rowpat() + nnz_l; }
  long inputs_size() const { return 2 * nz + 3 * n; }
  long liw() const { return inputs() + inputs_size(); }
  // A: the values Ipopt writes (left as they are), then what the solves need, then scratch.
  long lx() const { return nz; }
  long d() const { return lx() + nnz_l; }
  long wmat() const { return d() + n; }
  long cinv() const { return wmat() + kP * n; }
  long y() const { return cinv() + static_cast<long>(kP) * kP; }
  long delta() const { return y() + n; }
  long la() const { return delta() + kP; }
};

bool fits(long v) { return v >= 0 && v <= INT_MAX; }

// Solves Ã x = b in place, in the permuted order, with L unit lower (by columns) and D.
void ldl_solve(long n, const int* lp, const int* li, const double* lx, const double* d, double* x) {
  for (long j = 0; j < n; ++j) {
    const double xj = x[j];
    if (xj != 0.0)
      for (int p = lp[j]; p < lp[j + 1]; ++p) x[li[p]] -= lx[p] * xj;
  }
  for (long j = 0; j < n; ++j) x[j] /= d[j];
  for (long j = n - 1; j >= 0; --j) {
    double xj = x[j];
    for (int p = lp[j]; p < lp[j + 1]; ++p) xj -= lx[p] * x[li[p]];
    x[j] = xj;
  }
}

bool in_range(int i, int j, int n) { return i >= 0 && j >= 0 && i < n && j < n; }

// The symmetric pattern without its diagonal, by columns (both triangles), as CAMD takes it.
// Also the primal/multiplier split for CAMD: the multipliers are the indices above the largest
// smaller end of an off-diagonal entry (no entry joins two of them); sets[i] is 1 for them.
struct Graph {
  std::vector<int> ap, ai, sets;
  bool out_of_range = false;
};

Graph graph(int n, int nz, const int* irn, const int* icn) {
  const auto un = static_cast<std::size_t>(n);
  Graph g;
  g.ap.assign(un + 1, 0);
  int last = -1;
  for (int e = 0; e < nz; ++e) {
    const int i = irn[e] - 1, j = icn[e] - 1;
    if (!in_range(i, j, n)) g.out_of_range = true;
    if (!in_range(i, j, n) || i == j) continue;
    ++g.ap[static_cast<std::size_t>(i) + 1];
    ++g.ap[static_cast<std::size_t>(j) + 1];
    last = std::max(last, std::min(i, j));
  }
  g.sets.assign(un, 0);
  for (int i = last + 1; i < n; ++i) g.sets[static_cast<std::size_t>(i)] = 1;
  for (std::size_t i = 0; i < un; ++i) g.ap[i + 1] += g.ap[i];
  g.ai.resize(static_cast<std::size_t>(std::max(g.ap[un], 1)));  // CAMD refuses a null Ai
  std::vector<int> next(g.ap.begin(), g.ap.end() - 1);
  for (int e = 0; e < nz; ++e) {
    const int i = irn[e] - 1, j = icn[e] - 1;
    if (!in_range(i, j, n) || i == j) continue;
    g.ai[static_cast<std::size_t>(next[static_cast<std::size_t>(j)]++)] = i;
    g.ai[static_cast<std::size_t>(next[static_cast<std::size_t>(i)]++)] = j;
  }
  return g;
}

// Elimination tree and row counts of L for the permuted matrix (Liu's algorithm, walking each
// row's subtree up to the first node already visited); returns nnz(L).
long elimination_tree(int n, const Graph& g, const int* perm, int* parent, int* count) {
  const auto un = static_cast<std::size_t>(n);
  std::vector<int> pinv(un), flag(un);
  for (int k = 0; k < n; ++k) pinv[static_cast<std::size_t>(perm[k])] = k;
  long nnz_l = 0;
  for (int k = 0; k < n; ++k) {
    parent[k] = -1;
    count[k] = 0;
    flag[static_cast<std::size_t>(k)] = k;
    const auto col = static_cast<std::size_t>(perm[k]);
    for (int p = g.ap[col]; p < g.ap[col + 1]; ++p) {
      int i = pinv[static_cast<std::size_t>(g.ai[static_cast<std::size_t>(p)])];
      if (i >= k) continue;
      for (; flag[static_cast<std::size_t>(i)] != k; i = parent[i]) {
        if (parent[i] == -1) parent[i] = k;
        ++count[i];
        ++nnz_l;
        flag[static_cast<std::size_t>(i)] = k;
      }
    }
  }
  return nnz_l;
}

// ma27ad's work: ordering, elimination tree and column counts of L into IKEEP.
int analyse(int n, int nz, const int* irn, const int* icn, int* ikeep, int* info) {
  const Graph g = graph(n, nz, irn, icn);
  double control[CAMD_CONTROL], stats[CAMD_INFO];
  camd_defaults(control);
  const int status = camd_order(n, g.ap.data(), g.ai.data(), ikeep, control, stats, g.sets.data());
  if (status == CAMD_OUT_OF_MEMORY) return kNoMemory;
  if (status != CAMD_OK && status != CAMD_OK_BUT_JUMBLED) return kBadNz;
  const long nnz_l = elimination_tree(n, g, ikeep, ikeep + n, ikeep + 2L * n);
  const Layout lay{n, nz, nnz_l};
  if (!fits(lay.liw()) || !fits(lay.la())) return kNoMemory;
  info[4] = static_cast<int>(lay.la());
  info[5] = static_cast<int>(lay.liw());
  return g.out_of_range ? kOutOfRange : kOk;
}

// The rank-p correction after a factorization that replaced p pivots: W = Ã⁻¹U, C⁻¹, and the
// inertia change. False if A is singular.
bool correct(const Layout& lay, int p, const int* iw, double* a, int& negative) {
  const long n = lay.n;
  const int* lp = iw + lay.lp();
  const int* li = iw + lay.li();
  const int* upos = iw + lay.upos();
  const double* lx = a + lay.lx();
  const double* d = a + lay.d();
  double* w = a + lay.wmat();
  const double* delta = a + lay.delta();
  for (int j = 0; j < p; ++j) {
    double* col = w + j * n;
    std::fill(col, col + n, 0.0);
    col[upos[j]] = 1.0;
    ldl_solve(n, lp, li, lx, d, col);
  }
  Eigen::MatrixXd c(p, p);
  double scale = 0.0;
  for (int i = 0; i < p; ++i) {
    scale = std::max(scale, 1.0 / std::abs(delta[i]));
    for (int j = 0; j < p; ++j) c(i, j) = (i == j ? 1.0 / delta[i] : 0.0) - w[j * n + upos[i]];
  }
  c = 0.5 * (c + c.transpose()).eval();
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(c);
  if (eig.info() != Eigen::Success) return false;
  const Eigen::VectorXd& lambda = eig.eigenvalues();
  for (int i = 0; i < p; ++i) {
    if (!(std::abs(lambda[i]) > kSingularC * scale)) return false;
    if (lambda[i] < 0.0) ++negative;
    if (delta[i] < 0.0) --negative;
  }
  const Eigen::MatrixXd inv =
      eig.eigenvectors() * lambda.cwiseInverse().asDiagonal() * eig.eigenvectors().transpose();
  double* cinv = a + lay.cinv();
  for (int i = 0; i < p; ++i)
    for (int j = 0; j < p; ++j) cinv[i * p + j] = inv(i, j);
  return true;
}

struct Factored {
  int flag = kOk, rank = 0, negative = 0;
};

// The arrays of one factorization, over IW, A and IW1 as the layout places them.
struct Work {
  Work(const Layout& lay, double* a, int* iw, const int* ikeep, int* iw1)
      : n(lay.n),
        a(a),
        parent(ikeep + lay.n),
        count(ikeep + 2 * lay.n),
        perm(iw + lay.perm()),
        lp(iw + lay.lp()),
        li(iw + lay.li()),
        upos(iw + lay.upos()),
        pinv(iw + lay.pinv()),
        lcnt(iw + lay.lcnt()),
        colptr(iw + lay.colptr()),
        erow(iw + lay.erow()),
        eidx(iw + lay.eidx()),
        rowptr(iw + lay.rowptr()),
        rowpat(iw + lay.rowpat()),
        flag(iw1),
        pattern(iw1 + lay.n),
        lx(a + lay.lx()),
        d(a + lay.d()),
        y(a + lay.y()),
        delta(a + lay.delta()) {}
  long n;
  const double* a;
  const int *parent, *count;
  int *perm, *lp, *li, *upos, *pinv, *lcnt, *colptr, *erow, *eidx, *rowptr, *rowpat, *flag,
      *pattern;
  double *lx, *d, *y, *delta;
};

// The permutation, L's column starts, and the entries by column of the permuted upper triangle
// (a counting sort; duplicates are summed when scattered).
void prepare(Work& w, const int* perm_in, long nz, const int* irn, const int* icn) {
  const long n = w.n;
  std::copy(perm_in, perm_in + n, w.perm);
  w.lp[0] = 0;
  for (long k = 0; k < n; ++k) {
    w.pinv[w.perm[k]] = static_cast<int>(k);
    w.lp[k + 1] = w.lp[k] + w.count[k];
    w.lcnt[k] = 0;
    w.colptr[k] = 0;
  }
  w.colptr[n] = 0;
  for (long e = 0; e < nz; ++e) {
    const int i = irn[e] - 1, j = icn[e] - 1;
    if (in_range(i, j, static_cast<int>(n))) ++w.colptr[std::max(w.pinv[i], w.pinv[j]) + 1];
  }
  for (long k = 0; k < n; ++k) w.colptr[k + 1] += w.colptr[k];
  for (long e = 0; e < nz; ++e) {
    const int i = irn[e] - 1, j = icn[e] - 1;
    if (!in_range(i, j, static_cast<int>(n))) continue;
    const int col = std::max(w.pinv[i], w.pinv[j]);
    const int at = w.colptr[col] + w.lcnt[col]++;
    w.erow[at] = std::min(w.pinv[i], w.pinv[j]);
    w.eidx[at] = static_cast<int>(e);
  }
  std::fill(w.lcnt, w.lcnt + n, 0);
}

// The nonzero pattern of row k of L, in topological order, at pattern[top..n), from the column
// k of the permuted upper triangle. Returns top, or -1 if the elimination tree does not lead to
// k (IKEEP is not this solver's).
long row_pattern(Work& w, long k) {
  long top = w.n;
  w.flag[k] = static_cast<int>(k);
  for (int q = w.colptr[k]; q < w.colptr[k + 1]; ++q) {
    int i = w.erow[q];
    long len = 0;
    for (; i < 0 || w.flag[i] != k; i = w.parent[i]) {
      if (i < 0) return -1;
      w.pattern[len++] = i;
      w.flag[i] = static_cast<int>(k);
    }
    while (len > 0) w.pattern[--top] = w.pattern[--len];
  }
  return top;
}

// The symbolic part of the factorization (see Header): false if IKEEP is not this solver's.
bool symbolic(Work& w, const int* ikeep, long nz, const int* irn, const int* icn) {
  prepare(w, ikeep, nz, irn, icn);
  w.rowptr[0] = 0;
  for (long k = 0; k < w.n; ++k) {
    const long top = row_pattern(w, k);
    if (top < 0) return false;
    std::copy(w.pattern + top, w.pattern + w.n, w.rowpat + w.rowptr[k]);
    w.rowptr[k + 1] = w.rowptr[k] + static_cast<int>(w.n - top);
  }
  return true;
}

// Scatters column k of the permuted upper triangle into y; `rowmax` gets the largest entry.
void scatter_row(Work& w, long k, double& rowmax) {
  for (int q = w.colptr[k]; q < w.colptr[k + 1]; ++q) {
    const double v = w.a[w.eidx[q]];
    w.y[w.erow[q]] += v;
    rowmax = std::max(rowmax, std::abs(v));
  }
}

// Row k of L and the pivot d_k, by the up-looking update over row k's pattern.
double eliminate_row(Work& w, long k, double& rowmax) {
  double dk = w.y[k];
  w.y[k] = 0.0;
  for (int t = w.rowptr[k]; t < w.rowptr[k + 1]; ++t) {
    const int i = w.rowpat[t];
    const double yi = w.y[i];
    w.y[i] = 0.0;
    const int end = w.lp[i] + w.lcnt[i];
    for (int q = w.lp[i]; q < end; ++q) w.y[w.li[q]] -= w.lx[q] * yi;
    const double lki = yi / w.d[i];
    dk -= lki * yi;
    w.li[end] = static_cast<int>(k);
    w.lx[end] = lki;
    ++w.lcnt[i];
    rowmax = std::max(rowmax, std::abs(yi));
  }
  return dk;
}

// Whether IW holds the symbolic part for these inputs (see Header), left by an earlier
// factorization: Ipopt keeps IW, and the pattern, for as long as it keeps its structure, so only
// the first factorization computes it. The copied inputs decide, not the header alone: an IW that
// Ipopt reallocated may hold another solver's bytes.
bool have_symbolic(const Layout& lay, const int* irn, const int* icn, const int* iw,
                   const int* ikeep) {
  if (iw[hSymbolic] != kSymbolicMagic || iw[hN] != lay.n || iw[hNz] != lay.nz ||
      iw[hNnzL] != lay.nnz_l)
    return false;
  const int* in = iw + lay.inputs();
  const auto nz = static_cast<std::size_t>(lay.nz), n = static_cast<std::size_t>(lay.n);
  return std::memcmp(in, irn, nz * sizeof(int)) == 0 &&
         std::memcmp(in + nz, icn, nz * sizeof(int)) == 0 &&
         std::memcmp(in + 2 * nz, ikeep, 3 * n * sizeof(int)) == 0;
}

// ma27bd's work, once the workspace sizes are known to suffice.
Factored factor(const Layout& lay, const int* irn, const int* icn, double* a, int* iw,
                const int* ikeep, int* iw1, double pivtol) {
  Work w(lay, a, iw, ikeep, iw1);
  if (!have_symbolic(lay, irn, icn, iw, ikeep)) {
    iw[hSymbolic] = 0;
    if (!symbolic(w, ikeep, lay.nz, irn, icn)) return {kMismatch, 0, 0};
    int* in = iw + lay.inputs();
    const auto nz = static_cast<std::size_t>(lay.nz);
    std::copy(irn, irn + nz, in);
    std::copy(icn, icn + nz, in + nz);
    std::copy(ikeep, ikeep + 3 * lay.n, in + 2 * nz);
    iw[hSymbolic] = kSymbolicMagic;
  }
  for (long k = 0; k < w.n; ++k) {
    w.lcnt[k] = 0;
    w.y[k] = 0.0;
  }
  Factored f;
  int p = 0;
  for (long k = 0; k < w.n; ++k) {
    double rowmax = 0.0;
    scatter_row(w, k, rowmax);
    double dk = eliminate_row(w, k, rowmax);
    if (!std::isfinite(dk)) return {kSingular, static_cast<int>(k), 0};
    if (!(std::abs(dk) > pivtol * rowmax) || dk == 0.0) {
      // Static pivoting: replaced by ±its row's scale, and undone exactly in every solve.
      if (p == kP) return {kSingular, static_cast<int>(k), 0};
      const double replaced = std::copysign(rowmax > 0.0 ? rowmax : 1.0, dk == 0.0 ? 1.0 : dk);
      w.upos[p] = static_cast<int>(k);
      w.delta[p] = replaced - dk;
      ++p;
      dk = replaced;
    }
    w.d[k] = dk;
    if (dk < 0.0) ++f.negative;
  }
  iw[hPerturbed] = p;
  if (p > 0 && !correct(lay, p, iw, a, f.negative))
    return {kSingular, static_cast<int>(w.n - 1), 0};
  f.rank = static_cast<int>(w.n);
  return f;
}

}  // namespace

extern "C" {

void tubeguard_ma27id(int* icntl, double* cntl) {
  std::fill(icntl, icntl + kIcntl, 0);
  std::fill(cntl, cntl + kCntl, 0.0);
  cntl[0] = 1e-8;
}

void tubeguard_ma27ad(int* n, int* nz, const int* irn, const int* icn, int* /*iw*/, int* /*liw*/,
                      int* ikeep, int* /*iw1*/, int* nsteps, int* /*iflag*/, int* /*icntl*/,
                      double* /*cntl*/, int* info, double* ops) {
  std::fill(info, info + kInfo, 0);
  *ops = 0.0;
  if (*n < 1) {
    info[0] = kBadN;
    return;
  }
  if (*nz < 0) {
    info[0] = kBadNz;
    return;
  }
  try {
    info[0] = analyse(*n, *nz, irn, icn, ikeep, info);
  } catch (const std::bad_alloc&) {
    info[0] = kNoMemory;
  }
  *nsteps = 1;  // the solves need no integer workspace
  if (info[0] < 0) return;
  double flops = 0.0;
  for (long k = 0; k < *n; ++k) flops += std::pow(static_cast<double>(ikeep[2L * *n + k]), 2);
  *ops = flops;
}

void tubeguard_ma27bd(int* n, int* nz, const int* irn, const int* icn, double* a, int* la, int* iw,
                      int* liw, int* ikeep, int* /*nsteps*/, int* maxfrt, int* iw1, int* /*icntl*/,
                      double* cntl, int* info) {
  std::fill(info, info + kInfo, 0);
  const long nn = *n;
  long nnz_l = 0;
  for (long k = 0; k < nn; ++k) {
    if (ikeep[2 * nn + k] < 0) {
      info[0] = kMismatch;
      return;
    }
    nnz_l += ikeep[2 * nn + k];
  }
  const Layout lay{nn, *nz, nnz_l};
  if (!fits(lay.liw()) || !fits(lay.la())) {
    info[0] = kNoMemory;
    return;
  }
  if (*liw < lay.liw()) {
    info[0] = kLiwSmall;
    info[1] = static_cast<int>(lay.liw());
    return;
  }
  if (*la < lay.la()) {
    info[0] = kLaSmall;
    info[1] = static_cast<int>(lay.la());
    return;
  }
  iw[hMagic] = 0;  // valid only once this factorization has succeeded
  iw[hPerturbed] = 0;
  const double pivtol = std::isfinite(cntl[0]) ? std::clamp(cntl[0], 0.0, 0.5) : 1e-8;
  const Factored f = factor(lay, irn, icn, a, iw, ikeep, iw1, pivtol);
  iw[hN] = *n;
  iw[hNz] = *nz;
  iw[hNnzL] = static_cast<int>(nnz_l);
  info[0] = f.flag;
  info[1] = f.rank;
  info[14] = f.negative;
  *maxfrt = *n;
  if (f.flag == kOk) iw[hMagic] = kMagic;
}

void tubeguard_ma27cd(int* n, double* a, int* /*la*/, int* iw, int* /*liw*/, double* w, int* maxfrt,
                      double* rhs, int* /*iw1*/, int* /*nsteps*/, int* /*icntl*/,
                      double* /*cntl*/) {
  // Without a successful factorization there is nothing to solve with: the right-hand side
  // is left as it is (MA27 has no error return here; Ipopt's residual test sees it).
  if (iw[hMagic] != kMagic || iw[hN] != *n || *maxfrt < *n) return;
  const Layout lay{*n, iw[hNz], iw[hNnzL]};
  const long nn = lay.n;
  const int p = iw[hPerturbed];
  const int* perm = iw + lay.perm();
  for (long k = 0; k < nn; ++k) w[k] = rhs[perm[k]];
  ldl_solve(nn, iw + lay.lp(), iw + lay.li(), a + lay.lx(), a + lay.d(), w);
  if (p > 0) {
    // Woodbury: A⁻¹b = Ã⁻¹b + W C⁻¹ (Ã⁻¹b)[U].
    const int* upos = iw + lay.upos();
    const double* wm = a + lay.wmat();
    const double* cinv = a + lay.cinv();
    double z[kP];
    for (int i = 0; i < p; ++i) {
      double s = 0.0;
      for (int j = 0; j < p; ++j) s += cinv[i * p + j] * w[upos[j]];
      z[i] = s;
    }
    for (int j = 0; j < p; ++j)
      for (long k = 0; k < nn; ++k) w[k] += wm[j * nn + k] * z[j];
  }
  for (long k = 0; k < nn; ++k) rhs[perm[k]] = w[k];
}

}  // extern "C"

void install() {
  // A function-local static: initialized once, and thread-safe, without a lock of our own.
  [[maybe_unused]] static const bool installed = [] {
    LSL_setMA27(&tubeguard_ma27ad, &tubeguard_ma27bd, &tubeguard_ma27cd, &tubeguard_ma27id);
    return true;
  }();
}

}  // namespace tubeguard::kkt
