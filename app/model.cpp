// `tubeguard model FILE [--setpoint a,b,..] [--json]`: what a model is at a setpoint (its
// equilibrium, linearisation, eigenvalues, controllability and observability) and whether its
// derivatives are its own, as text or as the JSON of POST /v1/models/check.
#include <cmath>
#include <cstdio>
#include <optional>
#include <string>
#include <vector>

#include "api/json_text.hpp"
#include "api/model_check_json.hpp"
#include "api/model_document.hpp"
#include "api/models.hpp"
#include "api/scenario.hpp"
#include "app/cli.hpp"
#include "app/model_file.hpp"
#include "app/options.hpp"

namespace tubeguard::app {
namespace {

using nlohmann::json;

int usage(const char* message) {
  std::fprintf(stderr,
               "tubeguard model: %s\n"
               "usage: tubeguard model FILE [--setpoint A,B,..] [--json]\n",
               message);
  return 2;
}

struct ModelArgs {
  std::string file;
  std::optional<std::vector<double>> setpoint;
  bool json = false;
};

// "0.6,0.6" as numbers, or the reason it is not.
Problem parse_numbers(const std::string& text, std::vector<double>& out) {
  out.clear();
  std::size_t at = 0;
  while (at <= text.size()) {
    const std::size_t comma = std::min(text.find(',', at), text.size());
    const std::string item = text.substr(at, comma - at);
    std::size_t used = 0;
    double v = 0;
    try {
      v = std::stod(item, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (item.empty() || used != item.size() || !std::isfinite(v))
      return "--setpoint needs numbers separated by commas, not '" + item + "'";
    out.push_back(v);
    at = comma + 1;
  }
  return std::nullopt;
}

Problem parse_args(int argc, char** argv, ModelArgs& a) {
  const CliLine line{{{{"--setpoint"},
                       "values separated by commas",
                       [&a](const std::string& v) -> Problem {
                         std::vector<double> values;
                         if (Problem p = parse_numbers(v, values)) return p;
                         a.setpoint = std::move(values);
                         return std::nullopt;
                       }},
                      {{"--json"},
                       nullptr,
                       [&a](const std::string&) -> Problem {
                         a.json = true;
                         return std::nullopt;
                       }}},
                     nullptr,
                     [&a](const std::string& word) -> Problem {
                       if (!a.file.empty()) return "only one model file may be given";
                       a.file = word;
                       return std::nullopt;
                     }};
  if (Problem p = parse_cli_line(argc, argv, line)) return p;
  if (a.file.empty()) return "no model file given";
  return std::nullopt;
}

std::string g(const json& v, const char* format = "%.6g") {
  if (v.is_null()) return "not finite";
  char b[64];
  std::snprintf(b, sizeof b, format, v.get<double>());
  return b;
}

// "h1 = 0.6, h2 = 0.6", in the model's order of the names.
std::string assignments(const json& names, const json& named) {
  std::string s;
  for (const json& name : names) {
    if (!s.empty()) s += ", ";
    s += name.get<std::string>() + " = " + g(named[name.get<std::string>()]);
  }
  return s;
}

std::string where(const json& w, bool second) {
  if (second)
    return "d2/d" + w["first"].get<std::string>() + " d" + w["second"].get<std::string>() + " at " +
           w["point"].get<std::string>();
  // A state's row is its step x+, a computed output's the output itself.
  const std::string row =
      w.contains("output") ? w["output"].get<std::string>() : w["state"].get<std::string>() + "+";
  return "d " + row + " / d " + w["by"].get<std::string>() + " at " + w["point"].get<std::string>();
}

void order_text(std::string& out, const json& o, const char* name, bool second) {
  out += std::string("  ") + name + ": ";
  if (o["worst"].is_null()) {
    out += "nothing compared";
  } else {
    const json& w = o["worst"];
    out += "worst relative error " + g(w["error"], "%.3g") + " (" + where(w, second) + ": " +
           g(w["analytic"], "%.9g") + " against " + g(w["numeric"], "%.9g") +
           " by central differences), " + std::to_string(o["compared"].get<int>()) +
           " entries compared";
  }
  if (o["kinks"].get<int>() > 0)
    out += "; " + std::to_string(o["kinks"].get<int>()) +
           " at a kink not compared (first: " + where(o["first_kink"], second) + ")";
  out += "\n";
}

void rank_text(std::string& out, const json& r, const char* name, int nx) {
  const json& s = r["singular_values"];
  out += std::string("  ") + name + ": rank " + std::to_string(r["rank"].get<int>()) + " of " +
         std::to_string(nx) + (r["full"].get<bool>() ? "" : " (not full)");
  if (!s.empty())
    out += ", singular values " + g(s.front(), "%.3g") + " to " + g(s.back(), "%.3g") +
           " (zero below " + g(r["tolerance"], "%.0e") + " of the largest)";
  out += "\n";
}

// The compiled model FILE names (a file: a '/' in it or .json at its end, as for a scenario's
// plant.model; otherwise a built-in model's name), or nothing once the reason is on stderr.
std::shared_ptr<const engine::CompiledModel> load_model(const std::string& file) {
  if (file != "-" && !names_a_file(file)) {
    if (const api::BuiltinModel* m = api::find_model(file)) return m->compiled;
    std::fprintf(stderr,
                 "tubeguard model: no built-in model '%s' (a file's name has a '/' or ends in "
                 ".json)\n",
                 api::safe_excerpt(file).c_str());
    return nullptr;
  }
  std::string error;
  const auto text = read_document(file, error);
  if (!text) {
    std::fprintf(stderr, "tubeguard: %s\n", error.c_str());
    return nullptr;
  }
  try {
    return api::load_model_document(api::parse_json_text(*text), "");
  } catch (const api::ScenarioError& e) {
    std::fprintf(stderr, "tubeguard: %s: %s\n", file.c_str(), e.what());
    return nullptr;
  }
}

std::string model_report_text(const json& r);

std::string count(int n, const char* what) {
  return std::to_string(n) + " " + what + (n == 1 ? "" : "s");
}

}  // namespace

int cli_model(int argc, char** argv) {
  ModelArgs args;
  if (const auto message = parse_args(argc, argv, args)) return usage(message->c_str());
  const auto model = load_model(args.file);
  if (!model) return 2;
  const std::vector<double> setpoint = args.setpoint.value_or(std::vector<double>{});
  engine::ModelReport report;
  try {
    report = api::check_model_document(model, setpoint, "--setpoint");
  } catch (const api::ScenarioError& e) {
    return usage(e.what());
  }
  const json j = api::model_report_json(report, api::model_names(engine::spec(*model)));
  if (args.json) {
    std::puts(j.dump(2).c_str());
    return 0;
  }
  const engine::Dims d = report.dims;
  std::printf("model %s: %s, %s, %s\n%s", api::safe_excerpt(engine::spec(*model).name).c_str(),
              count(d.nx, "state").c_str(), count(d.nu, "input").c_str(),
              count(d.ny, "output").c_str(), model_report_text(j).c_str());
  return 0;
}

namespace {

// The report as text, from its JSON: the two forms say the same.
std::string model_report_text(const json& r) {
  const int nx = r["dims"]["nx"].get<int>();
  std::string out;
  const json& eq = r["equilibrium"];
  // The outputs it holds, and with fewer inputs than outputs which ones: the tracked first.
  json held_names = json::array(), held_setpoints = json::object();
  for (const json& name : eq["held"]) {
    held_names.push_back(name);
    held_setpoints[name.get<std::string>()] = r["setpoint"][name.get<std::string>()];
  }
  out += "equilibrium at " + assignments(held_names, held_setpoints);
  if (held_names.size() < r["outputs"].size())
    out += " (" + count(static_cast<int>(held_names.size()), "output") + " of " +
           std::to_string(r["outputs"].size()) +
           " held, as many as there are inputs, the tracked one first)";
  out += ": ";
  out += eq["converged"].get<bool>()
             ? "found in " + count(eq["iterations"].get<int>(), "iteration")
             : "none found (residual " + g(eq["residual"], "%.3g") + " after " +
                   count(eq["iterations"].get<int>(), "iteration") + "; the nearest point)";
  out += "\n  states: " + assignments(r["states"], eq["x"]) +
         "\n  inputs: " + assignments(r["inputs"], eq["u"]) +
         "\n  u_ss of the plant: " + assignments(r["inputs"], eq["u_ss"]) + "\n";
  const json& lin = r["linearisation"];
  out += "linearisation there (x+ = A x + B u, y = C x):\n  eigenvalues of A:";
  std::string moduli;
  for (const json& l : lin["eigenvalues"]) {
    out += " " + g(l["re"]);
    if (!l["im"].is_null() && l["im"].get<double>() != 0.0)
      out += (l["im"].get<double>() > 0 ? "+" : "-") + g(std::abs(l["im"].get<double>())) + "i";
    moduli += " " + g(l["modulus"]);
  }
  out += "\n  moduli:" + moduli + ": " +
         (lin["stable"].get<bool>() ? "stable (every |lambda| < 1)" : "not stable") + "\n";
  rank_text(out, r["controllability"], "controllability [B AB ..]", nx);
  rank_text(out, r["observability"], "observability [C; CA; ..]", nx);
  const json& d = r["derivatives"];
  out += "derivative check at " + std::to_string(d["points"].size()) +
         " points (the equilibrium, x0 and samples inside the bounds):\n";
  order_text(out, d["first"], "first order (Jacobian)", false);
  order_text(out, d["second"], "second order (Hessian of lambda^T f)", true);
  return out;
}

}  // namespace
}  // namespace tubeguard::app
