// The model check's report as JSON: every member the contract names, by the model's names.
#include "api/model_check_json.hpp"

#include <gtest/gtest.h>

#include <limits>
#include <memory>
#include <vector>

#include "api/model_document.hpp"
#include "api/models.hpp"
#include "api/scenario.hpp"

namespace tubeguard::api {
namespace {

struct Checked {
  std::shared_ptr<const engine::CompiledModel> model;
  engine::ModelReport report;
};

// A built-in model checked at its outputs' setpoints, as the route and the command line check it.
Checked check(const char* name) {
  const BuiltinModel* m = find_model(name);
  return {m->compiled, check_model_document(m->compiled, {})};
}

TEST(ModelCheckJson, NumberedNamesWithoutADocument) {
  const Checked c = check("quadruple_tank");
  const nlohmann::json j = model_report_json(c.report, numbered_names(c.report.dims));
  EXPECT_EQ(j["dims"], (nlohmann::json{{"nx", 4}, {"ny", 2}, {"nu", 2}}));
  EXPECT_EQ(j["setpoint"], (nlohmann::json{{"y1", 0.6}, {"y2", 0.6}}));
  EXPECT_TRUE(j["equilibrium"]["converged"].get<bool>());
  EXPECT_EQ(j["equilibrium"]["x"]["x1"], 0.6);
  EXPECT_TRUE(j["equilibrium"]["u"].contains("u2"));
  EXPECT_TRUE(j["equilibrium"]["u_ss"].contains("u2"));
  EXPECT_EQ(j["linearisation"]["A"].size(), 4u);
  EXPECT_EQ(j["linearisation"]["A"][0].size(), 4u);
  EXPECT_EQ(j["linearisation"]["B"][0].size(), 2u);
  EXPECT_EQ(j["linearisation"]["C"], (nlohmann::json{{1.0, 0.0, 0.0, 0.0}, {0.0, 1.0, 0.0, 0.0}}));
  EXPECT_EQ(j["linearisation"]["eigenvalues"].size(), 4u);
  EXPECT_TRUE(j["linearisation"]["stable"].get<bool>());
  EXPECT_EQ(j["controllability"]["rank"], 4);
  EXPECT_TRUE(j["controllability"]["full"].get<bool>());
  EXPECT_EQ(j["observability"]["rank"], 4);
  EXPECT_EQ(j["observability"]["tolerance"], engine::kRankTolerance);
  const nlohmann::json& d = j["derivatives"];
  EXPECT_EQ(d["points"].size(), 6u);
  EXPECT_EQ(d["points"][0]["name"], "equilibrium");
  EXPECT_EQ(d["points"][1]["name"], "x0");
  EXPECT_EQ(d["points"][2]["name"], "sample 1");
  EXPECT_LT(d["first"]["worst"]["error"].get<double>(), 1e-9);
  EXPECT_TRUE(d["first"]["worst"].contains("state"));
  EXPECT_TRUE(d["first"]["worst"].contains("by"));
  EXPECT_TRUE(d["second"]["worst"].contains("first"));
  EXPECT_TRUE(d["second"]["worst"].contains("second"));
  EXPECT_EQ(d["first"]["first_kink"]["point"], "x0");
}

TEST(ModelCheckJson, TheDocumentsNamesNameEverything) {
  const Checked c = check("coupled_tanks");
  engine::ModelSpec spec = engine::spec(*c.model);
  spec.inputs[0].name = "pump";
  spec.outputs[0].name = "level1";
  spec.outputs[1].name = "level2";
  const nlohmann::json j = model_report_json(c.report, model_names(spec));
  EXPECT_EQ(j["setpoint"], (nlohmann::json{{"level1", 0.8}, {"level2", 0.8}}));
  EXPECT_EQ(j["states"], (nlohmann::json{"h1", "h2"}));  // the model's order, A's rows
  EXPECT_EQ(j["inputs"], (nlohmann::json{"pump"}));
  EXPECT_EQ(j["outputs"], (nlohmann::json{"level1", "level2"}));
  EXPECT_TRUE(j["equilibrium"]["u"].contains("pump"));
  EXPECT_TRUE(j["equilibrium"]["x"].contains("h2"));
  const std::string by = j["derivatives"]["first"]["worst"]["by"];
  EXPECT_TRUE(by == "h1" || by == "h2" || by == "pump") << by;
}

TEST(ModelCheckJson, NotFiniteNumbersAreNull) {
  Checked c = check("coupled_tanks");
  c.report.equilibrium.residual = std::numeric_limits<double>::quiet_NaN();
  const nlohmann::json j = model_report_json(c.report, numbered_names(c.report.dims));
  EXPECT_TRUE(j["equilibrium"]["residual"].is_null());
}

// The coupled tanks with a flow sensor on tank 2: an output computed from the states.
TEST(ModelCheckJson, AComputedOutputsRowIsNamedByTheOutput) {
  nlohmann::json document = find_model("coupled_tanks")->document;
  document["outputs"][1] = {{"name", "flow"},
                            {"expr", "alpha2 * sqrt(h2)"},
                            {"setpoint", 0.1},
                            {"bounds", {0.0, 0.1544}}};
  document["tracked_output"] = "flow";
  const auto model = load_model_document(document, "model");
  engine::ModelReport r = check_model_document(model, {});
  const nlohmann::json j = model_report_json(r, model_names(engine::spec(*model)));
  const nlohmann::json& first = j["derivatives"]["first"];
  // 6 points of 3 variables (h1, h2, u), for f's 2 rows and the flow's.
  EXPECT_EQ(first["compared"].get<int>() + first["kinks"].get<int>(), 6 * 3 * 3);
  EXPECT_LT(first["worst"]["error"].get<double>(), 1e-9);
  // The flow's row (nx + 0) is the output's, d flow / d h2; f's rows stay their states'.
  r.derivatives.first.worst.row = 2;
  r.derivatives.first.worst.col = 1;
  const nlohmann::json flow = model_report_json(r, model_names(engine::spec(*model)));
  EXPECT_EQ(flow["derivatives"]["first"]["worst"]["output"], "flow");
  EXPECT_EQ(flow["derivatives"]["first"]["worst"]["by"], "h2");
  EXPECT_FALSE(flow["derivatives"]["first"]["worst"].contains("state"));
  r.derivatives.first.worst.row = 1;
  const nlohmann::json h2 = model_report_json(r, model_names(engine::spec(*model)));
  EXPECT_EQ(h2["derivatives"]["first"]["worst"]["state"], "h2");
  EXPECT_FALSE(h2["derivatives"]["first"]["worst"].contains("output"));
}

// The error of a request, as "path: message".
std::string refusal(const nlohmann::json& body) {
  try {
    parse_model_check_request(body);
  } catch (const ScenarioError& e) {
    return e.path() + ": " + e.message();
  }
  return "accepted";
}

TEST(ModelCheckRequest, TakesABuiltinNameOrADocumentAndTheSetpoint) {
  const ModelCheckRequest named =
      parse_model_check_request({{"model", "quadruple_tank"}, {"setpoint", {0.5, 0.4}}});
  EXPECT_EQ(named.model, find_model("quadruple_tank")->compiled);
  EXPECT_EQ(named.setpoint, (std::vector<double>{0.5, 0.4}));
  const ModelCheckRequest inline_document =
      parse_model_check_request({{"model", find_model("coupled_tanks")->document}});
  EXPECT_EQ(engine::dims(*inline_document.model).nx, 2);
  EXPECT_TRUE(inline_document.setpoint.empty());
  const engine::ModelReport r = check_model_document(named.model, named.setpoint);
  EXPECT_EQ(r.setpoint[0], 0.5);
  EXPECT_EQ(r.equilibrium.x[1], 0.4);
}

TEST(ModelCheckRequest, NamesTheFieldThatIsWrong) {
  EXPECT_EQ(refusal({{"setpoint", {0.5}}}), "model: is required");
  EXPECT_EQ(refusal({{"model", "quadruple_tank"}, {"extra", 1}}).substr(0, 6), "extra:");
  EXPECT_EQ(refusal({{"model", "no_such"}}), "model: no built-in model \"no_such\"");
  EXPECT_EQ(refusal({{"model", "coupled_tanks"}, {"setpoint", {0.5}}}),
            "setpoint: must have 2 values (one per output), not 1");
  EXPECT_EQ(refusal({{"model", "coupled_tanks"}, {"setpoint", 0.5}}),
            "setpoint: must be an array of numbers, not a number");
  EXPECT_EQ(refusal({{"model", "coupled_tanks"}, {"setpoint", {0.5, "x"}}}).substr(0, 12),
            "setpoint[1]:");
  nlohmann::json bad = find_model("coupled_tanks")->document;
  bad["dynamics"]["map"][0] = "h1 + sqr(h1)";
  EXPECT_EQ(refusal({{"model", bad}}), "model.dynamics.map[0]: at 6: unknown function 'sqr'");
}

}  // namespace
}  // namespace tubeguard::api
