// Tests of model documents (api/CONTRACT.md, "Plant models") as api/model_document reads them:
// the contract's example, the defaults, one table row per rule with the path it names, the
// bounds at their limits, and the shipped documents of engine/models/.
#include "api/model_document.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "api/json_text.hpp"
#include "api/models.hpp"
#include "api/scenario.hpp"

namespace tubeguard::api {
namespace {

using nlohmann::json;
namespace eng = tubeguard::engine;

// The example of the contract's "Plant models", verbatim.
constexpr const char* kExample = R"json({
  "name": "coupled_tanks",
  "summary": "two coupled tanks, pump into tank 1",
  "source": "Chamanbaz, Dabbene, Bouffanais, 'A physics-based attack detection technique ...'",
  "dt": 0.1,
  "states": [
    {"name": "h1", "unit": "m", "x0": 0.0, "clamp": [0, null], "limit": 1.0},
    {"name": "h2", "unit": "m", "x0": 0.0, "clamp": [0, null], "limit": 1.0}
  ],
  "inputs": [
    {"name": "u", "unit": "", "bounds": [0, 1], "weight": 0.1}
  ],
  "outputs": [
    {"name": "h1", "unit": "m", "setpoint": 0.8, "bounds": [0, 1]},
    {"name": "h2", "unit": "m", "setpoint": 0.8, "bounds": [0, 1]}
  ],
  "tracked_output": "h2",
  "params": [
    {"name": "alpha1", "value": 1.75, "positive": true, "source": "the paper, Sec. 5"},
    {"name": "alpha2", "value": 0.1544, "positive": true}
  ],
  "defines": [
    {"name": "q12", "expr": "alpha2*sqrt(h1)"}
  ],
  "dynamics": {
    "map": ["h1 + dt*(alpha1*u - alpha2*sqrt(h1))", "h2 + dt*alpha2*(sqrt(h1) - sqrt(h2))"]
  }
})json";

json example() { return parse_json_text(kExample); }

// The smallest document: one state, one input, one output.
json minimal() {
  return json::parse(R"({"name": "m", "states": [{"name": "x"}],
    "inputs": [{"name": "u", "bounds": [-1, 1]}], "outputs": [{"name": "x"}],
    "dynamics": {"ode": ["-x + u"]}})");
}

// The error parse_model_document raises, as "path: message", or "" when it accepts.
std::string error_of(const json& doc, const std::string& path = "plant.model") {
  try {
    parse_model_document(doc, path);
  } catch (const ScenarioError& e) {
    return e.what();
  }
  return "";
}

TEST(ModelDocument, TheContractsExampleReadsAsWritten) {
  const eng::ModelSpec m = parse_model_document(example(), "plant.model");
  EXPECT_EQ(m.name, "coupled_tanks");
  EXPECT_EQ(m.summary, "two coupled tanks, pump into tank 1");
  EXPECT_EQ(m.dt, 0.1);
  ASSERT_EQ(m.states.size(), 2u);
  EXPECT_EQ(m.states[1].name, "h2");
  EXPECT_EQ(m.states[1].unit, "m");
  EXPECT_EQ(m.states[0].clamp.lo, 0.0);
  EXPECT_EQ(m.states[0].clamp.hi, eng::kInf);
  EXPECT_EQ(m.states[0].limit, 1.0);
  ASSERT_EQ(m.inputs.size(), 1u);
  EXPECT_EQ(m.inputs[0].bounds.lo, 0.0);
  EXPECT_EQ(m.inputs[0].bounds.hi, 1.0);
  EXPECT_EQ(m.inputs[0].weight, 0.1);
  ASSERT_EQ(m.outputs.size(), 2u);
  EXPECT_EQ(m.outputs[1].expr, "h2");
  EXPECT_EQ(m.outputs[1].setpoint, 0.8);
  EXPECT_EQ(m.tracked_output, 1);
  ASSERT_EQ(m.params.size(), 2u);
  EXPECT_EQ(m.params[0].name, "alpha1");
  EXPECT_EQ(m.params[0].value, 1.75);
  EXPECT_TRUE(m.params[0].positive);
  ASSERT_EQ(m.defines.size(), 1u);
  EXPECT_EQ(m.defines[0].expr, "alpha2*sqrt(h1)");
  EXPECT_EQ(m.dynamics.kind, eng::ModelDynamics::Kind::map);
  ASSERT_EQ(m.dynamics.equations.size(), 2u);
  EXPECT_EQ(m.dynamics.equations[1], "h2 + dt*alpha2*(sqrt(h1) - sqrt(h2))");
  EXPECT_FALSE(m.true_dynamics.has_value());
}

// The first JSON block after "## Plant models" in CONTRACT.md.
std::string contract_example() {
  std::ifstream in(TUBEGUARD_CONTRACT);
  std::string line, block;
  bool section = false, inside = false;
  while (std::getline(in, line)) {
    if (line == "## Plant models") section = true;
    if (section && inside && line == "```") return block;
    if (inside) block += line + "\n";
    if (section && line == "```json") inside = true;
  }
  return "";
}

TEST(ModelDocument, TheContractShowsThisExample) {
  const std::string text = contract_example();
  ASSERT_FALSE(text.empty()) << "no JSON block under CONTRACT.md's \"## Plant models\"";
  EXPECT_EQ(parse_json_text(text), example());
}

TEST(ModelDocument, DefaultsAreTheContracts) {
  const eng::ModelSpec m = parse_model_document(minimal(), "plant.model");
  EXPECT_EQ(m.summary, "");
  EXPECT_EQ(m.source, "");
  EXPECT_EQ(m.dt, 0.1);
  EXPECT_EQ(m.smoothing, 1e-6);
  EXPECT_EQ(m.states[0].unit, "");
  EXPECT_EQ(m.states[0].x0, 0.0);
  EXPECT_EQ(m.states[0].clamp.lo, -eng::kInf);
  EXPECT_EQ(m.states[0].clamp.hi, eng::kInf);
  EXPECT_EQ(m.states[0].limit, eng::kInf);
  EXPECT_EQ(m.inputs[0].weight, 0.1);
  EXPECT_EQ(m.outputs[0].expr, "x");
  EXPECT_EQ(m.outputs[0].setpoint, 0.0);
  EXPECT_EQ(m.outputs[0].bounds.lo, -eng::kInf);
  EXPECT_EQ(m.outputs[0].bounds.hi, eng::kInf);
  EXPECT_EQ(m.tracked_output, 0);
  EXPECT_TRUE(m.params.empty());
  EXPECT_TRUE(m.defines.empty());
  EXPECT_EQ(m.dynamics.kind, eng::ModelDynamics::Kind::ode);
  EXPECT_EQ(m.dynamics.integrator, eng::ModelDynamics::Integrator::euler);
  EXPECT_EQ(m.dynamics.substeps, 1);
}

TEST(ModelDocument, OdeTakesItsIntegratorSubstepsAndTrueDynamics) {
  json d = minimal();
  d["dynamics"]["integrator"] = "rk4";
  d["dynamics"]["substeps"] = 10;
  d["true_dynamics"] = {{"map", {"x + dt*(u - 2*x)"}}};
  d["smoothing"] = 1e-3;
  const eng::ModelSpec m = parse_model_document(d, "plant.model");
  EXPECT_EQ(m.dynamics.integrator, eng::ModelDynamics::Integrator::rk4);
  EXPECT_EQ(m.dynamics.substeps, 10);
  ASSERT_TRUE(m.true_dynamics.has_value());
  EXPECT_EQ(m.true_dynamics->kind, eng::ModelDynamics::Kind::map);
  EXPECT_EQ(m.true_dynamics->equations, std::vector<std::string>{"x + dt*(u - 2*x)"});
  EXPECT_EQ(m.smoothing, 1e-3);
}

struct Case {
  const char* what;
  std::function<void(json&)> change;  // of the example
  const char* error;
};

// One row per rule: the change to the example and the whole error it gives.
const Case kCases[] = {
    {"not an object", [](json& d) { d = json::array(); },
     "plant.model: must be an object, not an array"},
    {"unknown key", [](json& d) { d["colour"] = 1; }, "plant.model.colour: unknown key"},
    {"no name", [](json& d) { d.erase("name"); }, "plant.model.name: is required"},
    {"name not a string", [](json& d) { d["name"] = 3; },
     "plant.model.name: must be a string, not a number"},
    {"name not an identifier", [](json& d) { d["name"] = "2tanks"; },
     "plant.model.name: must be a name of 1 to 64 of A-Z, a-z, 0-9 and _, not starting with a "
     "digit, not \"2tanks\""},
    {"name too long", [](json& d) { d["name"] = std::string(65, 'a'); },
     "plant.model.name: must be a name of 1 to 64 of A-Z, a-z, 0-9 and _, not starting with a "
     "digit, not \"aaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaa\u2026\""},
    {"summary too long", [](json& d) { d["summary"] = std::string(4097, 's'); },
     "plant.model.summary: must be at most 4096 bytes, not 4097"},
    {"source not text", [](json& d) { d["source"] = json::array(); },
     "plant.model.source: must be a string, not an array"},
    {"dt zero", [](json& d) { d["dt"] = 0; }, "plant.model.dt: must be > 0"},
    {"dt too long", [](json& d) { d["dt"] = 4000; },
     "plant.model.dt: must be between 1e-6 and 3600"},
    {"smoothing zero", [](json& d) { d["smoothing"] = 0.0; }, "plant.model.smoothing: must be > 0"},
    {"no states", [](json& d) { d.erase("states"); }, "plant.model.states: is required"},
    {"states empty", [](json& d) { d["states"] = json::array(); },
     "plant.model.states: must not be empty"},
    {"states not an array", [](json& d) { d["states"] = json::object(); },
     "plant.model.states: must be an array, not an object"},
    {"nine states", [](json& d) { d["states"] = json(std::vector<json>(9, d["states"][0])); },
     "plant.model.states: at most 8 states, not 9"},
    {"state unknown key", [](json& d) { d["states"][1]["max"] = 2; },
     "plant.model.states[1].max: unknown key"},
    {"state without a name", [](json& d) { d["states"][1].erase("name"); },
     "plant.model.states[1].name: is required"},
    {"state unit too long", [](json& d) { d["states"][0]["unit"] = std::string(65, 'm'); },
     "plant.model.states[0].unit: must be at most 64 bytes, not 65"},
    {"state x0 not a number", [](json& d) { d["states"][0]["x0"] = "0"; },
     "plant.model.states[0].x0: must be a number, not a string"},
    {"state x0 outside the clamp", [](json& d) { d["states"][0]["x0"] = -0.5; },
     "plant.model.states[0].x0: must be within the state's clamp"},
    {"clamp not a pair", [](json& d) { d["states"][0]["clamp"] = {0}; },
     "plant.model.states[0].clamp: must be a pair [lo, hi] (null: unbounded)"},
    {"clamp reversed",
     [](json& d) {
       d["states"][0]["clamp"] = {1, 0};
     },
     "plant.model.states[0].clamp: lower bound must be < upper bound"},
    {"clamp end not a number",
     [](json& d) {
       d["states"][0]["clamp"] = {0, "top"};
     },
     "plant.model.states[0].clamp[1]: must be a number, not a string"},
    {"limit huge", [](json& d) { d["states"][0]["limit"] = 1e7; },
     "plant.model.states[0].limit: must be between -1e6 and 1e6"},
    {"no inputs", [](json& d) { d.erase("inputs"); }, "plant.model.inputs: is required"},
    {"input without bounds", [](json& d) { d["inputs"][0].erase("bounds"); },
     "plant.model.inputs[0].bounds: is required"},
    {"input bounds unbounded",
     [](json& d) {
       d["inputs"][0]["bounds"] = {0, nullptr};
     },
     "plant.model.inputs[0].bounds[1]: must be a number, not null"},
    {"input weight zero", [](json& d) { d["inputs"][0]["weight"] = 0; },
     "plant.model.inputs[0].weight: must be > 0"},
    {"input unknown key", [](json& d) { d["inputs"][0]["rate"] = 1; },
     "plant.model.inputs[0].rate: unknown key"},
    {"no outputs", [](json& d) { d.erase("outputs"); }, "plant.model.outputs: is required"},
    {"output repeated", [](json& d) { d["outputs"][1]["name"] = "h1"; },
     "plant.model.outputs[1].name: repeats \"h1\", the name of outputs[0]"},
    {"output of no state", [](json& d) { d["outputs"][1]["name"] = "level"; },
     "plant.model.outputs[1].name: is not the name of a state: an output that computes its "
     "value from the states needs `expr`"},
    {"output bounds reversed",
     [](json& d) {
       d["outputs"][0]["bounds"] = {nullptr, -1e7};
     },
     "plant.model.outputs[0].bounds[1]: must be between -1e6 and 1e6"},
    {"output setpoint not finite", [](json& d) { d["outputs"][0]["setpoint"] = true; },
     "plant.model.outputs[0].setpoint: must be a number, not a boolean"},
    {"tracked output unknown", [](json& d) { d["tracked_output"] = "h3"; },
     "plant.model.tracked_output: no such output: \"h3\""},
    {"param without value", [](json& d) { d["params"][1].erase("value"); },
     "plant.model.params[1].value: is required"},
    {"param not positive", [](json& d) { d["params"][1]["value"] = 0.0; },
     "plant.model.params[1].value: must be > 0 (positive is true)"},
    {"param outside its range", [](json& d) { d["params"][0]["max"] = 1.5; },
     "plant.model.params[0].value: must be between min and max (-inf and 1.5)"},
    {"param range reversed",
     [](json& d) {
       d["params"][0]["min"] = 2;
       d["params"][0]["max"] = 1;
     },
     "plant.model.params[0].max: must be >= min"},
    {"param positive not a boolean", [](json& d) { d["params"][0]["positive"] = 1; },
     "plant.model.params[0].positive: must be true or false, not a number"},
    {"param unknown key", [](json& d) { d["params"][0]["default"] = 1; },
     "plant.model.params[0].default: unknown key"},
    {"param named as a state", [](json& d) { d["params"][1]["name"] = "h2"; },
     "plant.model.params[1].name: repeats \"h2\", the name of states[1]"},
    {"state named as another", [](json& d) { d["states"][1]["name"] = "h1"; },
     "plant.model.states[1].name: repeats \"h1\", the name of states[0]"},
    {"input named as a state", [](json& d) { d["inputs"][0]["name"] = "h1"; },
     "plant.model.inputs[0].name: repeats \"h1\", the name of states[0]"},
    {"define named as a param", [](json& d) { d["defines"][0]["name"] = "alpha2"; },
     "plant.model.defines[0].name: repeats \"alpha2\", the name of params[1]"},
    {"a name reserved: dt", [](json& d) { d["params"][0]["name"] = "dt"; },
     "plant.model.params[0].name: \"dt\" is reserved (dt, pi and the functions' names)"},
    {"a name reserved: a function", [](json& d) { d["defines"][0]["name"] = "sqrt"; },
     "plant.model.defines[0].name: \"sqrt\" is reserved (dt, pi and the functions' names)"},
    {"define without expr", [](json& d) { d["defines"][0].erase("expr"); },
     "plant.model.defines[0].expr: is required"},
    {"define expr empty", [](json& d) { d["defines"][0]["expr"] = " "; },
     "plant.model.defines[0].expr: must not be empty"},
    {"define expr a number", [](json& d) { d["defines"][0]["expr"] = 1; },
     "plant.model.defines[0].expr: must be a string, not a number"},
    {"defines not an array", [](json& d) { d["defines"] = "q12"; },
     "plant.model.defines: must be an array, not a string"},
    {"no dynamics", [](json& d) { d.erase("dynamics"); }, "plant.model.dynamics: is required"},
    {"dynamics neither", [](json& d) { d["dynamics"] = json::object(); },
     "plant.model.dynamics: must have \"ode\" or \"map\""},
    {"dynamics both", [](json& d) { d["dynamics"]["ode"] = d["dynamics"]["map"]; },
     "plant.model.dynamics.map: cannot be given with \"ode\""},
    {"dynamics unknown key", [](json& d) { d["dynamics"]["method"] = "rk4"; },
     "plant.model.dynamics.method: unknown key"},
    {"a state without an equation", [](json& d) { d["dynamics"]["map"].erase(1); },
     "plant.model.dynamics.map: must have one equation per state (2), not 1"},
    {"an equation not a string", [](json& d) { d["dynamics"]["map"][1] = 0; },
     "plant.model.dynamics.map[1]: must be a string, not a number"},
    {"equations not an array", [](json& d) { d["dynamics"]["map"] = "h1"; },
     "plant.model.dynamics.map: must be an array, not a string"},
    {"integrator of a map", [](json& d) { d["dynamics"]["integrator"] = "rk4"; },
     "plant.model.dynamics.integrator: does not apply to a map"},
    {"substeps of a map", [](json& d) { d["dynamics"]["substeps"] = 2; },
     "plant.model.dynamics.substeps: does not apply to a map"},
    {"integrator unknown",
     [](json& d) {
       d["dynamics"] = {{"ode", {"u", "h1"}}, {"integrator", "rk45"}};
     },
     "plant.model.dynamics.integrator: must be \"euler\" or \"rk4\", not \"rk45\""},
    {"substeps 101",
     [](json& d) {
       d["dynamics"] = {{"ode", {"u", "h1"}}, {"substeps", 101}};
     },
     "plant.model.dynamics.substeps: must be between 1 and 100"},
    {"substeps 0",
     [](json& d) {
       d["dynamics"] = {{"ode", {"u", "h1"}}, {"substeps", 0}};
     },
     "plant.model.dynamics.substeps: must be between 1 and 100"},
    {"substeps fractional",
     [](json& d) {
       d["dynamics"] = {{"ode", {"u", "h1"}}, {"substeps", 1.5}};
     },
     "plant.model.dynamics.substeps: must be an integer"},
    {"true dynamics short",
     [](json& d) {
       d["true_dynamics"] = {{"ode", {"u"}}};
     },
     "plant.model.true_dynamics.ode: must have one equation per state (2), not 1"},
    {"true dynamics not an object", [](json& d) { d["true_dynamics"] = json::array(); },
     "plant.model.true_dynamics: must be an object, not an array"},
    {"output unknown key", [](json& d) { d["outputs"][0]["noise"] = 0.1; },
     "plant.model.outputs[0].noise: unknown key"},
    {"define unknown key", [](json& d) { d["defines"][0]["unit"] = "m"; },
     "plant.model.defines[0].unit: unknown key"},
    {"define not an object", [](json& d) { d["defines"][0] = "q12 = h1"; },
     "plant.model.defines[0]: must be an object, not a string"},
    {"tracked output not a string", [](json& d) { d["tracked_output"] = 1; },
     "plant.model.tracked_output: must be a string, not a number"},
    {"param value not finite", [](json& d) { d["params"][0]["value"] = nullptr; },
     "plant.model.params[0].value: must be a number, not null"},
    {"param source too long", [](json& d) { d["params"][0]["source"] = std::string(4097, 'p'); },
     "plant.model.params[0].source: must be at most 4096 bytes, not 4097"},
    {"true dynamics unknown key",
     [](json& d) {
       d["true_dynamics"] = {{"map", d["dynamics"]["map"]}, {"noise", 1}};
     },
     "plant.model.true_dynamics.noise: unknown key"},
    {"expression too long", [](json& d) { d["dynamics"]["map"][0] = std::string(65537, '1'); },
     "plant.model.dynamics.map[0]: must be at most 65536 bytes, not 65537"},
};

TEST(ModelDocument, EachRuleNamesItsPath) {
  for (const Case& c : kCases) {
    json d = example();
    c.change(d);
    EXPECT_EQ(error_of(d), c.error) << c.what;
  }
}

TEST(ModelDocument, AtTheTopThePathIsTheKey) {
  json d = example();
  d["states"][0]["x0"] = "0";
  EXPECT_EQ(error_of(d, ""), "states[0].x0: must be a number, not a string");
  d = example();
  d["params"][1]["name"] = "h2";
  EXPECT_EQ(error_of(d, ""), "params[1].name: repeats \"h2\", the name of states[1]");
}

// Every bound at its limit in one document, and one past each.
json at_the_limits() {
  json d = minimal();
  d["states"] = json::array();
  d["outputs"] = json::array();
  d["dynamics"] = {{"ode", json::array()}, {"integrator", "rk4"}, {"substeps", 100}};
  for (int i = 0; i < 8; ++i) {
    const std::string x = "x" + std::to_string(i);
    d["states"].push_back({{"name", x}});
    d["outputs"].push_back({{"name", x}});
    d["dynamics"]["ode"].push_back("-" + x);
  }
  d["inputs"] = json::array();
  for (int i = 0; i < 8; ++i)
    d["inputs"].push_back({{"name", "u" + std::to_string(i)}, {"bounds", {0, 1}}});
  for (int i = 0; i < 64; ++i) {
    d["params"].push_back({{"name", "p" + std::to_string(i)}, {"value", i}});
    d["defines"].push_back({{"name", "d" + std::to_string(i)}, {"expr", "p" + std::to_string(i)}});
  }
  std::string big = "x0";
  while (big.size() + 4 <= 65536) big += " + 0";
  big.resize(65536, ' ');
  d["dynamics"]["ode"][0] = big;
  d["name"] = std::string(64, 'n');
  d["summary"] = std::string(4096, 's');
  return d;
}

TEST(ModelDocument, TheBoundsAtTheirLimitsTogetherAreAccepted) {
  const json d = at_the_limits();
  const eng::ModelSpec m = parse_model_document(d, "plant.model");
  EXPECT_EQ(m.states.size(), 8u);
  EXPECT_EQ(m.inputs.size(), 8u);
  EXPECT_EQ(m.outputs.size(), 8u);
  EXPECT_EQ(m.params.size(), 64u);
  EXPECT_EQ(m.defines.size(), 64u);
  EXPECT_EQ(m.dynamics.substeps, 100);
  EXPECT_EQ(m.dynamics.equations[0].size(), 65536u);
}

TEST(ModelDocument, OnePastEachBoundIsRefused) {
  const std::vector<std::pair<std::function<void(json&)>, std::string>> past = {
      {[](json& d) {
         d["params"].push_back({{"name", "p64"}, {"value", 0}});
       },
       "plant.model.params: at most 64 params, not 65"},
      {[](json& d) {
         d["defines"].push_back({{"name", "d64"}, {"expr", "1"}});
       },
       "plant.model.defines: at most 64 defines, not 65"},
      {[](json& d) {
         d["inputs"].push_back({{"name", "u8"}, {"bounds", {0, 1}}});
       },
       "plant.model.inputs: at most 8 inputs, not 9"},
      {[](json& d) {
         d["outputs"].push_back({{"name", "x0"}});
       },
       "plant.model.outputs: at most 8 outputs, not 9"},
      {[](json& d) { d["dynamics"]["substeps"] = 101; },
       "plant.model.dynamics.substeps: must be between 1 and 100"},
      {[](json& d) { d["dynamics"]["ode"][0] = d["dynamics"]["ode"][0].get<std::string>() + "0"; },
       "plant.model.dynamics.ode[0]: must be at most 65536 bytes, not 65537"},
  };
  for (const auto& [change, error] : past) {
    json d = at_the_limits();
    change(d);
    EXPECT_EQ(error_of(d), error);
  }
}

TEST(ModelDocument, TheShippedModelsAllParse) {
  std::vector<std::string> files;
  for (const auto& e : std::filesystem::directory_iterator(TUBEGUARD_MODELS_DIR))
    if (e.path().extension() == ".json") files.push_back(e.path().stem().string());
  std::sort(files.begin(), files.end());
  ASSERT_FALSE(files.empty());
  std::vector<std::string> names;
  for (const BuiltinModel* m : all_models()) {
    names.push_back(m->name);
    EXPECT_EQ(m->spec.name, m->name);
    EXPECT_EQ(m->document.at("name"), m->name);
    EXPECT_EQ(find_model(m->name), m);
  }
  EXPECT_EQ(names, files) << "the library is engine/models/*.json, by name";
  EXPECT_EQ(find_model("no_such_model"), nullptr);
}

TEST(ModelDocument, TheListingNamesDimsUnitsAndDefaults) {
  const BuiltinModel* m = find_model("coupled_tanks");
  ASSERT_NE(m, nullptr);
  const eng::ModelSpec& s = m->spec;
  const json l = model_listing(*m);
  EXPECT_EQ(l["name"], "coupled_tanks");
  EXPECT_EQ(l["summary"], s.summary);
  EXPECT_EQ(l["source"], s.source);
  EXPECT_EQ(l["dims"], json({{"nx", 2}, {"ny", 2}, {"nu", 1}}));
  ASSERT_EQ(l["states"].size(), 2u);
  EXPECT_EQ(l["states"][1], json({{"name", s.states[1].name}, {"unit", s.states[1].unit}}));
  ASSERT_EQ(l["inputs"].size(), 1u);
  EXPECT_EQ(l["inputs"][0], json({{"name", s.inputs[0].name}, {"unit", s.inputs[0].unit}}));
  ASSERT_EQ(l["outputs"].size(), 2u);
  EXPECT_EQ(l["outputs"][0], json({{"name", s.outputs[0].name}, {"unit", s.outputs[0].unit}}));
  ASSERT_EQ(l["params"].size(), s.params.size());
  for (std::size_t i = 0; i < s.params.size(); ++i)
    EXPECT_EQ(l["params"][i], json({{"name", s.params[i].name},
                                    {"value", s.params[i].value},
                                    {"unit", s.params[i].unit}}));
  EXPECT_EQ(l.size(), 8u) << l.dump();
}

// The engine's errors at the path of the expression and the character in it.
std::string load_error(const json& doc) {
  try {
    load_model_document(doc, "plant.model");
  } catch (const ScenarioError& e) {
    return e.what();
  }
  return "";
}

TEST(ModelDocument, CompileErrorsNameTheExpressionsPathAndCharacter) {
  EXPECT_NE(load_model_document(example(), "plant.model"), nullptr);
  json d = minimal();
  d["states"].push_back({{"name", "h2"}});
  d["outputs"].push_back({{"name", "h2"}});
  d["dynamics"]["ode"] = {"-x + u", "0.5*x - 0.1*sqr(h2)"};
  EXPECT_EQ(load_error(d), "plant.model.dynamics.ode[1]: at 13: unknown function 'sqr'");
  d = example();
  d["defines"][0]["expr"] = "alpha2*sqrt(h9)";
  EXPECT_EQ(load_error(d).rfind("plant.model.defines[0].expr: at 13: ", 0), 0u) << load_error(d);
}

// An output may be any expression of the states: not of an input, directly or through a define.
TEST(ModelDocument, ComputedOutputErrorsNameTheOutput) {
  json d = example();
  d["outputs"][1]["expr"] = "h1 + h2";
  EXPECT_EQ(load_error(d), "");
  d["outputs"][1]["expr"] = "h1 + u";
  EXPECT_EQ(load_error(d),
            "plant.model.outputs[1].expr: depends on the input 'u': an output is a function of "
            "the states alone");
  d["defines"].push_back({{"name", "q"}, {"expr", "2 * u"}});
  d["outputs"][1]["expr"] = "h2 + q";
  EXPECT_EQ(load_error(d),
            "plant.model.outputs[1].expr: depends on the input 'u': an output is a function of "
            "the states alone");
  d["outputs"][1]["expr"] = "h1 + level";
  EXPECT_EQ(load_error(d), "plant.model.outputs[1].expr: at 6: unknown name 'level'");
}

TEST(ModelDocument, TheShippedModelsCompile) {
  for (const BuiltinModel* m : all_models()) EXPECT_NE(m->compiled, nullptr) << m->name;
}

}  // namespace
}  // namespace tubeguard::api
