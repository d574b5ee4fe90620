// The NLP Ipopt solves at every sample, private to the controller: one TNLP whose callbacks
// stand in the order Ipopt calls them (as Ipopt's hs071 example), over the variables and rows
// that Nmpc::Layout (nlp_layout.hpp) places.
#pragma once

#include <IpTNLP.hpp>

#include <atomic>
#include <functional>
#include <vector>

#include "engine/controller.hpp"
#include "engine/ipopt_mirror.hpp"
#include "engine/nlp_layout.hpp"

namespace tubeguard::engine {

class Nmpc::Nlp final : public Ipopt::TNLP {
 public:
  using Index = Ipopt::Index;
  using Number = Ipopt::Number;

  Nlp(const Plant& plant, const ControllerConfig& config, const std::vector<double>& u_ss)
      : plant_(plant), config_(config), u_ss_(u_ss) {}

  Layout layout;
  const double* x0 = nullptr;    // nx
  const double* refs = nullptr;  // (N-1) x ny, when the tube is active
  // Starting point and, on output, the solution (primal, bound and constraint multipliers).
  std::vector<double> z, z_l, z_u, lambda;
  bool finite = false;
  const std::atomic<bool>* interrupt = nullptr;  // see Nmpc::set_interrupt
  std::function<void()> between_iterations;      // see Nmpc::set_between_iterations

  void prepare(const Layout& l);

  bool get_nlp_info(Index& n, Index& m, Index& nnz_jac_g, Index& nnz_h_lag,
                    IndexStyleEnum& index_style) override;

  bool get_bounds_info(Index n, Number* x_l, Number* x_u, Index m, Number* g_l,
                       Number* g_u) override;

  bool get_starting_point(Index n, bool init_x, Number* x, bool init_z, Number* zl, Number* zu,
                          Index m, bool init_lambda, Number* lam) override;

  bool eval_f(Index, const Number* v, bool, Number& obj) override;

  bool eval_grad_f(Index n, const Number* v, bool, Number* g) override;

  bool eval_g(Index, const Number* v, bool, Index, Number* g) override;

  bool eval_jac_g(Index, const Number* v, bool, Index, Index nele, Index* row, Index* col,
                  Number* val) override;

  bool eval_h(Index, const Number* v, bool, Number sigma, Index, const Number* lam, bool,
              Index nele, Index* row, Index* col, Number* val) override;

  // Called by Ipopt once per iteration (and before the first): false stops the solve.
  bool intermediate_callback(Ipopt::AlgorithmMode, Index, Number, Number, Number, Number, Number,
                             Number, Number, Number, Index, const Ipopt::IpoptData*,
                             Ipopt::IpoptCalculatedQuantities*) override;

  void finalize_solution(Ipopt::SolverReturn, Index n, const Number* x, const Number* zl,
                         const Number* zu, Index m, const Number*, const Number* lam, Number,
                         const Ipopt::IpoptData*, Ipopt::IpoptCalculatedQuantities*) override;

  // What Ipopt's build would derive now (ipopt_mirror.hpp), from the bounds and at z.
  ipopt_mirror::Derived derive();

 private:
  void jacobian_dynamics(const Number* v, nlp::Triplets& t);
  void jacobian_outputs(const Number* v, nlp::Triplets& t);
  void output_hessian(int j, const Number* v, const Number* lam);
  void output_diagonal(Number sigma, const Number* lam, nlp::Triplets& t);

  // hl_ := the Lagrangian's Hessian over stage j's (x_j, u_j), row-major nz x nz.
  void stage_hessian(int j, const Number* v, Number sigma, const Number* lam);

  const Plant& plant_;
  const ControllerConfig& config_;
  const std::vector<double>& u_ss_;
  std::vector<double> fx_, fu_, hz_, hl_, tmp_;
  std::vector<double> wv_, wjac_, wh_;  // the computed outputs: values, Jacobian, Hessian
  double y_[kMaxDim] = {};              // one stage's outputs (Layout::outputs)
  // derive()'s scratch, and the shape its Jacobian structure was taken for.
  ipopt_mirror::Deriver deriver_;
  Layout pattern_;
};

}  // namespace tubeguard::engine
