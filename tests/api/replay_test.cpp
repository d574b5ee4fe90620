// Tests of api::replay: a live session rebuilt from its scenario and command log (as a restarted
// server rebuilds it) must be indistinguishable from the session that was never interrupted:
// the same samples byte for byte, the same command log, description and result, and the same
// samples from there on.
#include "api/replay.hpp"

#include <gtest/gtest.h>

#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "api/scenario.hpp"

namespace tubeguard::api {
namespace {

using nlohmann::json;

json Document(double duration) {
  std::ifstream in(std::string(TUBEGUARD_SCENARIO_DIR) + "/contract-example.json");
  std::stringstream ss;
  ss << in.rdbuf();
  json doc = json::parse(ss.str());
  doc["duration"] = duration;
  doc["pace"] = "max";
  return doc;
}

std::unique_ptr<LiveSession> Fresh(const json& doc, LiveOptions options = {}) {
  ParseOptions po;
  po.allow_pace = true;
  return std::make_unique<LiveSession>("s", parse_scenario(doc, po), engine::Session::Clock{},
                                       options);
}

// The original session, driven as the server drives it, writing down each command with the
// step at which it took effect.
struct Recorded {
  std::unique_ptr<LiveSession> live;
  std::vector<LoggedCommand> log;

  explicit Recorded(const json& doc, LiveOptions options = {}) : live(Fresh(doc, options)) {}
  json command(const json& cmd) {
    const long k = live->k();
    json answer = live->command(cmd);
    log.push_back({answer["seq"].get<long>(), k, cmd});
    return answer;
  }
  // The stepper: explicit steps first, else a paced step.
  void step_to(long k) {
    while (live->k() < k) {
      if (live->pending_steps() > 0)
        live->run_pending_step();
      else
        live->step();
    }
  }
};

std::string AllSamples(const LiveSession& s) { return s.samples_csv(0, 1L << 50, 1); }

void ExpectSame(const LiveSession& a, const LiveSession& b) {
  EXPECT_EQ(a.k(), b.k());
  EXPECT_EQ(AllSamples(a), AllSamples(b));
  EXPECT_EQ(a.commands(), b.commands());
  EXPECT_EQ(a.describe(), b.describe());
  EXPECT_EQ(a.result(), b.result());
  EXPECT_EQ(a.alarms(), b.alarms());
}

// A sensor bias from t = 5.5 s for 4 s: given at a step before that, it takes effect later.
json bias_from_5_5() {
  return {{"cmd", "attack"},
          {"channel", "sensor"},
          {"start", 5.5},
          {"duration", 4.0},
          {"profile", {{"type", "bias"}, {"value", -0.1}}}};
}

TEST(Replay, ReplayingTheCommandLogToTheStepReachedGivesTheSameSessionByteForByte) {
  const json doc = Document(100.0);
  Recorded original(doc);
  original.step_to(30);
  original.command({{"cmd", "set"}, {"params", {{"detector.threshold", 0.05}}}});
  original.step_to(40);
  // Starts in the future: it takes effect at k = 40 but its answer's k is 55.
  original.command(bias_from_5_5());
  original.step_to(60);
  original.command({{"cmd", "pause"}});
  original.command({{"cmd", "step"}, {"n", 15}});
  original.step_to(65);  // a command between two explicit steps
  original.command({{"cmd", "set"}, {"params", {{"controller.tube.radius", 0.02}}}});
  original.step_to(75);
  ASSERT_EQ(original.live->pending_steps(), 0);
  original.command({{"cmd", "resume"}});
  original.step_to(90);
  original.command({{"cmd", "attack"},
                    {"channel", "sensor"},
                    {"index", 1},
                    {"profile", {{"type", "replay"}, {"record_start", 1.0}, {"record_end", 3.0}}}});
  original.command({{"cmd", "attack"},
                    {"channel", "actuator"},
                    {"profile", {{"type", "sine"}, {"amplitude", 0.05}, {"period", 2.0}}}});
  original.step_to(120);
  original.command({{"cmd", "stop_attack"}, {"id", 2}});
  original.step_to(130);
  original.command({{"cmd", "pace"}, {"pace", 4.0}});
  original.command({{"cmd", "ack_alarm"}});
  original.step_to(160);
  ASSERT_GT(original.live->alarms().size(), 0u);

  auto replayed = Fresh(doc);
  const ReplayStats stats = replay(*replayed, original.log, 160);
  EXPECT_EQ(stats.steps, 160);
  EXPECT_EQ(stats.commands, static_cast<long>(original.log.size()));
  ExpectSame(*original.live, *replayed);
  EXPECT_EQ(pace_json(replayed->pace()), pace_json(original.live->pace()));
  EXPECT_EQ(replayed->state(), State::running);

  // And they go on alike: the engine state, not only the samples, was rebuilt.
  original.step_to(260);
  for (int i = 0; i < 100; ++i) replayed->step();
  ExpectSame(*original.live, *replayed);
}

// A checkpoint as the server keeps it: the bytes, the retained sample rows and the engine's
// clean history rows.
struct Kept {
  std::vector<unsigned char> bytes;
  std::vector<double> samples, history;
  LiveSession::CheckpointInfo info;
};

Kept keep(const LiveSession& s) {
  Kept c;
  c.bytes = s.checkpoint();
  c.info = LiveSession::checkpoint_info(c.bytes);
  s.sample_rows(0, c.samples);
  s.history_rows(c.info.history_from, c.history);
  return c;
}

TEST(Replay, ARestoredCheckpointAndTheCommandsAfterItGiveTheSameSessionByteForByte) {
  const json doc = Document(100.0);
  LiveOptions small;
  small.max_samples = 30;  // the window and the clean history both trimmed before the checkpoint
  Recorded original(doc, small);
  original.step_to(50);
  original.command({{"cmd", "set"}, {"params", {{"detector.threshold", 0.05}}}});
  original.command(bias_from_5_5());
  original.step_to(60);
  original.command({{"cmd", "pause"}});
  original.command({{"cmd", "step"}, {"n", 15}});
  original.step_to(66);
  const Kept cp = keep(*original.live);  // paused, with a step command under way
  EXPECT_EQ(cp.info.k, 66);
  EXPECT_EQ(cp.info.commands, 4);
  EXPECT_EQ(cp.samples.size(), 30u * static_cast<std::size_t>(original.live->sample_width()));
  EXPECT_GT(cp.info.history_from, 0);
  original.step_to(75);
  original.command({{"cmd", "resume"}});
  original.step_to(90);
  original.command({{"cmd", "attack"},
                    {"channel", "sensor"},
                    {"index", 1},
                    {"profile", {{"type", "replay"}, {"record_start", 6.0}, {"record_end", 8.0}}}});
  original.command({{"cmd", "ack_alarm"}});
  original.step_to(160);
  ASSERT_GT(original.live->alarms().size(), 0u);

  auto restored = Fresh(doc, small);
  restored->restore(cp.bytes, cp.samples, cp.history);
  EXPECT_EQ(restored->state(), State::paused);
  EXPECT_EQ(restored->pending_steps(), 9);
  const std::vector<LoggedCommand> after(original.log.begin() + cp.info.commands,
                                         original.log.end());
  const ReplayStats stats = replay(*restored, after, 160);
  EXPECT_EQ(stats.steps, 160 - 66);
  EXPECT_EQ(stats.commands, 3);
  ExpectSame(*original.live, *restored);
  original.step_to(260);
  for (int i = 0; i < 100; ++i) restored->step();
  ExpectSame(*original.live, *restored);
  EXPECT_TRUE(keep(*restored).bytes == keep(*original.live).bytes);

  // What does not fit is refused: damaged bytes, samples that are not the steps before it.
  std::vector<unsigned char> bad = cp.bytes;
  bad[bad.size() / 2] ^= 1;
  EXPECT_THROW(Fresh(doc, small)->restore(bad, cp.samples, cp.history), engine::CheckpointError);
  std::vector<double> shifted(cp.samples.begin() + original.live->sample_width(), cp.samples.end());
  shifted.insert(shifted.end(), cp.samples.end() - original.live->sample_width(), cp.samples.end());
  EXPECT_THROW(Fresh(doc, small)->restore(cp.bytes, shifted, cp.history), engine::CheckpointError);
}

TEST(Replay, AnEndedSessionHasNoCheckpoint) {
  Recorded s(Document(1.0));
  s.step_to(10);
  EXPECT_EQ(s.live->state(), State::finished);
  EXPECT_TRUE(s.live->checkpoint().empty());
}

TEST(Replay, StepsOfAStepCommandNotYetRunAtTheTargetAreLeftPendingAndRunAlike) {
  json doc = Document(20.0);
  doc["pace"] = "manual";
  Recorded original(doc);
  original.command({{"cmd", "step"}, {"n", 50}});
  original.step_to(20);

  auto replayed = Fresh(doc);
  replay(*replayed, original.log, 20);
  EXPECT_EQ(replayed->k(), 20);
  EXPECT_EQ(replayed->pending_steps(), 30);
  EXPECT_FALSE(replayed->paced());
  while (original.live->run_pending_step()) {
  }
  while (replayed->run_pending_step()) {
  }
  EXPECT_EQ(replayed->k(), 50);
  EXPECT_EQ(replayed->step_answer(), original.live->step_answer());
  ExpectSame(*original.live, *replayed);
}

TEST(Replay, APausedSessionComesBackPausedAtTheStepItHadReached) {
  const json doc = Document(20.0);
  Recorded original(doc);
  original.step_to(12);
  original.command({{"cmd", "pace"}, {"pace", 2.0}});
  original.command({{"cmd", "pause"}});

  auto replayed = Fresh(doc);
  // The target is where the session was last seen; the pause command pins it.
  replay(*replayed, original.log, 5);
  EXPECT_EQ(replayed->k(), 12);
  EXPECT_EQ(replayed->state(), State::paused);
  EXPECT_FALSE(replayed->paced());
  EXPECT_EQ(pace_json(replayed->pace()), json(2.0));
  ExpectSame(*original.live, *replayed);
}

TEST(Replay, ATargetBeyondTheDurationFinishesTheSessionWithTheSameResult) {
  const json doc = Document(8.0);
  Recorded original(doc);
  original.step_to(40);
  original.command({{"cmd", "set"}, {"params", {{"controller.setpoint", {0.5, 0.5}}}}});
  original.step_to(80);
  ASSERT_EQ(original.live->state(), State::finished);

  auto replayed = Fresh(doc);
  const ReplayStats stats = replay(*replayed, original.log, 1'000'000);
  EXPECT_EQ(stats.steps, 80);
  EXPECT_EQ(replayed->state(), State::finished);
  ExpectSame(*original.live, *replayed);
}

TEST(Replay, ALogThatDoesNotFitTheSessionIsRefusedWithTheCommandNamed) {
  const json doc = Document(8.0);
  const json set = {{"cmd", "set"}, {"params", {{"detector.delta", 0.02}}}};
  {
    auto s = Fresh(doc);
    EXPECT_THROW(replay(*s, {{0, 10, set}, {1, 5, set}}, 20), ReplayError);  // goes back
  }
  {
    auto s = Fresh(doc);
    EXPECT_THROW(replay(*s, {{0, 10, set}, {2, 12, set}}, 20), ReplayError);  // gap in seq
  }
  {
    auto s = Fresh(doc);
    EXPECT_THROW(replay(*s, {{0, 500, set}}, 600), ReplayError);  // past the end (80 steps)
  }
  {
    auto s = Fresh(doc);
    try {
      replay(*s, {{0, 3, {{"cmd", "resume"}}}}, 10);  // not paused: refused now as then
      ADD_FAILURE() << "no ReplayError";
    } catch (const ReplayError& e) {
      EXPECT_NE(std::string(e.what()).find("command 0 at k = 3"), std::string::npos) << e.what();
    }
  }
}

}  // namespace
}  // namespace tubeguard::api
