#include "engine/kkt/ma27.hpp"

#include <HSLLoader.h>
#include <camd.h>

#include <algorithm>
#include <climits>
#include <cmath>
#include <cstring>
#include <new>
#include <vector>

#include "engine/kkt/ldl.hpp"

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

// IW after a factorization: a header, then the arrays below in this order. hSymbolic marks the
// symbolic part (everything up to the numeric values: permutation, structure of L, the
// entries' places and each row's pattern) as computed for the inputs copied at its end.
enum Header { hMagic, hSymbolic, hN, hNz, hNnzL, hPerturbed, hSize };

// Where each of the kernel's arrays (engine/kkt/ldl.hpp) lives in IW (ints) and A (doubles),
// from N, NZ and nnz(L).
struct Placement {
  long n, nz, nnz_l;
  // IW: kept for the solves, then scratch of the factorization.
  long perm() const { return hSize; }
  long lp() const { return perm() + n; }
  long li() const { return lp() + n + 1; }
  long upos() const { return li() + nnz_l; }
  long pinv() const { return upos() + kP; }
  long lcnt() const { return pinv() + n; }
  // The permuted upper triangle by columns (the kernel's Csc): column starts, rows, and the
  // index in A of each entry's value.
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
  // A: the values Ipopt writes (left as they are), the same by the Csc's columns, what the
  // solves need, then scratch.
  long ax() const { return nz; }
  long lx() const { return ax() + nz; }
  long d() const { return lx() + nnz_l; }
  long wmat() const { return d() + n; }
  long cinv() const { return wmat() + kP * n; }
  long y() const { return cinv() + static_cast<long>(kP) * kP; }
  long delta() const { return y() + n; }
  long la() const { return delta() + kP; }

  Symbolic symbolic(int* iw) const { return {iw + lp(), iw + rowptr(), iw + rowpat()}; }
  Factors factors(int* iw, double* a) const {
    return {iw + li(), a + lx(), a + d(), iw + upos(), a + delta(), a + wmat(), a + cinv(), 0};
  }
};

bool fits(long v) { return v >= 0 && v <= INT_MAX; }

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

// The entries (1-based triplets of either triangle) as the upper triangle by columns of the
// matrix permuted by perm (a counting sort, in the entries' order): colptr (n + 1), erow and
// eidx (the entries' places in the triplets), with pinv (n) and next (n) for scratch.
void upper_by_columns(long n, long nz, const int* irn, const int* icn, const int* perm, int* pinv,
                      int* next, int* colptr, int* erow, int* eidx) {
  for (long k = 0; k < n; ++k) {
    pinv[perm[k]] = static_cast<int>(k);
    next[k] = 0;
    colptr[k] = 0;
  }
  colptr[n] = 0;
  for (long e = 0; e < nz; ++e) {
    const int i = irn[e] - 1, j = icn[e] - 1;
    if (in_range(i, j, static_cast<int>(n))) ++colptr[std::max(pinv[i], pinv[j]) + 1];
  }
  for (long k = 0; k < n; ++k) colptr[k + 1] += colptr[k];
  for (long e = 0; e < nz; ++e) {
    const int i = irn[e] - 1, j = icn[e] - 1;
    if (!in_range(i, j, static_cast<int>(n))) continue;
    const int col = std::max(pinv[i], pinv[j]);
    const int at = colptr[col] + next[col]++;
    erow[at] = std::min(pinv[i], pinv[j]);
    eidx[at] = static_cast<int>(e);
  }
}

// ma27ad's work: ordering, elimination tree and column counts of L into IKEEP.
int analyse(int n, int nz, const int* irn, const int* icn, int* ikeep, int* info) {
  const Graph g = graph(n, nz, irn, icn);
  double control[CAMD_CONTROL], stats[CAMD_INFO];
  camd_defaults(control);
  const int status = camd_order(n, g.ap.data(), g.ai.data(), ikeep, control, stats, g.sets.data());
  if (status == CAMD_OUT_OF_MEMORY) return kNoMemory;
  if (status != CAMD_OK && status != CAMD_OK_BUT_JUMBLED) return kBadNz;
  const auto un = static_cast<std::size_t>(n), unz = static_cast<std::size_t>(nz);
  std::vector<int> scratch(2 * un), colptr(un + 1), erow(std::max<std::size_t>(unz, 1)),
      eidx(std::max<std::size_t>(unz, 1));
  upper_by_columns(n, nz, irn, icn, ikeep, scratch.data(), scratch.data() + n, colptr.data(),
                   erow.data(), eidx.data());
  const Csc a{n, colptr.data(), erow.data(), nullptr};
  const long nnz_l = etree(a, ikeep + n, ikeep + 2L * n, scratch.data());
  const Placement lay{n, nz, nnz_l};
  if (!fits(lay.liw()) || !fits(lay.la())) return kNoMemory;
  info[4] = static_cast<int>(lay.la());
  info[5] = static_cast<int>(lay.liw());
  return g.out_of_range ? kOutOfRange : kOk;
}

// Whether IW holds the symbolic part for these inputs (see Header), left by an earlier
// factorization: Ipopt keeps IW, and the pattern, for as long as it keeps its structure, so only
// the first factorization computes it. The copied inputs decide, not the header alone: an IW that
// Ipopt reallocated may hold another solver's bytes.
bool have_symbolic(const Placement& lay, const int* irn, const int* icn, const int* iw,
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

// The symbolic part (see Header) into IW: false if IKEEP is not this solver's.
bool symbolic_part(const Placement& lay, const int* irn, const int* icn, int* iw, const int* ikeep,
                   int* iw1) {
  const long n = lay.n;
  int* colptr = iw + lay.colptr();
  std::copy(ikeep, ikeep + n, iw + lay.perm());
  upper_by_columns(n, lay.nz, irn, icn, ikeep, iw + lay.pinv(), iw + lay.lcnt(), colptr,
                   iw + lay.erow(), iw + lay.eidx());
  const Csc a{static_cast<int>(n), colptr, iw + lay.erow(), nullptr};
  if (!symbolic(a, ikeep + n, ikeep + 2 * n, lay.symbolic(iw), iw1)) return false;
  int* in = iw + lay.inputs();
  const auto nz = static_cast<std::size_t>(lay.nz);
  std::copy(irn, irn + nz, in);
  std::copy(icn, icn + nz, in + nz);
  std::copy(ikeep, ikeep + 3 * n, in + 2 * nz);
  return true;
}

// MA27's INFO(1), INFO(2) and INFO(15).
struct Ma27Result {
  int flag = kOk, rank = 0, negative = 0;
};

// ma27bd's work, once the workspace sizes are known to suffice.
Ma27Result factorize(const Placement& lay, const int* irn, const int* icn, double* a, int* iw,
                     const int* ikeep, int* iw1, double pivtol) {
  if (!have_symbolic(lay, irn, icn, iw, ikeep)) {
    iw[hSymbolic] = 0;
    if (!symbolic_part(lay, irn, icn, iw, ikeep, iw1)) return {kMismatch, 0, 0};
    iw[hSymbolic] = kSymbolicMagic;
  }
  const long n = lay.n;
  const int* colptr = iw + lay.colptr();
  const int* eidx = iw + lay.eidx();
  double* ax = a + lay.ax();
  for (int q = 0; q < colptr[n]; ++q) ax[q] = a[eidx[q]];
  const Csc csc{static_cast<int>(n), colptr, iw + lay.erow(), ax};
  Factors f = lay.factors(iw, a);
  const Factored r = kkt::factor(csc, lay.symbolic(iw), pivtol, f, iw + lay.lcnt(), a + lay.y());
  iw[hPerturbed] = f.perturbed;
  if (!r.ok) return {kSingular, r.rank, 0};
  return {kOk, r.rank, r.negative};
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
  const Placement lay{nn, *nz, nnz_l};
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
  const Ma27Result f = factorize(lay, irn, icn, a, iw, ikeep, iw1, pivtol);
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
  const Placement lay{*n, iw[hNz], iw[hNnzL]};
  const long nn = lay.n;
  const int* perm = iw + lay.perm();
  Factors f = lay.factors(iw, a);
  f.perturbed = iw[hPerturbed];
  for (long k = 0; k < nn; ++k) w[k] = rhs[perm[k]];
  solve(*n, lay.symbolic(iw), f, w);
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
