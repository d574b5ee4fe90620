// The lists that api/openapi.yaml and api/CONTRACT.md copy from the code, checked against the
// tables they copy: the sample fields and the detectors' readings (the `Sample` schema and the
// samples CSV's header), the plant registry, the detector types and residuals, the solver
// methods, the attack profiles. (The settable parameters: settable_params_test.cpp; the routes and
// the plot panels: tests/server/contract_test.cpp.)
#include <gtest/gtest.h>

#include <algorithm>
#include <set>
#include <string>
#include <variant>
#include <vector>

#include "api/csv.hpp"
#include "api/error.hpp"
#include "api/models.hpp"
#include "api/scenario.hpp"
#include "engine/config.hpp"
#include "engine/plant.hpp"
#include "engine/sample.hpp"
#include "tests/api/document.hpp"

namespace tubeguard::api {
namespace {

namespace doc = tubeguard::documents;
namespace eng = tubeguard::engine;
using nlohmann::json;

const std::vector<std::string>& openapi() {
  static const std::vector<std::string> lines = doc::read_lines(TUBEGUARD_OPENAPI);
  return lines;
}

const std::vector<std::string>& contract() {
  static const std::vector<std::string> lines = doc::read_lines(TUBEGUARD_CONTRACT);
  return lines;
}

// The cells of the first row at or after the line beginning with `section` whose first cell is
// `key`; the second cell is the row's value.
std::vector<std::string> contract_row(const std::string& section, const std::string& key) {
  const std::vector<std::string>& lines = contract();
  for (std::size_t i = doc::starting(lines, 0, section); i != doc::npos && i < lines.size(); ++i)
    if (const std::vector<std::string> c = doc::cells(lines[i]); !c.empty() && c[0] == key)
      return c;
  ADD_FAILURE() << "CONTRACT.md: no row " << key << " after \"" << section << "\"";
  return {};
}

// The words in backticks of cell `n` of a CONTRACT.md row.
std::vector<std::string> contract_words(const std::string& section, const std::string& key,
                                        std::size_t n = 1) {
  const std::vector<std::string> c = contract_row(section, key);
  return c.size() > n ? doc::quoted(c[n]) : std::vector<std::string>{};
}

std::vector<std::string> sorted(std::vector<std::string> v) {
  std::sort(v.begin(), v.end());
  return v;
}

// ---- The sample --------------------------------------------------------------------------------

std::vector<std::string> json_fields() {
  std::vector<std::string> out;
  for (const eng::SampleField& f : eng::sample_fields)
    if (f.in_json()) out.emplace_back(f.name);
  return out;
}

std::vector<std::string> reading_names() {
  std::vector<std::string> out;
  for (const eng::ReadingField& f : eng::reading_fields) out.emplace_back(f.name);
  return out;
}

TEST(Contract, OpenApiSampleIsTheSampleTable) {
  const std::size_t sample = doc::schema(openapi(), "Sample");
  ASSERT_NE(sample, doc::npos) << "no schema Sample";
  EXPECT_EQ(doc::entries(openapi(), doc::key(openapi(), sample, "required")), json_fields());
  std::vector<std::string> properties = json_fields();
  properties.emplace_back("detectors");
  EXPECT_EQ(doc::entries(openapi(), doc::key(openapi(), sample, "properties")), properties);
}

TEST(Contract, OpenApiSampleReadingIsTheReadingTable) {
  const std::size_t reading = doc::path(openapi(), doc::schema(openapi(), "Sample"),
                                        {"properties", "detectors", "additionalProperties"});
  ASSERT_NE(reading, doc::npos) << "no Sample.properties.detectors.additionalProperties";
  EXPECT_EQ(doc::entries(openapi(), doc::key(openapi(), reading, "required")), reading_names());
  EXPECT_EQ(doc::entries(openapi(), doc::key(openapi(), reading, "properties")), reading_names());
}

// The JSON sample's flags are booleans, its status a name: the schema's types say the same.
TEST(Contract, OpenApiSampleTypesAreTheKindsOfTheTable) {
  const std::size_t properties =
      doc::key(openapi(), doc::schema(openapi(), "Sample"), "properties");
  for (const eng::SampleField& f : eng::sample_fields) {
    if (!f.in_json()) continue;
    const std::size_t at = doc::key(openapi(), properties, std::string(f.name));
    ASSERT_NE(at, doc::npos) << f.name;
    const std::size_t type = doc::key(openapi(), at, "type");
    ASSERT_NE(type, doc::npos) << f.name << " has no type";
    const std::string expected = f.vector()                       ? "array"
                                 : f.kind() == eng::Kind::flag    ? "boolean"
                                 : f.kind() == eng::Kind::status  ? "string"
                                 : f.kind() == eng::Kind::integer ? "integer"
                                                                  : "number";
    EXPECT_EQ(doc::trimmed(openapi()[type]), "type: " + expected) << f.name;
  }
}

// Lines of a document that are a samples CSV header (they begin with t,x1,), trimmed.
std::vector<std::string> headers(const std::vector<std::string>& lines) {
  std::vector<std::string> out;
  for (const std::string& l : lines)
    if (doc::trimmed(l).rfind("t,x1,", 0) == 0) out.push_back(doc::trimmed(l));
  return out;
}

// Every header a document shows is a plant's, and the coupled tanks' is among them.
void expect_plant_headers(const std::vector<std::string>& lines, const char* document) {
  std::set<std::string> plants;
  for (const BuiltinModel* p : all_models()) {
    std::string h = csv_header(eng::dims(*p->compiled));
    h.pop_back();  // its newline
    plants.insert(h);
  }
  const std::vector<std::string> shown = headers(lines);
  for (const std::string& h : shown) EXPECT_TRUE(plants.count(h)) << document << ": " << h;
  const BuiltinModel* tanks = find_model("coupled_tanks");
  ASSERT_NE(tanks, nullptr);
  std::string h = csv_header(eng::dims(*tanks->compiled));
  h.pop_back();
  EXPECT_TRUE(std::find(shown.begin(), shown.end(), h) != shown.end())
      << document << " does not show the coupled tanks' header " << h;
}

TEST(Contract, CsvHeadersShownArePlantsHeaders) {
  expect_plant_headers(openapi(), "openapi.yaml");
  expect_plant_headers(contract(), "CONTRACT.md");
}

// The detector columns a text names, in its order: NAME_ and a lower-case suffix.
std::vector<std::string> named_columns(const std::string& text) {
  std::vector<std::string> out;
  for (std::size_t b = text.find("NAME_"); b != std::string::npos; b = text.find("NAME_", b + 1)) {
    std::size_t e = b + 5;
    while (e < text.size() && ((text[e] >= 'a' && text[e] <= 'z') || text[e] == '_')) ++e;
    out.push_back(text.substr(b, e - b));
  }
  return out;
}

TEST(Contract, DetectorColumnsAreTheReadingTable) {
  std::vector<std::string> columns;
  for (const eng::ReadingField& f : eng::reading_fields)
    columns.push_back("NAME" + std::string(f.suffix));
  // Every line of openapi.yaml that names them names them all, in order.
  int lines = 0;
  for (const std::string& l : openapi()) {
    const std::vector<std::string> named = named_columns(l);
    if (named.empty()) continue;
    ++lines;
    EXPECT_EQ(named, columns) << "openapi.yaml: " << l;
  }
  EXPECT_GT(lines, 0) << "openapi.yaml names no detector columns";
  // CONTRACT.md names them over one paragraph, and gives the JSON reading's keys there.
  std::string text;
  for (std::size_t i = doc::starting(contract(), 0, "With watching detectors, three columns");
       i != doc::npos && i < contract().size() && !doc::blank(contract()[i]); ++i)
    text += contract()[i] + ' ';
  EXPECT_EQ(named_columns(text), columns) << "CONTRACT.md, the samples CSV's detector columns";
  std::string json_form = "{";
  for (const eng::ReadingField& f : eng::reading_fields)
    json_form += (json_form.size() > 1 ? ", \"" : "\"") + std::string(f.name) + "\"";
  EXPECT_NE(text.find(json_form + "}"), std::string::npos)
      << "CONTRACT.md does not give the JSON reading as " << json_form << "}";
}

// ---- The choices of the scenario document ------------------------------------------------------

std::vector<std::string> plant_names() {
  std::vector<std::string> out;
  for (const BuiltinModel* p : all_models()) out.push_back(p->name);
  return out;
}

TEST(Contract, PlantModelsAreThePlantRegistry) {
  // model: oneOf a name (the enum, in the first alternative) and a model document.
  const std::size_t one_of =
      doc::path(openapi(), doc::schema(openapi(), "Plant"), {"properties", "model", "oneOf"});
  ASSERT_NE(one_of, doc::npos) << "openapi.yaml: Plant.model.oneOf";
  const std::size_t names = doc::starting(openapi(), one_of, "              enum: ");
  EXPECT_EQ(names, one_of + 2) << "the enum of the first alternative";
  EXPECT_EQ(sorted(doc::entries(openapi(), names)), plant_names());
  const std::vector<std::string> row = contract_row("### `plant`", "`model`");
  ASSERT_GE(row.size(), 3u);
  EXPECT_EQ(sorted(doc::quoted(row[2])), plant_names()) << "CONTRACT.md, plant.model";
}

// The names of an enum's values by the code's own table, from the first value until the table
// gives "unknown".
template <typename E>
std::vector<std::string> names_of(const char* (*name)(E)) {
  std::vector<std::string> out;
  for (int i = 0; std::string(name(static_cast<E>(i))) != "unknown"; ++i)
    out.emplace_back(name(static_cast<E>(i)));
  return out;
}

TEST(Contract, SolverMethodsAreTheScenarioTable) {
  const std::vector<std::string> methods = names_of(solver_method_name);
  EXPECT_EQ(methods, (std::vector<std::string>{"ipopt", "stagewise"}));
  const std::size_t method =
      doc::path(openapi(), doc::schema(openapi(), "Solver"), {"properties", "method", "enum"});
  EXPECT_EQ(doc::entries(openapi(), method), methods) << "openapi.yaml, Solver.method";
  // The row's default, then its range, which names the methods first.
  EXPECT_EQ(contract_words("### `controller`", "`solver.method`"),
            std::vector<std::string>{solver_method_name(eng::SolverConfig{}.method)});
  std::vector<std::string> named = contract_words("### `controller`", "`solver.method`", 2);
  named.resize(std::min(named.size(), methods.size()));
  EXPECT_EQ(named, methods) << "CONTRACT.md, controller.solver.method";
}

TEST(Contract, DetectorTypesAndResidualsAreTheScenarioTables) {
  const std::vector<std::string> types = names_of(detector_type_name),
                                 residuals = names_of(detector_residual_name);
  const std::size_t properties =
      doc::key(openapi(), doc::schema(openapi(), "WatchingDetector"), "properties");
  EXPECT_EQ(doc::entries(openapi(), doc::path(openapi(), properties, {"type", "enum"})), types);
  EXPECT_EQ(doc::entries(openapi(), doc::path(openapi(), properties, {"residual", "enum"})),
            residuals);
  const std::string section = "A list of at most 16 **watching detectors**";
  EXPECT_EQ(contract_words(section, "`type`"), types) << "CONTRACT.md, detectors[].type";
  EXPECT_EQ(contract_words(section, "`residual`"), residuals)
      << "CONTRACT.md, detectors[].residual";
}

// Whether the parser knows an attack profile type: given no other key, a known one is refused
// for a missing key, an unknown one for its type.
bool known_profile(const std::string& type) {
  try {
    parse_attack({{"channel", "sensor"}, {"start", 0}, {"profile", {{"type", type}}}}, "a", 2, 1);
  } catch (const Error& e) {
    return e.path() != "a.profile.type";
  }
  return true;
}

void expect_profiles(const std::vector<std::string>& names, const char* where) {
  EXPECT_EQ(names.size(), std::variant_size_v<eng::Profile>)
      << where << ": one name per alternative of engine::Profile";
  EXPECT_EQ(std::set<std::string>(names.begin(), names.end()).size(), names.size()) << where;
  for (const std::string& n : names) EXPECT_TRUE(known_profile(n)) << where << ": " << n;
}

TEST(Contract, AttackProfilesAreTheParsersAndTheEngines) {
  ASSERT_FALSE(known_profile("no_such_profile")) << "the probe must tell known from unknown";
  expect_profiles(doc::entries(openapi(), doc::path(openapi(), doc::schema(openapi(), "Profile"),
                                                    {"discriminator", "mapping"})),
                  "openapi.yaml, Profile's mapping");
  // CONTRACT.md: the rows of the table after "| `type` | keys |", up to its end.
  std::vector<std::string> rows;
  const std::vector<std::string>& lines = contract();
  for (std::size_t i = doc::starting(lines, 0, "| `type` | keys |");
       i != doc::npos && i + 2 < lines.size() && lines[i + 2].rfind("| ", 0) == 0; ++i) {
    const std::vector<std::string> w = doc::quoted(doc::cells(lines[i + 2])[0]);
    if (!w.empty()) rows.push_back(w[0]);
  }
  expect_profiles(rows, "CONTRACT.md, the attacks' profile types");
}

}  // namespace
}  // namespace tubeguard::api
