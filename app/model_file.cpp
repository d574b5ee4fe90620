#include "app/model_file.hpp"

#include "api/json_text.hpp"
#include "api/scenario.hpp"
#include "app/cli.hpp"

namespace tubeguard::app {

bool names_a_file(std::string_view model) {
  return model.find('/') != std::string_view::npos ||
         (model.size() > 5 && model.substr(model.size() - 5) == ".json");
}

void inline_model_file(nlohmann::json& scenario, const std::filesystem::path& dir) {
  if (!scenario.is_object() || !scenario.contains("plant")) return;
  nlohmann::json& plant = scenario["plant"];
  // A recorded plant's record file, relative to the scenario's folder too.
  if (plant.is_object() && plant.contains("recorded") && plant["recorded"].is_string()) {
    const std::string name = plant["recorded"].get<std::string>();
    std::string error;
    const auto text = read_document((dir / name).string(), error);
    if (!text) throw api::ScenarioError("plant.recorded", error);
    try {
      plant["recorded"] = api::parse_json_text(*text);
    } catch (const api::ScenarioError& e) {
      throw api::ScenarioError("plant.recorded", name + ": " + e.what());
    }
  }
  if (!plant.is_object() || !plant.contains("model") || !plant["model"].is_string()) return;
  const std::string name = plant["model"].get<std::string>();
  if (!names_a_file(name)) return;
  std::string error;
  const auto text = read_document((dir / name).string(), error);
  if (!text) throw api::ScenarioError("plant.model", error);
  try {
    plant["model"] = api::parse_json_text(*text);
  } catch (const api::ScenarioError& e) {
    throw api::ScenarioError("plant.model", name + ": " + e.what());
  }
}

}  // namespace tubeguard::app
