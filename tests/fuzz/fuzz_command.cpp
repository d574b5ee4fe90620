// Live commands (POST /v1/sessions/{id}/commands) against one manual-pace session: a command
// either answers with its effect or raises ScenarioError, StateError or LimitError and has no
// effect. The input is one command, or a JSON array of up to 8 applied in order (sequences:
// pause, then step).
//
// No step is run per input (an Ipopt solve each would make the target crawl): a step command
// only leaves pending steps, and the session is made afresh on the next input so that the
// next step command is not refused for the pending one. The session is also renewed every
// 1000 inputs and once its (small) command log is full, so that its state stays bounded.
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

// Small, so that the limit is reached now and then.
constexpr std::size_t kMaxCommands = 256;

std::unique_ptr<api::LiveSession> make_session() {
  static const api::Scenario scenario = [] {
    api::ParseOptions o;
    o.require_duration = false;
    o.allow_pace = true;
    return api::parse_scenario(
        json{{"name", "fuzz"}, {"plant", {{"x0", {0.8, 0.8}}}}, {"pace", "manual"}}, o);
  }();
  api::LiveOptions lo;
  lo.max_samples = 64;
  lo.max_commands = kMaxCommands;
  // Solves are slow here (sanitizers, a busy machine): a time limit would fail the session.
  lo.solver_max_seconds = 60.0;
  auto s = std::make_unique<api::LiveSession>("fuzz", scenario, engine::Session::Clock{}, lo);
  // A few steps, so that "now" is not 0 and replays have a history to record from.
  for (int i = 0; i < 3; ++i) s->step();
  require(s->state() == api::State::running, "three steps at the setpoint run");
  return s;
}

std::unique_ptr<api::LiveSession> session;
std::size_t logged = 0;  // commands accepted by this session: the next answer's seq
long inputs = 0;

void check_message(const char* what, const std::string& message) {
  require(server::valid_utf8(message), what, message);
  try {
    (void)json(message).dump();
  } catch (const json::exception& x) {
    fuzz::fail(what, x.what());
  }
}

void apply(const json& cmd) {
  try {
    const json answer = session->command(cmd);
    const std::string text = answer.dump();  // goes out as the HTTP answer
    require(answer.is_object(), "an answer is an object", text);
    require(answer.value("cmd", json()) == cmd.at("cmd"), "an answer names its command", text);
    // Also shows that no rejected command was logged.
    require(answer.value("seq", std::size_t(-1)) == logged++,
            "an answer's seq counts accepted commands", text);
  } catch (const api::ScenarioError& e) {
    check_message("ScenarioError::what() is UTF-8 JSON text", e.what());
    check_message("ScenarioError::message() is UTF-8 JSON text", e.message());
  } catch (const api::StateError& e) {
    check_message("StateError::what() is UTF-8 JSON text", e.what());
  } catch (const api::LimitError& e) {
    check_message("LimitError::what() is UTF-8 JSON text", e.what());
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  json doc;
  try {
    doc = api::parse_json_text(fuzz::text_of(data, size));
  } catch (const api::ScenarioError& e) {
    check_message("a syntax error's message is UTF-8 JSON text", e.what());
    return 0;
  }
  if (!session || session->pending_steps() > 0 || logged >= kMaxCommands || ++inputs % 1000 == 0) {
    session = make_session();
    logged = 0;
  }
  if (doc.is_array() && !doc.empty()) {
    for (std::size_t i = 0; i < doc.size() && i < 8; ++i) apply(doc[i]);
  } else {
    apply(doc);
  }
  (void)session->describe().dump();
  return 0;
}
