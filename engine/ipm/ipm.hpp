// tubeguard's stage-wise interior-point method ("stagewise"): a primal-dual barrier method for
// the smooth NLP
//     min f(x)   s.t.   g_l <= g(x) <= g_u,   x_l <= x <= x_u
// whose variables and rows fall into stages such that every Jacobian and Hessian entry joins
// stages at most one apart (multiple shooting: stage j's inputs and states meet only stage
// j ± 1's). It takes the problem through Ipopt's callbacks (f, ∇f, g, its Jacobian, the
// Lagrangian's Hessian as triplets) and states it as Ipopt does (Wächter & Biegler 2006):
// an inequality row gets a slack s, g(x) − s = 0 with g_l <= s <= g_u, and every finite bound a
// barrier term.
//
// What it implements:
// - Newton steps on the primal-dual system of the barrier problem, with the exact Hessian. The
//   bound multipliers and the slacks are eliminated, so the matrix is
//       [ W + Σ_x + δ_w I    J_Eᵀ      J_Iᵀ          ]
//       [ J_E                −δ_c I                  ]
//       [ J_I                          −Σ_s⁻¹ − δ_c I ]
//   over the variables and the rows, ordered stage by stage (each stage's variables, then its
//   rows). In that order the matrix is block tridiagonal and its LDLᵀ (engine/kkt's kernel,
//   whose static pivots are corrected exactly, its bookkeeping planned once per pattern by
//   ldl_plan.hpp) fills only within neighbouring stages: the elimination a Riccati recursion
//   performs, at O(N) cost. An inequality row stays in the matrix rather than being condensed
//   into W as J_Iᵀ Σ_s J_I: Σ_s grows without bound at an active row, and −Σ_s⁻¹ tends to 0
//   there instead. Each solve is refined against the matrix
//   while its residual is above 1e-10 of the right-hand side's.
// - The inertia kept right as Ipopt keeps it: the factorization must have exactly as many
//   negative pivots as rows (Sylvester's law on LDLᵀ; engine/kkt counts them, static pivots
//   included, by Haynsworth's theorem). If not, δ_w grows (1e-4 at first, then the last value
//   / 3, ×8 per retry) until it does; a singular matrix also gets δ_c = 1e-8 μ^¼.
// - The barrier parameter as Ipopt's adaptive strategy sets it, in two modes. Free mode:
//   Mehrotra's predictor-corrector, an affine step (μ = 0), then μ = σ·(the mean
//   complementarity), σ = (μ_aff / μ)³, at most a tenfold decrease an iteration (superlinear
//   near the end, μ^1.5), and the corrector with the affine step's second-order term, both
//   solved with one factorization. It lasts while the scaled error falls below 0.9999 times one
//   of the last four free iterations' (Ipopt's kkt-error globalization). Then fixed mode, for
//   the rest of the solve: μ = 0.8·(the mean complementarity), held until the barrier problem
//   is solved to 10μ and then lowered to max(tol/10, min(0.2μ, μ^1.5)) (Ipopt's monotone rule).
//   Far from the solution, or when an attack changes which soft bounds are active, Mehrotra's
//   μ falls faster than the infeasibility and jams the iterates at their bounds; a fixed μ
//   lets them leave.
// - A backtracking line search after the fraction-to-the-boundary rule (τ = max(0.99, 1 − μ)).
//   Free mode takes a trial point if it decreases the ℓ1 exact-penalty merit function
//   φ(x, s) = f − μ Σ log(distance to the bounds) + ν ‖c‖₁ enough (Armijo; ν above the step's
//   multipliers), or if it passes Ipopt's filter conditions against the iterate (enough
//   decrease of ‖c‖₁ or of the barrier function; where the switching condition holds near
//   feasibility, Armijo on the barrier function). Fixed mode takes Ipopt's filter line search:
//   the same conditions, and acceptable to the filter of the iterations since μ last changed
//   (augmented after each step that was not an Armijo step). A rejected full step gets Ipopt's
//   second-order correction. Bound multipliers take their own step length. A free step that
//   finds no point switches to fixed mode at the same iterate.
// - Instead of Ipopt's restoration phase, fresh starts within what is left of the budget
//   (Result::restarts). A start whose line search finds no point, or that crawls (in fixed
//   mode, five steps in a row under 1% or ten under 2%; ten under 2% in free mode switch it to
//   fixed mode, however steadily the error falls), gives way to the next: a cold start from
//   the caller's x with σ from Ipopt's quality-function oracle (the step for σ is the affine
//   step plus σ times a centering step; a golden-section search over [1e-6, 100] picks the σ
//   whose step best reduces a linear model of the error), which can raise μ above the mean
//   complementarity and so re-centre iterates jammed at their bounds; then, where the first
//   start was warm, a cold one with Mehrotra's σ, which does not give way.
//   The oracle costs a third solve and ~100 k instructions an iteration, so it is the rescue,
//   not the rule: as the rule it took fewer iterations but made the campaigns 20% slower.
// - Soft constraints as the problem states them (slack variables with bounds and a cost): the
//   method needs nothing of its own for them.
// - A warm start from the caller's primal and dual point (pushed inside the bounds by
//   warm_bound_push), and an iteration budget: with max_iter small it is a real-time iteration
//   scheme whose work per solve is fixed.
// - The objective scaled as Ipopt's gradient-based scaling does (the largest gradient entry at
//   the start at most 100), so that tol means what Ipopt's tol does.
//
// Deterministic: the same problem and start give the same bytes. Nothing allocates once a
// Solver has solved a problem of the same structure.
#pragma once

#include <memory>
#include <vector>

namespace tubeguard::ipm {

// Beyond Ipopt's nlp_{lower,upper}_bound_inf: no bound.
inline constexpr double kInf = 1e19;

struct Sizes {
  int n = 0, m = 0;
  int nnz_jac = 0;   // Jacobian entries
  int nnz_hess = 0;  // the Hessian's lower triangle
};

// The problem, with Ipopt's TNLP callbacks (IpTNLP.hpp) under their own names. Every call
// answers false if it cannot evaluate at x (the line search then backs off).
class Problem {
 public:
  virtual ~Problem() = default;
  virtual Sizes sizes() = 0;
  virtual void bounds(double* x_l, double* x_u, double* g_l, double* g_u) = 0;
  // Stage of each variable (n) and each row (m), from 0. The method checks the stages join.
  virtual void stages(int* var_stage, int* row_stage) = 0;
  virtual void jacobian_structure(int* row, int* col) = 0;
  virtual void hessian_structure(int* row, int* col) = 0;  // lower triangle: row >= col
  virtual bool f(const double* x, bool new_x, double& value) = 0;
  virtual bool grad_f(const double* x, bool new_x, double* g) = 0;
  virtual bool g(const double* x, bool new_x, double* g) = 0;
  virtual bool jacobian(const double* x, bool new_x, double* val) = 0;
  virtual bool hessian(const double* x, bool new_x, double sigma, const double* lambda,
                       double* val) = 0;
  // Once before each iteration: false stops the solve (Status::stopped).
  virtual bool between_iterations() { return true; }
};

struct Options {
  int max_iter = 100;
  double tol = 1e-6;              // the scaled KKT error, as Ipopt's tol
  bool warm = false;              // start from the given multipliers too
  double mu_init = 1e-5;          // warm start: the largest barrier parameter
  double bound_push = 1e-2;       // cold start: how far inside its bounds a variable starts
  double warm_bound_push = 1e-9;  // warm start: the same, relative
  // Ipopt's acceptable termination: this many iterations in a row with the error at most
  // acceptable_tol end the solve (where rounding floors the error above a tight tol).
  double acceptable_tol = 1e-6;
  int acceptable_iter = 15;
};

enum class Status {
  solved,      // to tol
  acceptable,  // to acceptable_tol, acceptable_iter iterations in a row
  max_iter,    // the budget spent: the point reached (a real-time iteration's answer)
  stopped,     // between_iterations answered false
  failed,      // no step (the line search or the inertia correction gave up)
  eval_error,  // a callback failed at the start
  structure,   // the stages do not join as the method needs
};

// A point of the primal-dual space, Ipopt's layout: x, the bound multipliers z_l, z_u >= 0
// (n each) and the rows' multipliers lambda (m), with ∇f + Jᵀλ − z_l + z_u = 0 at a solution.
struct Point {
  std::vector<double> x, z_l, z_u, lambda;
};

struct Result {
  Status status = Status::failed;
  int iterations = 0;
  double objective = 0.0;   // unscaled
  double kkt_error = 0.0;   // the scaled error at the point returned
  int regularizations = 0;  // factorizations retried with a larger δ_w
  int backtracks = 0;       // line-search halvings
  int restarts = 0;         // a warm start that found no step, started again cold
};

class Solver {
 public:
  Solver();
  ~Solver();
  Solver(const Solver&) = delete;
  Solver& operator=(const Solver&) = delete;

  // Solves p from pt (x always; z_l, z_u, lambda when o.warm) and leaves the point reached in
  // pt, whatever the status. The structure is analysed again only when p's sizes or patterns
  // change.
  Result solve(Problem& p, const Options& o, Point& pt);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

const char* status_name(Status s);

}  // namespace tubeguard::ipm
