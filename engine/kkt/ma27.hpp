// tubeguard's KKT solver: a sparse symmetric indefinite LDLᵀ for the systems Ipopt solves at every
// interior-point iteration, given to Ipopt in-process through the calling convention of HSL's
// MA27 (Ipopt's Ma27TSolverInterface, installed by HSLLoader's LSL_setMA27). No HSL code is used.
//
// The kernel (engine/kkt/ldl.hpp) does the arithmetic; this adapter gives it MA27's routines:
// - analysis (ma27ad), once per sparsity pattern: the ordering, CAMD, SuiteSparse's constrained
//   approximate minimum degree, with the multipliers constrained to come after the primal
//   variables. Ipopt's augmented system is [W + Σ + δw, Jᵀ; J, -δc], and its multipliers are the
//   longest trailing run of indices with no entry among themselves, so they are found from the
//   pattern alone. Eliminating the primal block first keeps the 1×1 pivots of an interior-point
//   KKT matrix (W + Σ is positive on the bounded variables) away from its zero diagonal; within
//   each set CAMD minimises fill (for the controller's stage-wise NLP, a banded Schur
//   complement). Then the kernel's elimination tree, into IKEEP.
// - factorization (ma27bd): the kernel's, in that fixed order, with MA27's pivot tolerance
//   (Ipopt's ma27_pivtol, in CNTL(1)) as the static pivoting's. A singular matrix is reported as
//   MA27 reports it (INFO(1) = 3), so that Ipopt regularizes; the inertia (INFO(15)) is that of
//   the matrix itself. The symbolic part (the permuted matrix's upper triangle by columns, each
//   row's pattern in L) is computed by the first factorization of a pattern and kept in IW with
//   a copy of the inputs it was computed for; later factorizations in that IW reuse it, with the
//   same arithmetic.
// - solve (ma27cd): the kernel's, in the permuted order.
//
// All state lives in the arrays Ipopt hands over (IKEEP after the analysis; IW and A after the
// factorization): no globals, so any number of threads may factor and solve at once.
#pragma once

#include "engine/kkt/ldl.hpp"

namespace tubeguard::kkt {

// MA27's control array sizes, as Ipopt allocates them.
inline constexpr int kIcntl = 30, kCntl = 5, kInfo = 20;

extern "C" {
// MA27's four routines, as far as Ipopt 3.11 uses them. Indices are 1-based (Fortran).
void tubeguard_ma27id(int* icntl, double* cntl);
// Analysis: fills IKEEP (3N) and NSTEPS; INFO(5)/INFO(6) are the real/integer workspace the
// factorization needs.
void tubeguard_ma27ad(int* n, int* nz, const int* irn, const int* icn, int* iw, int* liw,
                      int* ikeep, int* iw1, int* nsteps, int* iflag, int* icntl, double* cntl,
                      int* info, double* ops);
// Factorization of the values in A(1..NZ): INFO(1) is 0, 3 (singular; INFO(2) the rank found),
// -3 / -4 (LIW / LA too small; INFO(2) the size needed); INFO(15) the negative eigenvalues.
void tubeguard_ma27bd(int* n, int* nz, const int* irn, const int* icn, double* a, int* la, int* iw,
                      int* liw, int* ikeep, int* nsteps, int* maxfrt, int* iw1, int* icntl,
                      double* cntl, int* info);
// Solves in place for one right-hand side; W holds MAXFRT (= N) doubles of workspace.
void tubeguard_ma27cd(int* n, double* a, int* la, int* iw, int* liw, double* w, int* maxfrt,
                      double* rhs, int* iw1, int* nsteps, int* icntl, double* cntl);
}

// Makes Ipopt's "ma27" linear solver this one, for every IpoptApplication of the process. Call
// before the first Initialize; calling it again does nothing.
void install();

}  // namespace tubeguard::kkt
