// The plant interface: any smooth discrete-time plant x+ = f(x, u) with outputs y = h(x). An
// output is either one state, y_i = x_{measured(i)} (the fast, common case), or an expression of
// the states (measured(i) = -1), a "computed" output with its own derivatives.
//
// A plant gives the controller its model f with exact first and second derivatives (Ipopt
// runs with the exact Hessian), and gives the simulator a "true" step that may differ from the
// model (the true tanks clamp at empty; the model smooths the square root there).
// Every plant is a model document's (engine/model.hpp).
#pragma once

#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "engine/types.hpp"

namespace tubeguard::engine {

class Plant {
 public:
  virtual ~Plant() = default;

  virtual int nx() const = 0;
  virtual int nu() const = 0;
  // Outputs. A selected state keeps the output bounds, the cost and the tube rows of the
  // controller on single states; the controller gives a computed output a variable of its own
  // per stage, tied to h(x) by an equality row, so that those stay on single variables too.
  virtual int ny() const { return nx(); }
  // The state output i reads (0 <= i < ny()), or -1 when it is computed.
  virtual int measured(int i) const { return i; }
  Dims dims() const { return {nx(), ny(), nu()}; }
  // How many outputs are computed; they come in the order of the outputs.
  virtual int computed_outputs() const { return 0; }
  // The computed outputs at x in the controller's model (computed_outputs() values) and, when
  // jac is not null, their Jacobian over x (computed_outputs() x nx, column-major).
  virtual void output_values(const double* x, double* w, double* jac) const {
    (void)x, (void)w, (void)jac;
  }
  // h = sum_e lambda_e * d2 w_e / dx2 (nx x nx, column-major, symmetric).
  virtual void output_hessian(const double* x, const double* lambda, double* h) const {
    (void)x, (void)lambda, (void)h;
  }
  // The computed outputs of the physical plant (what its sensors read; the exact domain).
  virtual void true_output_values(const double* x, double* w) const {
    output_values(x, w, nullptr);
  }
  // y = the outputs of state x in the controller's model (ny() values).
  void output(const double* x, double* y) const { outputs(x, y, false); }
  // y = what the physical plant's sensors read at x, before noise.
  void true_output(const double* x, double* y) const { outputs(x, y, true); }

  // Controller model: x_next = f(x, u).
  virtual void f(const double* x, const double* u, double* x_next) const = 0;
  // fx = df/dx (nx x nx) and fu = df/du (nx x nu), both column-major.
  virtual void jacobian(const double* x, const double* u, double* fx, double* fu) const = 0;
  // h = sum_i lambda_i * d2 f_i / dz2 over z = (x, u): a dense symmetric (nx+nu)^2 matrix,
  // column-major.
  virtual void hessian(const double* x, const double* u, const double* lambda, double* h) const = 0;

  // The physical plant, which the controller only knows through f.
  virtual void true_step(const double* x, const double* u, double* x_next) const = 0;
  // The steady-state input that holds the true plant at y = setpoint (ny values; the
  // contract's u_ss, nu values; may lie outside the input bounds).
  virtual void steady_input(const double* setpoint, double* u) const = 0;
  // The controller's initial state (its measured states from a measurement, the others
  // predicted), clipped to what is physically possible.
  virtual void project(double* x) const { (void)x; }
  // Safety limit of each true state (a tank's brim): above it is a safety violation.
  virtual double safety_limit(int i) const = 0;

 private:
  void outputs(const double* x, double* y, bool truth) const {
    double w[kMaxDim];
    if (computed_outputs() > 0) truth ? true_output_values(x, w) : output_values(x, w, nullptr);
    for (int i = 0, n = ny(), e = 0; i < n; ++i) {
      const int m = measured(i);
      y[i] = m >= 0 ? x[m] : w[e++];
    }
  }
};

}  // namespace tubeguard::engine
