// The plant of a compiled model (ModelPlant: its tapes evaluated, the clamps, u_ss by
// engine/steady_state) and what a compiled model and its plants hold in memory.
#include <algorithm>
#include <cmath>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "engine/compiled_model.hpp"
#include "engine/expr/expr.hpp"
#include "engine/model.hpp"
#include "engine/plant.hpp"
#include "engine/steady_state.hpp"

namespace tubeguard::engine {

const ModelSpec& spec(const CompiledModel& model) { return model.spec; }

Dims dims(const CompiledModel& model) {
  return {static_cast<int>(model.spec.states.size()), static_cast<int>(model.spec.outputs.size()),
          static_cast<int>(model.spec.inputs.size())};
}

int measured(const CompiledModel& model, int output) {
  return model.measured[static_cast<std::size_t>(output)];
}

TapeFigures tape_figures(const CompiledModel& model) {
  return {model.model_step->length(), model.model_step->varying_length(), model.true_step->length(),
          model.true_step->varying_length()};
}

namespace {

// What a string holds beside itself: nothing while it fits in the string (the short-string
// buffer), else its capacity and the terminating 0.
std::size_t text_bytes(const std::string& s) {
  return s.capacity() > std::string().capacity() ? s.capacity() + 1 : 0;
}

std::size_t spec_bytes(const ModelSpec& s) {
  std::size_t n =
      sizeof(ModelSpec) + text_bytes(s.name) + text_bytes(s.summary) + text_bytes(s.source);
  for (const ModelState& x : s.states) n += sizeof(x) + text_bytes(x.name) + text_bytes(x.unit);
  for (const ModelInput& x : s.inputs) n += sizeof(x) + text_bytes(x.name) + text_bytes(x.unit);
  for (const ModelOutput& x : s.outputs)
    n += sizeof(x) + text_bytes(x.name) + text_bytes(x.unit) + text_bytes(x.expr);
  for (const ModelParam& x : s.params) n += sizeof(x) + text_bytes(x.name) + text_bytes(x.unit);
  for (const ModelDefine& x : s.defines) n += sizeof(x) + text_bytes(x.name) + text_bytes(x.expr);
  for (const ModelDynamics* d : {&s.dynamics, s.true_dynamics ? &*s.true_dynamics : nullptr})
    if (d)
      for (const std::string& e : d->equations) n += sizeof(std::string) + text_bytes(e);
  return n;
}

}  // namespace

ModelBytes memory_bytes(const CompiledModel& model) {
  ModelBytes m;
  m.compiled = sizeof(CompiledModel) + spec_bytes(model.spec) + model.model_step->memory_bytes() +
               model.measured.capacity() * sizeof(int);
  if (model.true_step != model.model_step) m.compiled += model.true_step->memory_bytes();
  m.compiled += model.computed.capacity() * sizeof(int);
  if (model.model_out)
    m.compiled += model.model_out->memory_bytes() + model.true_out->memory_bytes();
  // ModelPlant's own arrays are of nx + nu and nx (nx + nu) doubles and nx intervals.
  const Dims d = dims(model);
  const auto nz = static_cast<std::size_t>(d.nx) + static_cast<std::size_t>(d.nu);
  m.plant = model.model_step->evaluator_bytes() + model.true_step->evaluator_bytes() +
            (nz + static_cast<std::size_t>(d.nx) * nz) * sizeof(double) +
            static_cast<std::size_t>(d.nx) * sizeof(Interval);
  if (model.model_out)
    m.plant += model.model_out->evaluator_bytes() + model.true_out->evaluator_bytes();
  return m;
}

namespace {

std::vector<double> with_dt(std::span<const double> params, double dt) {
  std::vector<double> c(params.begin(), params.end());
  c.push_back(dt);
  return c;
}

// A plant of a compiled model: the controller's model and the simulated plant are its two
// tapes, each with its own evaluator (and so its own work arrays: a plant is one session's).
class ModelPlant final : public Plant {
 public:
  ModelPlant(std::shared_ptr<const CompiledModel> m, std::span<const double> params, double dt)
      : m_(std::move(m)),
        nx_(static_cast<int>(m_->spec.states.size())),
        nu_(static_cast<int>(m_->spec.inputs.size())),
        model_(m_->model_step, with_dt(params, dt)),
        truth_(m_->true_step, with_dt(params, dt)),
        z_(static_cast<std::size_t>(nx_ + nu_)),
        jac_(static_cast<std::size_t>(nx_ * (nx_ + nu_))) {
    clamp_.reserve(static_cast<std::size_t>(nx_));
    for (const ModelState& s : m_->spec.states) clamp_.push_back(s.clamp);
    if (m_->model_out) {
      out_model_.emplace(m_->model_out, with_dt(params, dt));
      out_true_.emplace(m_->true_out, with_dt(params, dt));
    }
  }

  int nx() const override { return nx_; }
  int nu() const override { return nu_; }
  int ny() const override { return static_cast<int>(m_->measured.size()); }
  int measured(int i) const override { return m_->measured[static_cast<std::size_t>(i)]; }
  int computed_outputs() const override { return static_cast<int>(m_->computed.size()); }

  void output_values(const double* x, double* w, double* jac) const override {
    if (!out_model_) return;
    if (jac)
      out_model_->jacobian(x, w, jac);
    else
      out_model_->value(x, w);
  }
  void output_hessian(const double* x, const double* lambda, double* h) const override {
    if (out_model_) out_model_->hessian(x, lambda, h);
  }
  void true_output_values(const double* x, double* w) const override {
    if (out_true_) out_true_->value(x, w);
  }

  void f(const double* x, const double* u, double* xn) const override {
    model_.value(load(x, u), xn);
  }

  void jacobian(const double* x, const double* u, double* fx, double* fu) const override {
    model_.jacobian(load(x, u), nullptr, jac_.data());
    split(fx, fu);
  }

  void hessian(const double* x, const double* u, const double* lambda, double* h) const override {
    model_.hessian(load(x, u), lambda, h);
  }

  // The exact step, then the clamps as std::max(lo, v) would (an empty tank holds +0), except
  // that a NaN stays one, so that the run fails on it rather than hiding it at the edge.
  void true_step(const double* x, const double* u, double* xn) const override {
    truth_.value(load(x, u), xn);
    for (int i = 0; i < nx_; ++i) {
      const Interval& c = clamp_[static_cast<std::size_t>(i)];
      if (std::isnan(xn[i])) continue;
      if (c.lo > -kInf) xn[i] = (c.lo < xn[i]) ? xn[i] : c.lo;
      if (c.hi < kInf) xn[i] = (xn[i] < c.hi) ? xn[i] : c.hi;
    }
  }

  // The equilibrium of the simulated plant's exact step at the setpoint (engine/steady_state).
  void steady_input(const double* setpoint, double* u) const override {
    const ModelSpec& s = m_->spec;
    std::vector<int> held, held_computed;  // the state, or -1 and the computed output's place
    std::vector<double> target;
    const int ny = static_cast<int>(m_->measured.size());
    for (const int i : held_outputs(ny, nu_, s.tracked_output)) {
      held.push_back(m_->measured[static_cast<std::size_t>(i)]);
      const auto e = std::find(m_->computed.begin(), m_->computed.end(), i);
      held_computed.push_back(static_cast<int>(e - m_->computed.begin()));
      target.push_back(setpoint[i]);
    }
    SteadyProblem p;
    p.nx = nx_;
    p.nu = nu_;
    p.measured = held;
    p.setpoint = target;
    p.clamp = clamp_;
    const auto ne = static_cast<int>(m_->computed.size());
    std::vector<double> w(static_cast<std::size_t>(ne)),
        wj(static_cast<std::size_t>(ne) * static_cast<std::size_t>(nx_));
    if (ne > 0)
      p.outputs = [&](const double* x, double* y, double* grad) {
        out_true_->jacobian(x, w.data(), wj.data());
        for (std::size_t k = 0; k < held.size(); ++k) {
          if (held[k] >= 0) continue;
          const int e = held_computed[k];
          y[k] = w[static_cast<std::size_t>(e)];
          for (int c = 0; grad && c < nx_; ++c)
            grad[static_cast<std::ptrdiff_t>(k) * nx_ + c] =
                wj[static_cast<std::size_t>(c) * static_cast<std::size_t>(ne) +
                   static_cast<std::size_t>(e)];
        }
      };
    p.step = [this](const double* x, const double* uu, double* xn, double* fx, double* fu) {
      truth_.jacobian(load(x, uu), xn, jac_.data());
      split(fx, fu);
    };
    std::vector<double> xg(static_cast<std::size_t>(nx_)), ug(static_cast<std::size_t>(nu_));
    for (int i = 0; i < nx_; ++i) xg[i] = guess(s.states[i].x0, clamp_[i]);
    for (int j = 0; j < nu_; ++j) ug[j] = 0.5 * (s.inputs[j].bounds.lo + s.inputs[j].bounds.hi);
    const SteadyResult r = solve_steady(p, xg.data(), ug.data());
    for (int j = 0; j < nu_; ++j) u[j] = r.u[j];
  }

  void project(double* x) const override {
    for (int i = 0; i < nx_; ++i) {
      const Interval& c = clamp_[static_cast<std::size_t>(i)];
      if (x[i] < c.lo) x[i] = c.lo;
      if (x[i] > c.hi) x[i] = c.hi;
    }
  }

  double safety_limit(int i) const override {
    return m_->spec.states[static_cast<std::size_t>(i)].limit;
  }

  // Its own arrays (what memory_bytes(model).plant counts, without the object itself: the
  // evaluators' work arrays and the step's buffers).
  std::size_t own_bytes() const {
    return model_.memory_bytes() + truth_.memory_bytes() +
           (out_model_ ? out_model_->memory_bytes() + out_true_->memory_bytes() : 0) +
           (z_.capacity() + jac_.capacity()) * sizeof(double) +
           clamp_.capacity() * sizeof(Interval);
  }

 private:
  // A start inside the clamp, off its edges (where a root's slope is 0 or infinite).
  static double guess(double x0, const Interval& c) {
    if (x0 > c.lo && x0 < c.hi) return x0;
    if (c.lo > -kInf && c.hi < kInf) return 0.5 * (c.lo + c.hi);
    if (c.lo > -kInf) return c.lo + 0.5;
    if (c.hi < kInf) return c.hi - 0.5;
    return x0;
  }

  const double* load(const double* x, const double* u) const {
    std::copy_n(x, nx_, z_.data());
    std::copy_n(u, nu_, z_.data() + nx_);
    return z_.data();
  }

  void split(double* fx, double* fu) const {
    const auto n = static_cast<std::ptrdiff_t>(nx_) * nx_;
    std::copy_n(jac_.data(), n, fx);
    std::copy_n(jac_.data() + n, static_cast<std::ptrdiff_t>(nx_) * nu_, fu);
  }

  std::shared_ptr<const CompiledModel> m_;
  int nx_, nu_;
  mutable expr::Evaluator model_, truth_;
  mutable std::optional<expr::Evaluator> out_model_, out_true_;
  mutable std::vector<double> z_, jac_;
  std::vector<Interval> clamp_;
};

}  // namespace

std::size_t plant_memory_bytes(const Plant& plant) {
  const auto* p = dynamic_cast<const ModelPlant*>(&plant);
  return p ? p->own_bytes() : 0;
}

std::unique_ptr<Plant> make_plant(std::shared_ptr<const CompiledModel> model,
                                  std::span<const double> params, double dt) {
  return std::make_unique<ModelPlant>(std::move(model), params, dt);
}

}  // namespace tubeguard::engine
