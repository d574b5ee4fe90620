// Campaign documents, as `tubeguard campaign` and POST /v1/campaigns read them (the service's
// bounds), and run records, as `campaign merge` and --resume read them back from runs/. An
// invalid document raises ScenarioError and nothing else, with a message fit for a JSON error
// body; a valid one expands to as many runs as it says, each a valid scenario.
#include <cstdint>

#include "api/json_text.hpp"
#include "campaign/campaign.hpp"
#include "campaign/record.hpp"
#include "campaign/runs_csv.hpp"
#include "server/uri.hpp"
#include "tests/fuzz/fuzz.hpp"

using namespace tubeguard;
using fuzz::require;
using nlohmann::json;

namespace {

void check_campaign(const campaign::Campaign& c, const campaign::CampaignOptions& o) {
  require(c.runs() >= 1 && c.runs() <= o.max_runs, "runs within 1..max_runs");
  require(c.total_steps <= o.max_total_steps, "steps within the bound");
  require(!c.settings.empty() && c.settings.size() <= o.max_settings, "settings bounded");
  for (const long i : {0L, c.runs() - 1}) {
    try {
      (void)api::parse_scenario(campaign::run_document(c, i), o.scenario);
    } catch (const api::ScenarioError& e) {
      fuzz::fail("every run of a valid campaign is a valid scenario", e.what());
    }
  }
  (void)campaign::runs_csv_header(c);
  (void)c.document.dump();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  json doc;
  try {
    doc = api::parse_json_text(fuzz::text_of(data, size));
  } catch (const api::ScenarioError& e) {
    require(server::valid_utf8(e.what()), "ScenarioError::what() is UTF-8", e.what());
    return 0;
  }
  campaign::CampaignOptions o;
  o.max_runs = 64;
  o.max_total_steps = 100000;
  try {
    check_campaign(campaign::parse_campaign(doc, o), o);
  } catch (const api::ScenarioError& e) {
    require(server::valid_utf8(e.what()), "ScenarioError::what() is UTF-8", e.what());
    try {
      (void)json(e.message()).dump();
      (void)json(e.path()).dump();
    } catch (const json::exception& x) {
      fuzz::fail("a ScenarioError's message and path serialize as JSON", x.what());
    }
  }
  // The same bytes as a run file: a record, or a json::exception (merge reports the file).
  try {
    const campaign::RunRecord r = campaign::record_from_json(doc);
    const campaign::RunRecord back = campaign::record_from_json(campaign::record_json(r));
    require(campaign::record_json(back) == campaign::record_json(r), "a record round-trips");
  } catch (const json::exception&) {
  }
  return 0;
}
