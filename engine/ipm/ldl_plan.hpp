// The stage-wise method's factorization: engine/kkt's up-looking LDLᵀ (kkt/ldl.hpp) with its
// bookkeeping done once per pattern. kkt::factor finds, row by row, how far each column of L
// has grown and where the next entry goes; for one pattern that is the same at every
// factorization, so the plan records it, and L's row indices with it, once. What is left is
// kkt::factor's arithmetic in its order: the factors are the same to the bit.
//
// Only the common case is planned: a factorization in which no pivot is replaced. Where
// kkt::factor would replace one (static pivoting) or find A singular, the planned one answers
// false and the caller factors with kkt::factor, which then gives exactly what it always did.
#pragma once

#include <vector>

#include "engine/kkt/ldl.hpp"

namespace tubeguard::ipm {

class LdlPlan {
 public:
  // For a's pattern, after kkt::symbolic gave s; writes f.li, which kkt::factor would write
  // the same.
  void build(const kkt::Csc& a, const kkt::Symbolic& s, kkt::Factors& f);

  // kkt::factor(a, s, pivtol, f, ·, y) when it replaces no pivot: then true, A's negative
  // pivots in `negative`, f.perturbed = 0. False where it would replace one or fail; f and y
  // then hold partial values. y: n doubles, all 0 on entry, and left so on true.
  bool factor(const kkt::Csc& a, const kkt::Symbolic& s, double pivtol, kkt::Factors& f, double* y,
              int& negative) const;

 private:
  // For each entry of L's row patterns (s.rowpat's order): the column's entries above it in L,
  // at li/lx[start, end), and the entry's own place, end.
  std::vector<int> start_, end_;
};

}  // namespace tubeguard::ipm
