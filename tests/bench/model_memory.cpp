// What one session holds through its model document, counted (engine::memory_bytes,
// api::run_model_bytes: what the service's --max-model-memory adds up) and measured (glibc's
// mallinfo2 before and after; this program does not link tcmalloc), for the largest documents
// the bounds accept and for the built-in coupled tanks. The session's controller (Ipopt's
// objects, made at the first solve) is measured beside it: it is not the model's.
#include <malloc.h>

#include <cstdio>
#include <nlohmann/json.hpp>

#include "api/models.hpp"
#include "api/scenario.hpp"
#include "engine/model.hpp"
#include "engine/session.hpp"
#include "tests/api/maximal_document.hpp"

namespace {

using namespace tubeguard;
using nlohmann::json;

std::size_t allocated() {
  const struct mallinfo2 m = mallinfo2();
  return m.uordblks + m.hblkhd;
}

double mib(std::size_t b) { return static_cast<double>(b) / (1024.0 * 1024.0); }

void session_figures(const char* label, const json& doc) {
  const std::size_t before = allocated();
  api::Scenario s = api::parse_scenario(doc);
  const std::size_t parsed = allocated();
  const engine::CompiledModel& model = *s.run.plant.compiled;
  const engine::ModelBytes m = engine::memory_bytes(model);
  const std::size_t charged = api::run_model_bytes(model);
  std::size_t made = 0, stepped = 0;
  {
    engine::Session session(s.run);
    made = allocated();
    session.step();
    stepped = allocated();
  }
  const engine::TapeFigures t = engine::tape_figures(model);
  std::printf(
      "%s: tapes %zu and %zu entries (%zu, %zu varying)\n"
      "  counted: compiled model %zu B (%.2f MiB), plant %zu B (%.2f MiB); charged per session "
      "%zu B (%.2f MiB)\n"
      "  measured: the parsed scenario %zu B (%.2f MiB), the session made %zu B (%.2f MiB), "
      "after its first step %zu B (%.2f MiB)\n",
      label, t.model_length, t.true_length, t.model_varying, t.true_varying, m.compiled,
      mib(m.compiled), m.plant, mib(m.plant), charged, mib(charged), parsed - before,
      mib(parsed - before), made - parsed, mib(made - parsed), stepped - parsed,
      mib(stepped - parsed));
}

json scenario(const json& model, int horizon = 20) {
  json doc = {{"name", "memory"}, {"duration", 1.0}, {"controller", {{"horizon", horizon}}}};
  if (!model.is_null()) doc["plant"] = {{"model", model}};
  return doc;
}

}  // namespace

int main() {
  std::printf("model memory of one session (horizon 20)\n");
  api::parse_scenario(scenario(nullptr));  // the library of built-in models, loaded once
  session_figures("coupled_tanks (built in: its compiled model is the library's, not charged)",
                  scenario(nullptr));
  const int narrow = testing::maximal_terms(8, 2);
  std::printf("maximal document, 8 states, 2 inputs: %d products over the equations, rk4 x 100\n",
              narrow);
  session_figures("  8 states, 2 inputs", scenario(testing::maximal_document(8, 2, narrow)));
  // The Hessian's per-direction lists grow with the vars (one list of each entry per var): the
  // most states and inputs (8 each, engine::kMaxDim) make them the longest.
  const int wide = testing::maximal_terms(8, 8);
  std::printf("maximal document, 8 states, 8 inputs: %d products over the equations, rk4 x 100\n",
              wide);
  session_figures("  8 states, 8 inputs", scenario(testing::maximal_document(8, 8, wide)));
  // The controller's own memory at the bounds (not the model's: the model memory does not count
  // it): the most states and inputs at the largest horizon a server allows, on a small model.
  json small = testing::maximal_document(8, 8, 16);
  small["dynamics"]["substeps"] = 1;
  std::printf("controller at the bounds: 8 states, 8 inputs, horizon 100, a small model\n");
  session_figures("  8 states, 8 inputs, N = 100", scenario(small, 100));
  return 0;
}
