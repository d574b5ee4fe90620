// The kernel of tubeguard's KKT solver: a sparse LDLᵀ of a symmetric indefinite matrix, with
// static pivoting undone exactly by Woodbury's formula. In the manner of QDLDL (qdldl.h): the
// matrix is its upper triangle by columns (CSC), already in the order it is eliminated in, and
// every array is the caller's, of the size given, so that one workspace serves any number of
// factorizations and nothing here allocates but the p × p correction. engine/kkt/ma27.hpp gives
// it to Ipopt.
//
// For an n × n matrix A whose factor L has nnz(L) entries below its diagonal:
// - etree: the elimination tree and L's column counts (Liu's algorithm), once per pattern;
// - symbolic: L's column starts and each row's pattern in the order the up-looking update visits
//   it, once per pattern;
// - factor: up-looking LDLᵀ, with static pivoting. A pivot smaller than pivtol times the largest
//   entry of its row is replaced by ±that entry. The factored matrix is then Ã = A + UΔUᵀ, a
//   change of rank p (at most kMaxPerturbed), and the factorization ends with the correction:
//   W = Ã⁻¹U and the inverse of the p × p matrix C = Δ⁻¹ − UᵀW. The inertia reported is that of
//   A itself, by Haynsworth's theorem: In(A) = In(Ã) + In(C) − In(Δ). An A that is singular (a
//   pivot not finite, more than kMaxPerturbed pivots replaced, or C singular) is reported so;
// - solve: A⁻¹b as the two triangular solves, the diagonal and, by Woodbury's formula,
//   A⁻¹b = Ã⁻¹b + W C⁻¹ (Ã⁻¹b)[U].
#pragma once

#include <algorithm>
#include <cmath>

namespace tubeguard::kkt {

// Most pivots one factorization replaces; a matrix that needs more is reported singular.
inline constexpr int kMaxPerturbed = 16;

// The upper triangle of a symmetric n × n matrix by columns, 0-based: column j's entries are at
// p[j]..p[j+1]), rows i (at most j) and values x. Duplicates are summed, in the order they stand.
struct Csc {
  int n = 0;
  const int* p = nullptr;     // n + 1
  const int* i = nullptr;     // p[n]
  const double* x = nullptr;  // p[n]; read by factor only
};

// Scatters column k of a into y; `rowmax` gets the largest entry. The first phase of a row's
// elimination, for factor and for its planned form in engine/ipm.
inline void scatter_row(const Csc& a, long k, double* y, double& rowmax) {
  for (int q = a.p[k]; q < a.p[k + 1]; ++q) {
    const double v = a.x[q];
    y[a.i[q]] += v;
    rowmax = std::max(rowmax, std::abs(v));
  }
}

// L's structure, from symbolic.
struct Symbolic {
  int* lp = nullptr;      // n + 1: column k of L at li/lx[lp[k]..lp[k+1])
  int* rowptr = nullptr;  // n + 1: row k of L's pattern at rowpat[rowptr[k]..rowptr[k+1])
  int* rowpat = nullptr;  // nnz(L)
};

// The factors, from factor.
struct Factors {
  int* li = nullptr;        // nnz(L): rows of L's entries (L unit lower, by columns)
  double* lx = nullptr;     // nnz(L): their values
  double* d = nullptr;      // n: D
  int* upos = nullptr;      // kMaxPerturbed: the replaced pivots
  double* delta = nullptr;  // kMaxPerturbed: Δ, by how much each was changed
  double* w = nullptr;      // kMaxPerturbed · n: W, column by column
  double* cinv = nullptr;   // kMaxPerturbed²: C⁻¹, p × p by rows
  int perturbed = 0;        // p
};

struct Factored {
  bool ok = true;    // false: A is singular
  int rank = 0;      // n, or where a singular A was found (MA27's INFO(2))
  int negative = 0;  // A's negative eigenvalues
};

// parent[k] (-1 at a root) and lnz[k], the entries of L's column k; returns nnz(L). work: n ints.
long etree(const Csc& a, int* parent, int* lnz, int* work);

// L's structure for the tree of a (parent, lnz). False if the tree is not a's (a row's path
// does not lead to it). work: 2n ints.
bool symbolic(const Csc& a, const int* parent, const int* lnz, const Symbolic& s, int* work);

// Factors a with the structure s; pivtol as above. work: n ints and y, n doubles.
Factored factor(const Csc& a, const Symbolic& s, double pivtol, Factors& f, int* work, double* y);

// x := A⁻¹x (n values), from a successful factor.
void solve(int n, const Symbolic& s, const Factors& f, double* x);

}  // namespace tubeguard::kkt
