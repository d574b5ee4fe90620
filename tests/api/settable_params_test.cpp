// The one table of settable parameters (engine::settable_params) against everything that lists
// or uses them: parse_setting, Session::apply, a live session's description, and the OpenAPI
// document's two lists (what may be set, and what a session shows).
#include <gtest/gtest.h>

#include <cstddef>
#include <iterator>
#include <memory>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <vector>

#include "api/live.hpp"
#include "api/scenario.hpp"
#include "engine/config.hpp"
#include "tests/api/document.hpp"

namespace tubeguard::api {
namespace {

namespace eng = tubeguard::engine;
using nlohmann::json;

std::vector<std::string> Names() {
  std::vector<std::string> out;
  for (const eng::ParamSpec& p : eng::settable_params) out.emplace_back(p.name);
  return out;
}

// A valid value of parameter number `row`, different from its default and from every other.
json ValueOf(std::size_t row) {
  const eng::ParamSpec& p = eng::settable_params[row];
  if (p.domain == eng::Domain::flag) return false;
  const double v = 0.03125 * static_cast<double>(row + 1);
  return p.per_output ? json{v, 2.0 * v} : json(v);
}

std::unique_ptr<LiveSession> Live(const json& extra = json::object()) {
  json doc = {{"name", "params-test"}, {"pace", "manual"}};
  for (const auto& [key, value] : extra.items()) doc[key] = value;
  ParseOptions po;
  po.require_duration = false;
  po.allow_pace = true;
  return std::make_unique<LiveSession>("s", parse_scenario(doc, po), engine::Session::Clock{});
}

TEST(SettableParams, EachParamHasOneRow) {
  std::set<std::string> names;
  std::set<eng::Param> params;
  for (const eng::ParamSpec& p : eng::settable_params) {
    EXPECT_TRUE(names.insert(p.name).second) << p.name << " twice";
    EXPECT_TRUE(params.insert(p.param).second) << p.name << ": its Param twice";
    EXPECT_EQ(&eng::param_spec(p.param), &p) << p.name;
  }
  EXPECT_EQ(settable_parameters(), Names());
}

TEST(SettableParams, EachIsParsedSetAndShownByItsRow) {
  for (std::size_t row = 0; row < std::size(eng::settable_params); ++row) {
    const eng::ParamSpec& p = eng::settable_params[row];
    const json value = ValueOf(row);
    const eng::Setting s = parse_setting(p.name, value, "p", 2);
    EXPECT_EQ(s.param, p.param) << p.name;
    eng::RunConfig c;
    p.set(c, s.value);
    EXPECT_TRUE(p.get(c) == s.value) << p.name << ": get does not read what set wrote";

    auto live = Live();
    live->command({{"cmd", "set"}, {"params", {{p.name, value}}}});
    const json shown = live->describe()["parameters"];
    EXPECT_EQ(shown[p.name], value) << p.name << " in " << shown.dump();
  }
}

TEST(SettableParams, DescriptionShowsEveryParameter) {
  const json shown = Live()->describe()["parameters"];
  std::set<std::string> keys;
  for (const auto& [key, _] : shown.items()) keys.insert(key);
  const std::vector<std::string> names = Names();
  EXPECT_EQ(keys, std::set<std::string>(names.begin(), names.end())) << shown.dump();
  EXPECT_EQ(shown["controller.tube.soft_penalty"], json(1e4)) << shown.dump();
}

TEST(SettableParams, HardTubeShowsItsSoftPenaltyAsNull) {
  const json shown =
      Live({{"controller", {{"tube", {{"soft_penalty", nullptr}}}}}})->describe()["parameters"];
  EXPECT_TRUE(shown.contains("controller.tube.soft_penalty")) << shown.dump();
  EXPECT_TRUE(shown["controller.tube.soft_penalty"].is_null()) << shown.dump();
}

// ---- The OpenAPI document --------------------------------------------------------------------

namespace doc = tubeguard::documents;

TEST(SettableParams, OpenApiListsTheSettableOnes) {
  const std::vector<std::string> lines = doc::read_lines(TUBEGUARD_OPENAPI);
  const std::size_t schema = doc::schema(lines, "Parameters");
  ASSERT_NE(schema, doc::npos) << "no schema Parameters";
  EXPECT_EQ(doc::entries(lines, doc::find(lines, schema, 6, "properties:")), Names());
}

TEST(SettableParams, OpenApiSessionShowsEveryOne) {
  const std::vector<std::string> lines = doc::read_lines(TUBEGUARD_OPENAPI);
  const std::size_t schema = doc::schema(lines, "Session");
  ASSERT_NE(schema, doc::npos) << "no schema Session";
  const std::size_t params = doc::path(lines, schema, {"properties", "parameters"});
  ASSERT_NE(params, doc::npos) << "no Session.properties.parameters";
  EXPECT_EQ(doc::entries(lines, doc::key(lines, params, "required")), Names());
  EXPECT_EQ(doc::entries(lines, doc::key(lines, params, "properties")), Names());
}

}  // namespace
}  // namespace tubeguard::api
