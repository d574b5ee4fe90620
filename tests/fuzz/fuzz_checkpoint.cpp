// The checkpoint decoders (engine::Session::restore, api::LiveSession::restore) on checkpoints
// made of the input, sealed with their hash made right so that every field behind it is read:
// a checkpoint either restores or throws engine::CheckpointError, and must not crash, read out
// of bounds or allocate beyond its own bytes. A session it restored saves again.
//
// Input: byte 0 picks the decoder (even: the engine session's, odd: the live session's); the
// rest is the checkpoint without its hash (the seeds are real ones of the document below, taken
// from a server's state database). The history rows it asks for are given as zeros, up to 10,000
// steps of them.
#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include "api/live.hpp"
#include "api/scenario.hpp"
#include "engine/checkpoint.hpp"
#include "tests/fuzz/fuzz.hpp"

using namespace tubeguard;
using fuzz::require;
using nlohmann::json;

namespace {

const api::Scenario& scenario() {
  static const api::Scenario s = [] {
    api::ParseOptions o;
    o.require_duration = false;
    o.allow_pace = true;
    return api::parse_scenario(
        json::parse(R"({"name": "fuzz", "noise": {"sensor_std": [0.002, 0.002], "seed": 3},
          "detectors": [
            {"name": "obs", "type": "chi2", "residual": "observer", "window": 4, "threshold": 30},
            {"name": "one", "type": "cusum", "residual": "one_step", "delta": 0.006,
             "threshold": 0.03}],
          "attacks": [{"channel": "sensor", "index": 1, "start": 2.0, "end": 4.0,
                       "profile": {"type": "bias", "value": 0.05}}],
          "response": {"mode": "model"}, "pace": "max"})"),
        o);
  }();
  return s;
}

constexpr long kMaxHistory = 10'000;

std::vector<unsigned char> sealed(const std::uint8_t* data, std::size_t size) {
  std::vector<unsigned char> b(data, data + size);
  const std::uint64_t h = engine::fnv1a(b);
  for (int i = 0; i < 8; ++i) b.push_back(static_cast<unsigned char>(h >> (8 * i)));
  return b;
}

void engine_session(const std::vector<unsigned char>& bytes) {
  long k = 0, first = 0;
  try {
    engine::Session::checkpoint_steps(bytes, k, first);
  } catch (const engine::CheckpointError&) {
    return;
  }
  engine::Session s(scenario().run);
  if (k - first > kMaxHistory) return;
  const std::vector<double> history(static_cast<std::size_t>((k - first) * s.history_width()));
  try {
    s.restore(bytes, history);
  } catch (const engine::CheckpointError&) {
    return;
  }
  require(s.k() == k, "a restored engine session is at its checkpoint's step");
  (void)s.save();
}

void live_session(const std::vector<unsigned char>& bytes) {
  api::LiveSession::CheckpointInfo info;
  try {
    info = api::LiveSession::checkpoint_info(bytes);
  } catch (const engine::CheckpointError&) {
    return;
  }
  api::LiveOptions lo;
  lo.max_samples = 50;
  lo.solver_max_seconds = 60.0;
  api::LiveSession live("fuzz", scenario(), engine::Session::Clock{}, lo);
  if (info.k - info.history_from > kMaxHistory) return;
  const std::vector<double> history(
      static_cast<std::size_t>((info.k - info.history_from) * live.history_width()));
  try {
    live.restore(bytes, {}, history);
  } catch (const engine::CheckpointError&) {
    return;
  }
  require(live.k() == info.k, "a restored live session is at its checkpoint's step");
  require(!live.checkpoint().empty(), "a restored live session has a checkpoint");
  (void)live.describe().dump();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  const std::vector<unsigned char> bytes = sealed(data + 1, size - 1);
  if (data[0] % 2 == 0) {
    engine_session(bytes);
  } else {
    live_session(bytes);
  }
  return 0;
}
