// Measurements of an external plant (POST /v1/sessions/{id}/measurements and the WebSocket's
// messages) against one external coupled-tanks session: the text is parsed as the server does,
// then either answers with the input to apply or raises an api::Error and leaves the session as
// it was. Anything else escaping, or a crash, is a finding.
//
// A measurement that is taken runs an Ipopt solve, so the session grows by a step each time:
// it is made afresh every 200 inputs to keep its state (and the steps' cost) bounded.
#include <cmath>
#include <cstdint>
#include <memory>

#include "api/json_text.hpp"
#include "api/live.hpp"
#include "api/scenario.hpp"
#include "server/uri.hpp"
#include "tests/fuzz/fuzz.hpp"

using namespace tubeguard;
using fuzz::require;
using nlohmann::json;

namespace {

std::unique_ptr<api::LiveSession> make_session() {
  static const api::Scenario scenario = [] {
    api::ParseOptions o;
    o.require_duration = false;
    o.allow_external = true;
    return api::parse_scenario(json{{"name", "fuzz"},
                                    {"plant",
                                     {{"model", "coupled_tanks"},
                                      {"x0", {0.8, 0.8}},
                                      {"external", {{"safe_input", {0.1}}, {"max_missed", 3}}}}}},
                               o);
  }();
  api::LiveOptions lo;
  lo.max_samples = 64;
  lo.max_commands = 64;
  // Solves are slow here (sanitizers, a busy machine): a time limit would fail the session.
  lo.solver_max_seconds = 60.0;
  return std::make_unique<api::LiveSession>("fuzz", scenario, engine::Session::Clock{}, lo);
}

std::unique_ptr<api::LiveSession> session;
long inputs = 0;

void check_message(const char* what, const std::string& message) {
  require(server::valid_utf8(message), what, message);
  try {
    (void)json(message).dump();
  } catch (const json::exception& x) {
    fuzz::fail(what, x.what());
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  json msg;
  try {
    msg = api::parse_json_text(fuzz::text_of(data, size));
  } catch (const api::ScenarioError& e) {
    check_message("a syntax error's message is UTF-8 JSON text", e.what());
    return 0;
  }
  if (!session || session->state() != api::State::running || ++inputs % 200 == 0)
    session = make_session();
  const long k = session->k();
  const long missed = session->missed();
  try {
    const json answer = session->measure(msg);
    const std::string text = answer.dump();  // goes out as the HTTP answer
    require(answer.is_object(), "an answer is an object", text);
    const long answered = answer.value("k", -1L);
    require(answered == session->k() - 1, "an answer is for the step just taken", text);
    require(session->k() == k + 1 || (session->k() == k && answered == k - 1),
            "a measurement takes one step, a retry none", text);
    const json& u = answer.at("u");
    require(u.is_array() && u.size() == 1, "an answer has one input", text);
    for (const json& v : u)
      require(v.is_number() && std::isfinite(v.get<double>()), "an input is finite", text);
  } catch (const api::StepError& e) {
    check_message("StepError::what() is UTF-8 JSON text", e.what());
    require(e.expected_k() == session->k(), "a conflict names the step expected", e.what());
    require(session->k() == k, "a conflict takes no step", e.what());
  } catch (const api::ScenarioError& e) {
    check_message("ScenarioError::what() is UTF-8 JSON text", e.what());
    check_message("ScenarioError::message() is UTF-8 JSON text", e.message());
    require(session->k() == k, "a refused measurement takes no step", e.what());
  } catch (const api::Error& e) {
    check_message("an error's what() is UTF-8 JSON text", e.what());
  }
  require(session->missed() == missed, "a measurement records no miss");
  // Now and then the deadline passes, so that measurements follow misses too.
  if (inputs % 7 == 3) (void)session->miss();
  (void)session->describe().dump();
  return 0;
}
