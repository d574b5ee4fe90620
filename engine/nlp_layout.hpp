// The NLP's layout and its sparse-matrix writer, private to the controller (controller.cpp,
// nlp.cpp), so that the callbacks and the solve phases read against one place.
#pragma once

#include <IpTNLP.hpp>

#include <algorithm>
#include <cstddef>

#include "engine/controller.hpp"
#include "engine/output_box.hpp"
#include "engine/tube.hpp"

namespace tubeguard::engine {
namespace nlp {

using Ipopt::Index;
using Ipopt::Number;

// rows x cols entries, multiplied in the containers' size type.
inline std::size_t entries(int rows, int cols) {
  return static_cast<std::size_t>(rows) * static_cast<std::size_t>(cols);
}

// A sparse matrix as Ipopt takes it: structure (val null) or values, written by the same walk
// so that the two cannot drift apart.
struct Triplets {
  Index* row;
  Index* col;
  Number* val;
  Index e = 0;

  void put(Index r, Index c, double value) {
    if (val) {
      val[e] = value;
    } else {
      row[e] = r;
      col[e] = c;
    }
    ++e;
  }
  // Lower triangle of one dense symmetric block over the given global indices.
  void block(const int* idx, int dim, const double* h, int ld) {
    for (int a = 0; a < dim; ++a)
      for (int b = 0; b <= a; ++b)
        put(std::max(idx[a], idx[b]), std::min(idx[a], idx[b]), val ? h[b * ld + a] : 0.0);
  }
};

}  // namespace nlp

// Where every quantity of the NLP lives: the one place that knows the variable and row order.
//
// Variables (multiple shooting, x_{0|k} is data, not a variable):
//   u_{j}      j = 0..N-1        nu each
//   x_{j}      j = 1..N          nx each
//   w_{j}      j = 1..N          ne each: the computed outputs (Plant::computed_outputs)
//   s^y_{j}    j = 1..N          box.slacks() each: (lo, hi) per output, if the bounds are soft
//   s^t_{j}    j = 1..N-1        tube.slacks() each, if the tube is active
// Rows:
//   dyn_{j,i}  j = 0..N-1        x_{j+1} - f(x_j, u_j) = 0
//   out_{j,e}  j = 1..N          w_{j,e} - h_e(x_j) = 0
//   box_{j}    j = 1..N          box.rows() each (engine/output_box.hpp)
//   tube_{j}   j = 1..N-1        tube.rows() each, if the tube is active (engine/tube.hpp)
// Output i of stage j, y_{j,i}, is the state x_{j,out[i]} (Plant::measured) or, for a computed
// one, out[i] = nx + e, the variable w_{j,e}: the cost, the output bounds and the tube read
// single variables only. (Lifting h into variables keeps those rows linear; the price is ne
// rows and variables a stage, and without computed outputs there is none.)
struct Nmpc::Layout {
  int N = 0, nx = 0, ny = 0, nu = 0, ne = 0;
  int out[kMaxDim] = {};
  bool has_tube = false;
  OutputBox box;
  Tube tube;
  int n = 0, m = 0;
  int base_x = 0, base_w = 0, base_sy = 0, base_st = 0;
  int row_w = 0, row_y = 0, row_tube = 0;

  void build() {
    base_x = N * nu;
    base_w = base_x + N * nx;
    base_sy = base_w + N * ne;
    base_st = base_sy + N * box.slacks();
    n = base_st + (has_tube ? (N - 1) * tube.slacks() : 0);
    row_w = N * nx;
    row_y = row_w + N * ne;
    row_tube = row_y + N * box.rows();
    m = row_tube + (has_tube ? (N - 1) * tube.rows() : 0);
  }
  bool same_shape(const Layout& o) const {
    return N == o.N && nx == o.nx && ny == o.ny && nu == o.nu && ne == o.ne &&
           std::equal(out, out + ny, o.out) && box.same_shape(o.box) && has_tube == o.has_tube &&
           tube.same_shape(o.tube);
  }

  int u(int j, int c) const { return j * nu + c; }
  int x(int j, int i) const { return base_x + (j - 1) * nx + i; }
  int w(int j, int e) const { return base_w + (j - 1) * ne + e; }
  // Output i of stage j: a state variable or a computed output's.
  int y(int j, int i) const { return out[i] < nx ? x(j, out[i]) : w(j, out[i] - nx); }
  int sy(int j) const { return base_sy + (j - 1) * box.slacks(); }   // stage j's first
  int st(int j) const { return base_st + (j - 1) * tube.slacks(); }  // stage j's first
  int dyn(int j, int i) const { return j * nx + i; }
  int out_row(int j, int e) const { return row_w + (j - 1) * ne + e; }
  int box_row(int j) const { return row_y + (j - 1) * box.rows(); }       // stage j's first
  int tube_row(int j) const { return row_tube + (j - 1) * tube.rows(); }  // stage j's first
  // Stage j's tube reference in refs, (N-1) x ny from stage 1.
  const double* ref(const double* refs, int j) const { return refs + std::ptrdiff_t{j - 1} * ny; }
  // Stage j's outputs in the variables v, gathered into y (ny values).
  void outputs(const double* v, int j, double* y) const {
    for (int i = 0; i < ny; ++i) y[i] = v[this->y(j, i)];
  }

  int nnz_jac() const {
    int nnz = nx * (1 + nu) + (N - 1) * nx * (1 + nx + nu);
    nnz += N * ne * (1 + nx);
    nnz += N * box.nnz_jac();
    if (has_tube) nnz += (N - 1) * tube.nnz_jac();
    return nnz;
  }
  int nnz_hess() const {
    const int z = nx + nu;
    return nu * (nu + 1) / 2 + (N - 1) * z * (z + 1) / 2 + nx * (nx + 1) / 2 + N * ne;
  }
};

}  // namespace tubeguard::engine
