#include "api/models.hpp"

#include <algorithm>
#include <stdexcept>

#include "api/json_text.hpp"
#include "api/model_document.hpp"

namespace tubeguard::api {

using nlohmann::json;

namespace {

// A shipped document that does not parse is a fault of the build, not of a user: it throws a
// logic_error naming the file, at first use (tests/api/model_document_test.cpp parses them all).
BuiltinModel load(const detail::EmbeddedModel& file) {
  const std::string path = std::string(file.file) + ".json";
  BuiltinModel m;
  try {
    m.document = parse_json_text(file.text);
    m.spec = parse_model_document(m.document, "");
    m.compiled = compile_model_spec(m.spec, "");
  } catch (const std::exception& e) {
    throw std::logic_error("engine/models/" + path + ": " + e.what());
  }
  if (m.spec.name != file.file)
    throw std::logic_error("engine/models/" + path + ": its name is \"" + m.spec.name + "\"");
  m.name = m.spec.name;
  return m;
}

// Parsed once, on the first call from any thread.
const std::vector<BuiltinModel>& library() {
  static const std::vector<BuiltinModel> models = [] {
    std::vector<BuiltinModel> out;
    for (const detail::EmbeddedModel& file : detail::embedded_models()) out.push_back(load(file));
    std::sort(out.begin(), out.end(),
              [](const BuiltinModel& a, const BuiltinModel& b) { return a.name < b.name; });
    return out;
  }();
  return models;
}

// name and unit of each.
template <typename T>
json named(const std::vector<T>& items) {
  json out = json::array();
  for (const T& x : items) out.push_back({{"name", x.name}, {"unit", x.unit}});
  return out;
}

}  // namespace

const BuiltinModel* find_model(std::string_view name) {
  for (const BuiltinModel& m : library())
    if (m.name == name) return &m;
  return nullptr;
}

std::size_t run_model_bytes(const engine::CompiledModel& model) {
  const engine::ModelBytes m = engine::memory_bytes(model);
  for (const BuiltinModel& b : library())
    if (b.compiled.get() == &model) return m.plant;
  return m.compiled + m.plant;
}

std::vector<const BuiltinModel*> all_models() {
  std::vector<const BuiltinModel*> out;
  for (const BuiltinModel& m : library()) out.push_back(&m);
  return out;
}

json model_listing(const BuiltinModel& model) {
  const engine::ModelSpec& s = model.spec;
  json params = json::array();
  for (const engine::ModelParam& p : s.params)
    params.push_back({{"name", p.name}, {"value", p.value}, {"unit", p.unit}});
  return {{"name", model.name},
          {"summary", s.summary},
          {"source", s.source},
          {"dims", {{"nx", s.states.size()}, {"ny", s.outputs.size()}, {"nu", s.inputs.size()}}},
          {"states", named(s.states)},
          {"inputs", named(s.inputs)},
          {"outputs", named(s.outputs)},
          {"params", params}};
}

}  // namespace tubeguard::api
