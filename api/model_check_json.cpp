#include "api/model_check_json.hpp"

#include <algorithm>
#include <cmath>

#include "api/model_document.hpp"
#include "api/models.hpp"
#include "api/validate.hpp"
#include "engine/plant.hpp"

namespace tubeguard::api {
namespace {

using nlohmann::json;

// A number, or null when it is not finite (JSON has no NaN or infinity).
json number(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

// Row by row: A[i] is the i-th row.
json matrix(const Eigen::MatrixXd& m) {
  json rows = json::array();
  for (Eigen::Index i = 0; i < m.rows(); ++i) {
    json row = json::array();
    for (Eigen::Index j = 0; j < m.cols(); ++j) row.push_back(number(m(i, j)));
    rows.push_back(std::move(row));
  }
  return rows;
}

json named(const std::vector<std::string>& names, const engine::Vec& v) {
  json o = json::object();
  for (Eigen::Index i = 0; i < v.size(); ++i) o[names[static_cast<std::size_t>(i)]] = number(v[i]);
  return o;
}

json rank_json(int rank, int of, const std::vector<double>& singular_values) {
  json s = json::array();
  for (double v : singular_values) s.push_back(number(v));
  return {{"rank", rank},
          {"full", rank == of},
          {"singular_values", std::move(s)},
          {"tolerance", engine::kRankTolerance}};
}

// Where an entry is: first order, d x_row+ / d z_col, or d y / d z_col for a computed output y's
// row; second order, d2 / d z_row d z_col.
json worst_json(const engine::DerivativeWorst& w, bool second, const ModelNames& names,
                const engine::DerivativeCheck& d) {
  if (w.point < 0) return nullptr;
  const auto nx = static_cast<int>(names.states.size());
  std::string row_key = second ? "first" : "state", row;
  if (second) {
    row = variable_name(names, w.row);
  } else if (w.row < nx) {
    row = names.states[static_cast<std::size_t>(w.row)];
  } else {
    row_key = "output";
    row = names.outputs[static_cast<std::size_t>(d.outputs[static_cast<std::size_t>(w.row - nx)])];
  }
  return {{"error", number(w.error)},
          {"point", point_name(d.points[static_cast<std::size_t>(w.point)])},
          {row_key, row},
          {second ? "second" : "by", variable_name(names, w.col)},
          {"analytic", number(w.analytic)},
          {"numeric", number(w.numeric)}};
}

json order_json(const engine::DerivativeOrder& o, bool second, const ModelNames& names,
                const engine::DerivativeCheck& d) {
  return {{"worst", worst_json(o.worst, second, names, d)},
          {"compared", o.compared},
          {"kinks", o.kinks},
          {"first_kink", worst_json(o.first_kink, second, names, d)}};
}

}  // namespace

ModelNames model_names(const engine::ModelSpec& spec) {
  ModelNames n;
  for (const auto& s : spec.states) n.states.push_back(s.name);
  for (const auto& u : spec.inputs) n.inputs.push_back(u.name);
  for (const auto& y : spec.outputs) n.outputs.push_back(y.name);
  return n;
}

ModelNames numbered_names(engine::Dims dims) {
  ModelNames n;
  for (int i = 1; i <= dims.nx; ++i) n.states.push_back("x" + std::to_string(i));
  for (int j = 1; j <= dims.nu; ++j) n.inputs.push_back("u" + std::to_string(j));
  for (int i = 1; i <= dims.ny; ++i) n.outputs.push_back("y" + std::to_string(i));
  return n;
}

std::string variable_name(const ModelNames& names, int index) {
  const auto nx = static_cast<int>(names.states.size());
  return index < nx ? names.states[static_cast<std::size_t>(index)]
                    : names.inputs[static_cast<std::size_t>(index - nx)];
}

std::string point_name(const engine::CheckPoint& point) {
  switch (point.kind) {
    case engine::CheckPoint::Kind::equilibrium:
      return "equilibrium";
    case engine::CheckPoint::Kind::x0:
      return "x0";
    case engine::CheckPoint::Kind::sample:
      break;
  }
  return "sample " + std::to_string(point.index + 1);
}

nlohmann::json model_report_json(const engine::ModelReport& r, const ModelNames& names) {
  const engine::SteadyResult& eq = r.equilibrium;
  json eigenvalues = json::array();
  for (const engine::Eigenvalue& l : r.eigenvalues)
    eigenvalues.push_back(
        {{"re", number(l.re)}, {"im", number(l.im)}, {"modulus", number(l.modulus)}});
  json held = json::array();
  for (const int i : r.held) held.push_back(names.outputs[static_cast<std::size_t>(i)]);
  json points = json::array();
  for (const engine::CheckPoint& p : r.derivatives.points)
    points.push_back({{"name", point_name(p)},
                      {"x", named(names.states, p.x)},
                      {"u", named(names.inputs, p.u)}});
  return {
      {"dims", {{"nx", r.dims.nx}, {"ny", r.dims.ny}, {"nu", r.dims.nu}}},
      {"states", names.states},
      {"inputs", names.inputs},
      {"outputs", names.outputs},
      {"setpoint", named(names.outputs, r.setpoint)},
      {"equilibrium",
       {{"held", std::move(held)},
        {"converged", eq.converged},
        {"residual", number(eq.residual)},
        {"iterations", eq.iterations},
        {"x", named(names.states, eq.x)},
        {"u", named(names.inputs, eq.u)},
        {"u_ss", named(names.inputs, r.steady_input)}}},
      {"linearisation",
       {{"A", matrix(r.A)},
        {"B", matrix(r.B)},
        {"C", matrix(r.C)},
        {"eigenvalues", std::move(eigenvalues)},
        {"spectral_radius", number(r.spectral_radius)},
        {"stable", r.stable}}},
      {"controllability",
       rank_json(r.controllability_rank, r.dims.nx, r.controllability_singular_values)},
      {"observability",
       rank_json(r.observability_rank, r.dims.nx, r.observability_singular_values)},
      {"derivatives",
       {{"points", std::move(points)},
        {"kink_tolerance", engine::kKinkTolerance},
        {"first", order_json(r.derivatives.first, false, names, r.derivatives)},
        {"second", order_json(r.derivatives.second, true, names, r.derivatives)}}},
  };
}

ModelCheckRequest parse_model_check_request(const nlohmann::json& body) {
  namespace v = validate;
  const json& o = v::object(body, "", {"model", "setpoint"});
  ModelCheckRequest r;
  const json& model = v::required(o, "", "model");
  if (model.is_string()) {
    const std::string name = model.get<std::string>();
    const BuiltinModel* builtin = find_model(name);
    if (!builtin) v::fail("model", "no built-in model " + v::in_quotes(name));
    r.model = builtin->compiled;
  } else {
    r.model = load_model_document(model, "model");
  }
  if (const json* sp = v::field(o, "setpoint")) {
    if (!sp->is_array())
      v::fail("setpoint", std::string("must be an array of numbers, not ") + v::type_name(*sp));
    for (std::size_t i = 0; i < sp->size(); ++i)
      r.setpoint.push_back(v::magnitude((*sp)[i], v::at("setpoint", i)));
  }
  const int ny = engine::dims(*r.model).ny;
  if (!r.setpoint.empty() && static_cast<int>(r.setpoint.size()) != ny)
    v::fail("setpoint", "must have " + std::to_string(ny) + " values (one per output), not " +
                            std::to_string(r.setpoint.size()));
  return r;
}

engine::ModelReport check_model_document(const std::shared_ptr<const engine::CompiledModel>& model,
                                         std::span<const double> setpoint,
                                         const std::string& setpoint_path) {
  const engine::ModelSpec& s = engine::spec(*model);
  std::vector<double> params, sp(setpoint.begin(), setpoint.end()), x0;
  for (const engine::ModelParam& p : s.params) params.push_back(p.value);
  if (sp.empty())
    for (const engine::ModelOutput& y : s.outputs) sp.push_back(y.setpoint);
  if (sp.size() != s.outputs.size())
    validate::fail(setpoint_path, "must have " + std::to_string(s.outputs.size()) +
                                      " values (one per output), not " + std::to_string(sp.size()));
  std::vector<engine::Interval> clamp, box, u_box;
  for (const engine::ModelState& x : s.states) {
    x0.push_back(x.x0);
    clamp.push_back(x.clamp);
    // The safe part of what the plant can be in: from the clamp up to the limit.
    box.push_back({x.clamp.lo, std::max(x.clamp.lo, std::min(x.clamp.hi, x.limit))});
  }
  for (const engine::ModelInput& u : s.inputs) u_box.push_back(u.bounds);
  const std::unique_ptr<engine::Plant> plant = engine::make_plant(model, params, s.dt);
  engine::ModelCheckSetup setup;
  setup.x0 = x0;
  setup.clamp = clamp;
  setup.x_box = box;
  setup.u_box = u_box;
  setup.tracked_output = s.tracked_output;
  return engine::check_model(*plant, sp.data(), static_cast<int>(sp.size()), setup);
}

}  // namespace tubeguard::api
