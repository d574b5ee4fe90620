// Scenario documents, as `tubeguard run` and POST /v1/runs (a duration required) and POST
// /v1/sessions (a pace allowed) read them, from text through api::parse_json_text. An invalid
// document must raise ScenarioError and nothing else, with a message that can go into a JSON
// error body; a valid one must make a live session (or raise LimitError), as the service does
// right after parsing.
#include <cstdint>

#include "api/json_text.hpp"
#include "api/live.hpp"
#include "api/scenario.hpp"
#include "server/uri.hpp"
#include "tests/fuzz/fuzz.hpp"

using namespace tubeguard;
using fuzz::require;
using nlohmann::json;

namespace {

void check_error(const api::ScenarioError& e) {
  require(server::valid_utf8(e.what()), "ScenarioError::what() is UTF-8", e.what());
  try {
    (void)json(e.message()).dump();
    (void)json(e.path()).dump();
  } catch (const json::exception& x) {
    fuzz::fail("a ScenarioError's message and path serialize as JSON", x.what());
  }
}

void check_scenario(const api::Scenario& s, const api::ParseOptions& o) {
  require(s.steps >= 0 && s.steps <= o.max_steps, "steps within 0..max_steps");
  require(!o.require_duration || s.duration.has_value(), "a run has a duration");
  try {
    (void)json(s.name).dump();
    (void)json(s.description).dump();
    (void)json(s.warnings).dump();
  } catch (const json::exception& x) {
    fuzz::fail("name, description and warnings serialize as JSON", x.what());
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  json doc;
  try {
    doc = api::parse_json_text(fuzz::text_of(data, size));  // as the service reads a body
  } catch (const api::ScenarioError& e) {
    check_error(e);
    return 0;
  }
  for (const bool live : {false, true}) {
    api::ParseOptions o;
    o.require_duration = !live;
    o.allow_pace = live;
    try {
      api::Scenario s = api::parse_scenario(doc, o);
      check_scenario(s, o);
      if (live) {
        api::LiveOptions lo;
        lo.max_samples = 16;
        try {
          api::LiveSession session("fuzz", std::move(s), {}, lo);
          (void)session.describe().dump();
        } catch (const api::LimitError& e) {  // more than a session may hold: HTTP 409
          require(server::valid_utf8(e.what()), "LimitError::what() is UTF-8", e.what());
        }
      }
    } catch (const api::ScenarioError& e) {
      check_error(e);
    }
  }
  return 0;
}
