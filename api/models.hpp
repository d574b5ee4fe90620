// The library of built-in models: the documents of engine/models/*.json, compiled into the
// binary at build time (nothing is read from the tree or the disk at run time) and parsed once,
// at first use, as any document is.
#pragma once

#include <cstddef>
#include <memory>
#include <nlohmann/json.hpp>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "engine/model.hpp"

namespace tubeguard::api {

// NOLINTNEXTLINE(bugprone-exception-escape): json's move checks invariants, as Campaign's does
struct BuiltinModel {
  std::string name;         // the document's name, which is its file's
  nlohmann::json document;  // as shipped
  engine::ModelSpec spec;
  std::shared_ptr<const engine::CompiledModel> compiled;
};

// Null when no built-in model has that name.
const BuiltinModel* find_model(std::string_view name);
// Every built-in model, sorted by name.
std::vector<const BuiltinModel*> all_models();

// The bytes of model memory one run of `model` holds (engine::memory_bytes): its plant's own,
// and the compiled model's unless it is a built-in one, which the library holds once for the
// process whatever runs of it there are (what the service's --max-model-memory counts).
std::size_t run_model_bytes(const engine::CompiledModel& model);

// What GET /v1/models lists of a model: its name, summary, source, dims and the names and units
// of its states, inputs and outputs, and its parameters' defaults.
nlohmann::json model_listing(const BuiltinModel& model);

namespace detail {
struct EmbeddedModel {
  const char* file;  // its name in engine/models/, without ".json"
  const char* text;
};
// The generated embedded_models.cpp: the files of engine/models/, sorted by name.
std::span<const EmbeddedModel> embedded_models();
}  // namespace detail

}  // namespace tubeguard::api
