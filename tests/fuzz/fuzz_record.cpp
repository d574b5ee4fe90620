// Recorded experiments (GET /v1/sessions/{id}/record, `tubeguard replay RECORD`, a plant
// "recorded": FILE) for the coupled tanks (nx 2, ny 2, nu 1): the text either parses into a
// record or raises ScenarioError, and a record that parses comes back equal through
// record_json and parse_record again.
#include <cstdint>

#include "api/external.hpp"
#include "api/json_text.hpp"
#include "api/scenario.hpp"
#include "server/uri.hpp"
#include "tests/fuzz/fuzz.hpp"

using namespace tubeguard;
using fuzz::require;
using nlohmann::json;

namespace {

void check_message(const char* what, const std::string& message) {
  require(server::valid_utf8(message), what, message);
  try {
    (void)json(message).dump();
  } catch (const json::exception& x) {
    fuzz::fail(what, x.what());
  }
}

bool same(const api::Exchange& a, const api::Exchange& b) {
  return a.k == b.k && a.missed == b.missed && a.y == b.y && a.x_true == b.x_true && a.u == b.u;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  json doc;
  api::Record r;
  try {
    doc = api::parse_json_text(fuzz::text_of(data, size));
    r = api::parse_record(doc, "record", 2, 2, 1);
  } catch (const api::ScenarioError& e) {
    check_message("ScenarioError::what() is UTF-8 JSON text", e.what());
    check_message("ScenarioError::message() is UTF-8 JSON text", e.message());
    return 0;
  }
  const json out = api::record_json(r);
  const std::string text = out.dump();
  api::Record back;
  try {
    back = api::parse_record(api::parse_json_text(text), "record", 2, 2, 1);
  } catch (const api::ScenarioError& e) {
    fuzz::fail("record_json of a record parses again", e.what());
  }
  require(back.scenario == r.scenario, "the round trip keeps the scenario", text);
  require(back.commands == r.commands, "the round trip keeps the commands", text);
  require(back.exchanges.size() == r.exchanges.size(), "the round trip keeps every step", text);
  for (std::size_t i = 0; i < r.exchanges.size(); ++i)
    require(same(back.exchanges[i], r.exchanges[i]), "the round trip keeps each step", text);
  require(api::record_json(back) == out, "record_json of the round trip is the same", text);
  return 0;
}
