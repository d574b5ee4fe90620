// The plant interface: any smooth discrete-time plant x+ = f(x, u) with y = x.
//
// A plant gives the controller its model f with exact first and second derivatives (Ipopt
// runs with the exact Hessian), and gives the simulator a "true" step that may differ from the
// model (the true tanks clamp at empty; the model smooths the square root there).
// A new plant is one new file under plants/ that registers a PlantDescriptor.
#pragma once

#include <memory>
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

  // Controller model: x_next = f(x, u).
  virtual void f(const double* x, const double* u, double* x_next) const = 0;
  // fx = df/dx (nx x nx) and fu = df/du (nx x nu), both column-major.
  virtual void jacobian(const double* x, const double* u, double* fx, double* fu) const = 0;
  // h = sum_i lambda_i * d2 f_i / dz2 over z = (x, u): a dense symmetric (nx+nu)^2 matrix,
  // column-major.
  virtual void hessian(const double* x, const double* u, const double* lambda, double* h) const = 0;

  // The physical plant, which the controller only knows through f.
  virtual void true_step(const double* x, const double* u, double* x_next) const = 0;
  // The steady-state input that holds the true plant at y = setpoint (the contract's u_ss;
  // may lie outside the input bounds).
  virtual void steady_input(const double* setpoint, double* u) const = 0;
  // The controller's initial state from a measurement, clipped to what is physically possible.
  virtual void project(double* x) const { (void)x; }
  // Safety limit of each true state (a tank's brim): above it is a safety violation.
  virtual double safety_limit(int i) const = 0;
};

struct PlantParam {
  std::string name;
  double default_value;
  bool positive;  // must be > 0
};

struct PlantDescriptor {
  std::string name;
  std::string summary;
  int nx;
  int nu;
  std::vector<PlantParam> params;
  // Defaults of the scenario fields whose size depends on the plant.
  std::vector<double> x0;
  std::vector<double> setpoint;
  std::vector<Interval> u_bounds;
  std::vector<Interval> y_bounds;
  // Which output the tracking-error expectation watches by default (tank 2 for the tanks).
  int tracked_output;
  // params are in the order of `params`.
  std::unique_ptr<Plant> (*make)(std::span<const double> params, double dt);
};

const PlantDescriptor* find_plant(std::string_view name);
std::vector<const PlantDescriptor*> all_plants();

// A plant file defines one static PlantRegistrar to make itself known.
struct PlantRegistrar {
  explicit PlantRegistrar(PlantDescriptor descriptor);
};

}  // namespace tubeguard::engine
