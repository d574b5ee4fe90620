// The sections of a scenario that parse in files of their own (api/scenario.cpp parses the rest
// and calls these in the document's order).
#pragma once

#include <nlohmann/json.hpp>

#include "api/external.hpp"
#include "api/scenario.hpp"
#include "engine/plant.hpp"

namespace tubeguard::api {

// "detectors": the watching detectors, for a plant of nx states and ny outputs
// (api/scenario_detectors.cpp).
void parse_detectors(const nlohmann::json* v, Scenario& s, int nx, int ny);
// "attacks" (api/scenario_attacks.cpp).
void parse_attacks(const nlohmann::json* v, Scenario& s, int ny, int nu);

// "plant.external" (`path`), for a plant of dt, ny outputs and nu inputs
// (api/scenario_external.cpp).
ExternalConfig parse_external(const nlohmann::json& v, const std::string& path, double dt, int ny,
                              int nu);

}  // namespace tubeguard::api
