// The nonlinear MPC with the tube (proximity) constraint, solved by Ipopt at every sample.
//
// One Nmpc owns one IpoptApplication and one NLP object and reuses both step after step; each
// solve is warm-started from the shifted previous solution, and reuses the algorithm objects
// Ipopt built for an earlier solve (its KKT ordering among them) while the NLP's structure and
// scaling are those they were built for. The Ipopt types stay out of this header (nlp.hpp holds
// the NLP, ipopt_mirror.hpp what the reuse mirrors of Ipopt).
#pragma once

#include <atomic>
#include <cstddef>
#include <exception>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "engine/checkpoint.hpp"
#include "engine/config.hpp"
#include "engine/plant.hpp"

namespace tubeguard::engine {

// A solve stopped because the interrupt flag was raised (Nmpc::set_interrupt).
class Interrupted : public std::exception {
 public:
  const char* what() const noexcept override { return "interrupted"; }
};

struct SolveStats {
  int status = 0;   // Ipopt's ApplicationReturnStatus
  bool ok = false;  // solved (to tolerance or acceptable level) with a finite plan
  int iterations = 0;
};

class Nmpc {
 public:
  // Throws std::runtime_error if Ipopt refuses a setting (e.g. a non-positive tol).
  Nmpc(const Plant& plant, ControllerConfig config);
  ~Nmpc();
  Nmpc(const Nmpc&) = delete;
  Nmpc& operator=(const Nmpc&) = delete;

  // Solves from the initial state x0 (nx values). `refs` holds ref[k+1..k+N-1] (N-1 rows of
  // ny values, outputs as Plant::measured selects them) for the tube, or is null for the plain
  // MPC. The cost, the output bounds and the tube are on the outputs; every state is a variable. On
  // failure the shifted previous plan becomes the plan, so plan() is always finite and within the
  // input bounds.
  SolveStats solve(const double* x0, const double* refs);

  // solve(x0, refs) preceded by Ipopt's own derivative checker (first and second order) on the
  // same NLP at the point the solve starts from. Returns the checker's report: the suspect
  // entries, one a line, then "No errors detected by derivative checker." or "Derivative
  // checker detected n error(s).". For tests: the check costs a finite-difference pass.
  std::string check_derivatives(const double* x0, const double* refs);

  // While *flag is true, a solve stops at its next Ipopt iteration and throws Interrupted
  // (the plan is then unspecified). The flag is read, never written; null: no interrupt.
  void set_interrupt(const std::atomic<bool>* flag);
  // Called between two Ipopt iterations of every solve (and before the first); it may block,
  // which changes nothing of the solve but when it ends: where a background run gives way.
  void set_between_iterations(std::function<void()> f);

  // Whether a solve may reuse the Ipopt objects an earlier solve built (the default). Off,
  // every solve builds them afresh; the plans are the same bit for bit either way (for tests
  // and benchmarks, which compare the two).
  void set_structure_reuse(bool on);
  // How many solves so far built Ipopt's objects; the others reused them.
  long builds() const;

  // What one solve hands the next: the plan, and the warm start (the last solution's primal and
  // dual values, and the shape it was solved in). Ipopt's own objects are not part of it: the
  // first solve after restore() builds them, which gives what reusing them would have given
  // (tests/engine/structure_reuse_test.cpp). restore() is for an Nmpc of the same plant and
  // configuration that has not solved yet; it throws CheckpointError on bytes that do not fit.
  void save(ByteWriter& w) const;
  void restore(ByteReader& r);

  // The plan of the last solve: u_{j|k} for j = 0..N-1 and x_{j|k} for j = 0..N.
  const double* u(int j) const { return plan_u_.data() + std::ptrdiff_t{j} * nu_; }
  const double* x(int j) const { return plan_x_.data() + std::ptrdiff_t{j} * nx_; }

  int horizon() const { return config_.horizon; }
  const ControllerConfig& config() const { return config_; }
  // Live changes of the tube, the setpoint and the weights.
  ControllerConfig& mutable_config() { return config_; }
  void config_changed();

  // Lowest-level name of an Ipopt return status, for logs and results.
  static const char* status_name(int status);
  // Whether the status is a solve stopped by max_cpu_time.
  static bool timed_out(int status);

 private:
  class Nlp;
  class StageProblem;  // Nlp for the stage-wise method
  struct Layout;
  // The phases of solve().
  Layout layout(bool tube) const;
  void start_primal(const Layout& L, const double* x0, const double* refs);
  void start_dual(const Layout& L);
  SolveStats run_ipopt(bool warm, bool reuse);
  SolveStats run_stagewise(bool warm);
  void read_plan(const Layout& L, const double* x0);
  void fallback_plan(const double* x0);
  void rollout(const double* x0, const double* u, double* x) const;

  const Plant& plant_;
  ControllerConfig config_;
  int nx_, ny_, nu_;
  std::vector<double> u_ss_;
  std::vector<double> plan_u_, plan_x_;
  bool has_plan_ = false;
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace tubeguard::engine
