#include "engine/nlp.hpp"

#include <algorithm>
#include <cmath>
#include <cstddef>

#include "engine/tube.hpp"

namespace tubeguard::engine {
namespace {

using nlp::entries;
using nlp::Triplets;
constexpr double kInf = Tube::kInf;

}  // namespace

void Nmpc::Nlp::prepare(const Layout& l) {
  layout = l;
  const int nz = plant_.nx() + plant_.nu();
  z.resize(l.n);
  z_l.resize(l.n);
  z_u.resize(l.n);
  lambda.resize(l.m);
  fx_.resize(entries(plant_.nx(), plant_.nx()));
  fu_.resize(entries(plant_.nx(), plant_.nu()));
  hz_.resize(entries(nz, nz));
  hl_.resize(entries(nz, nz));
  tmp_.resize(plant_.nx());
  wv_.resize(static_cast<std::size_t>(l.ne));
  wjac_.resize(entries(l.ne, plant_.nx()));
  wh_.resize(entries(plant_.nx(), plant_.nx()));
}

bool Nmpc::Nlp::get_nlp_info(Index& n, Index& m, Index& nnz_jac_g, Index& nnz_h_lag,
                             IndexStyleEnum& index_style) {
  n = layout.n;
  m = layout.m;
  nnz_jac_g = layout.nnz_jac();
  nnz_h_lag = layout.nnz_hess();
  index_style = C_STYLE;
  return true;
}

bool Nmpc::Nlp::get_bounds_info(Index n, Number* x_l, Number* x_u, Index m, Number* g_l,
                                Number* g_u) {
  const Layout& L = layout;
  for (Index i = 0; i < n; ++i) x_l[i] = -kInf, x_u[i] = kInf;
  for (int j = 0; j < L.N; ++j)
    for (int c = 0; c < L.nu; ++c)
      x_l[L.u(j, c)] = config_.u_bounds[c].lo, x_u[L.u(j, c)] = config_.u_bounds[c].hi;
  for (int j = 1; j <= L.N; ++j)
    for (int i = 0; i < L.ny; ++i) {
      const Interval b = L.box.variable_bounds(i);
      x_l[L.y(j, i)] = b.lo, x_u[L.y(j, i)] = b.hi;
    }
  for (Index i = L.base_sy; i < n; ++i) x_l[i] = 0.0;  // all slacks

  for (Index r = 0; r < m; ++r) g_l[r] = 0.0, g_u[r] = 0.0;
  for (int j = 1; j <= L.N; ++j) L.box.bounds(g_l + L.box_row(j), g_u + L.box_row(j));
  for (int j = 1; j < L.N && L.has_tube; ++j)
    L.tube.bounds(L.ref(refs, j), g_l + L.tube_row(j), g_u + L.tube_row(j));
  return true;
}

bool Nmpc::Nlp::get_starting_point(Index n, bool init_x, Number* x, bool init_z, Number* zl,
                                   Number* zu, Index m, bool init_lambda, Number* lam) {
  if (init_x) std::copy_n(z.data(), n, x);
  if (init_z) std::copy_n(z_l.data(), n, zl), std::copy_n(z_u.data(), n, zu);
  if (init_lambda) std::copy_n(lambda.data(), m, lam);
  return true;
}

bool Nmpc::Nlp::eval_f(Index, const Number* v, bool, Number& obj) {
  const Layout& L = layout;
  const auto& c = config_;
  double f = 0.0;
  for (int j = 0; j < L.N; ++j) {
    for (int a = 0; a < L.nu; ++a) {
      const double d = v[L.u(j, a)] - u_ss_[a];
      f += c.R[a] * d * d;
    }
    const double w = (j + 1 == L.N) ? c.terminal_weight : 1.0;
    for (int i = 0; i < L.ny; ++i) {
      const double d = v[L.y(j + 1, i)] - c.setpoint[i];
      f += w * c.Q[i] * d * d;
    }
  }
  if (L.box.soft()) {
    double s = 0.0;
    for (Index i = L.base_sy; i < L.base_st; ++i) s += v[i];
    f += *c.y_bounds_penalty * s;
  }
  if (L.has_tube && L.tube.soft()) {
    double s = 0.0;
    for (Index i = L.base_st; i < L.n; ++i) s += v[i];
    f += *c.tube.soft_penalty * s;
  }
  obj = f;
  return true;
}

bool Nmpc::Nlp::eval_grad_f(Index n, const Number* v, bool, Number* g) {
  const Layout& L = layout;
  const auto& c = config_;
  for (int j = 0; j < L.N; ++j) {
    for (int a = 0; a < L.nu; ++a) g[L.u(j, a)] = 2.0 * c.R[a] * (v[L.u(j, a)] - u_ss_[a]);
    const double w = (j + 1 == L.N) ? c.terminal_weight : 1.0;
    for (int i = 0; i < L.nx; ++i) g[L.x(j + 1, i)] = 0.0;  // an unmeasured state costs nothing
    for (int e = 0; e < L.ne; ++e) g[L.w(j + 1, e)] = 0.0;
    for (int i = 0; i < L.ny; ++i)
      g[L.y(j + 1, i)] += 2.0 * w * c.Q[i] * (v[L.y(j + 1, i)] - c.setpoint[i]);
  }
  for (Index i = L.base_sy; i < L.base_st; ++i) g[i] = *c.y_bounds_penalty;
  for (Index i = L.base_st; i < n; ++i) g[i] = *c.tube.soft_penalty;
  return true;
}

bool Nmpc::Nlp::eval_g(Index, const Number* v, bool, Index, Number* g) {
  const Layout& L = layout;
  for (int j = 0; j < L.N; ++j) {
    const double* xj = (j == 0) ? x0 : v + L.x(j, 0);
    plant_.f(xj, v + L.u(j, 0), tmp_.data());
    for (int i = 0; i < L.nx; ++i) g[L.dyn(j, i)] = v[L.x(j + 1, i)] - tmp_[i];
  }
  for (int j = 1; j <= L.N && L.ne > 0; ++j) {
    plant_.output_values(v + L.x(j, 0), wv_.data(), nullptr);
    for (int e = 0; e < L.ne; ++e) g[L.out_row(j, e)] = v[L.w(j, e)] - wv_[e];
  }
  for (int j = 1; j <= L.N && L.box.soft(); ++j) {
    L.outputs(v, j, y_);
    L.box.values(y_, v + L.sy(j), g + L.box_row(j));
  }
  for (int j = 1; j < L.N && L.has_tube; ++j) {
    L.outputs(v, j, y_);
    L.tube.values(y_, v + L.st(j), L.ref(refs, j), g + L.tube_row(j));
  }
  return true;
}

bool Nmpc::Nlp::eval_jac_g(Index, const Number* v, bool, Index, Index nele, Index* row, Index* col,
                           Number* val) {
  const Layout& L = layout;
  const int ny = L.ny;
  Triplets t{row, col, val};
  jacobian_dynamics(v, t);
  jacobian_outputs(v, t);
  for (int j = 1; j <= L.N; ++j) {
    const Index r0 = L.box_row(j), sc = L.sy(j);
    L.box.jacobian([&](int r, int var, double d) {
      t.put(r0 + r, var < ny ? L.y(j, var) : sc + (var - ny), d);
    });
  }
  for (int j = 1; j < L.N && L.has_tube; ++j) {
    const Index r0 = L.tube_row(j), sc = L.st(j);
    if (val) L.outputs(v, j, y_);
    L.tube.jacobian(val ? y_ : nullptr, L.ref(refs, j), [&](int r, int var, double d) {
      t.put(r0 + r, var < ny ? L.y(j, var) : sc + (var - ny), d);
    });
  }
  return t.e == nele;
}

bool Nmpc::Nlp::eval_h(Index, const Number* v, bool, Number sigma, Index, const Number* lam, bool,
                       Index nele, Index* row, Index* col, Number* val) {
  const Layout& L = layout;
  const auto& c = config_;
  const int nx = L.nx, nu = L.nu, nz = nx + nu;
  Triplets t{row, col, val};
  int idx[2 * kMaxDim];
  for (int j = 0; j < L.N; ++j) {
    // Stage j couples (x_j, u_j); at j = 0 only u_0 is a variable.
    for (int i = 0; i < nx; ++i) idx[i] = (j == 0) ? -1 : L.x(j, i);
    for (int a = 0; a < nu; ++a) idx[nx + a] = L.u(j, a);
    if (val) stage_hessian(j, v, sigma, lam);
    if (j == 0)
      t.block(idx + nx, nu, hl_.data() + std::ptrdiff_t{nx} * nz + nx, nz);
    else
      t.block(idx, nz, hl_.data(), nz);
  }
  for (int i = 0; i < nx; ++i) idx[i] = L.x(L.N, i);
  if (val) {
    std::fill(hl_.begin(), hl_.end(), 0.0);
    for (int i = 0; i < L.ny; ++i) {
      const int q = L.out[i];
      if (q < nx) hl_[q * nz + q] += 2.0 * sigma * c.terminal_weight * c.Q[i];
    }
    output_hessian(L.N, v, lam);
  }
  t.block(idx, nx, hl_.data(), nz);
  output_diagonal(sigma, val ? lam : nullptr, t);
  return t.e == nele;
}

bool Nmpc::Nlp::intermediate_callback(Ipopt::AlgorithmMode, Index, Number, Number, Number, Number,
                                      Number, Number, Number, Number, Index,
                                      const Ipopt::IpoptData*, Ipopt::IpoptCalculatedQuantities*) {
  if (between_iterations) between_iterations();
  return !(interrupt && interrupt->load(std::memory_order_relaxed));
}

void Nmpc::Nlp::finalize_solution(Ipopt::SolverReturn, Index n, const Number* x, const Number* zl,
                                  const Number* zu, Index m, const Number*, const Number* lam,
                                  Number, const Ipopt::IpoptData*,
                                  Ipopt::IpoptCalculatedQuantities*) {
  finite = true;
  for (Index i = 0; i < n; ++i) finite = finite && std::isfinite(x[i]);
  if (!finite) return;
  std::copy_n(x, n, z.data());
  std::copy_n(zl, n, z_l.data());
  std::copy_n(zu, n, z_u.data());
  std::copy_n(lam, m, lambda.data());
}

ipopt_mirror::Derived Nmpc::Nlp::derive() {
  const bool new_structure = !pattern_.same_shape(layout);
  if (new_structure) pattern_ = layout;
  return deriver_.derive(*this, layout.n, layout.m, layout.nnz_jac(), z.data(), new_structure);
}

void Nmpc::Nlp::jacobian_dynamics(const Number* v, Triplets& t) {
  const Layout& L = layout;
  const int nx = L.nx, nu = L.nu;
  const bool values = t.val != nullptr;
  for (int j = 0; j < L.N; ++j) {
    if (values) {
      const double* xj = (j == 0) ? x0 : v + L.x(j, 0);
      plant_.jacobian(xj, v + L.u(j, 0), fx_.data(), fu_.data());
    }
    for (int i = 0; i < nx; ++i) {
      const Index r = L.dyn(j, i);
      t.put(r, L.x(j + 1, i), 1.0);
      if (j > 0)
        for (int c = 0; c < nx; ++c) t.put(r, L.x(j, c), values ? -fx_[c * nx + i] : 0.0);
      for (int c = 0; c < nu; ++c) t.put(r, L.u(j, c), values ? -fu_[c * nx + i] : 0.0);
    }
  }
}

void Nmpc::Nlp::jacobian_outputs(const Number* v, Triplets& t) {
  const Layout& L = layout;
  const int nx = L.nx, ne = L.ne;
  const bool values = t.val != nullptr;
  for (int j = 1; j <= L.N && ne > 0; ++j) {
    if (values) plant_.output_values(v + L.x(j, 0), wv_.data(), wjac_.data());
    for (int e = 0; e < ne; ++e) {
      const Index r = L.out_row(j, e);
      t.put(r, L.w(j, e), 1.0);
      for (int c = 0; c < nx; ++c) t.put(r, L.x(j, c), values ? -wjac_[c * ne + e] : 0.0);
    }
  }
}

// The computed outputs' own variables' Hessian: the cost's and the tube's diagonal (lam null:
// the structure).
void Nmpc::Nlp::output_diagonal(Number sigma, const Number* lam, Triplets& t) {
  const Layout& L = layout;
  const auto& c = config_;
  for (int j = 1; j <= L.N && L.ne > 0; ++j) {
    const double w = j == L.N ? c.terminal_weight : 1.0;
    double diag = 0.0;
    if (lam && j < L.N && L.has_tube) diag = L.tube.hessian_diagonal(lam + L.tube_row(j));
    for (int i = 0; i < L.ny; ++i) {
      const int q = L.out[i];
      if (q < L.nx) continue;
      const Index at = L.w(j, q - L.nx);
      t.put(at, at, lam ? 2.0 * sigma * w * c.Q[i] + diag : 0.0);
    }
  }
}

// Stage j's part of the computed outputs' rows, -sum_e lambda_{j,e} d2 h_e / dx2, into the
// state block of hl_.
void Nmpc::Nlp::output_hessian(int j, const Number* v, const Number* lam) {
  const Layout& L = layout;
  const int nx = L.nx, nz = nx + L.nu;
  if (L.ne == 0) return;
  plant_.output_hessian(v + L.x(j, 0), lam + L.out_row(j, 0), wh_.data());
  for (int a = 0; a < nx; ++a)
    for (int b = 0; b < nx; ++b) hl_[a * nz + b] -= wh_[a * nx + b];
}

void Nmpc::Nlp::stage_hessian(int j, const Number* v, Number sigma, const Number* lam) {
  const Layout& L = layout;
  const auto& c = config_;
  const int nx = L.nx, nu = L.nu, nz = nx + nu;
  const double* xj = (j == 0) ? x0 : v + L.x(j, 0);
  plant_.hessian(xj, v + L.u(j, 0), lam + L.dyn(j, 0), hz_.data());
  for (int q = 0; q < nz * nz; ++q) hl_[q] = -hz_[q];
  for (int a = 0; a < nu; ++a) hl_[(nx + a) * nz + nx + a] += 2.0 * sigma * c.R[a];
  if (j > 0) {
    double diag = 0.0;
    if (L.has_tube) diag = L.tube.hessian_diagonal(lam + L.tube_row(j));
    for (int i = 0; i < L.ny; ++i) {
      const int q = L.out[i];
      if (q < nx) hl_[q * nz + q] += 2.0 * sigma * c.Q[i] + diag;
    }
    output_hessian(j, v, lam);
  }
}

}  // namespace tubeguard::engine
