// Writes the state folder of a server whose sessions are all a day old: N running sessions at
// 10 Hz, each at step K (864,000 by default) with what the server would have stored by then (its
// newest checkpoint C - 1 steps back, the worst a restart can find with --checkpoint-steps C, the
// retained samples and the engine's clean history in blocks of 10 steps, as the once-a-second
// progress writes leave them) through the server's own code (api::LiveSession, StateStore).
// D distinct sessions (noise seeds) are really stepped to K, one a thread, and each is stored
// N / D times under other ids: stepping 256 sessions for a day each would take days.
//
//   make_state DIR [--sessions N] [--steps K] [--distinct D] [--checkpoint-steps C]
//                  [--max-samples M]
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

#include "api/live.hpp"
#include "api/scenario.hpp"
#include "server/state.hpp"

namespace {

using nlohmann::json;
using tubeguard::api::LiveSession;
using tubeguard::server::RowKind;
using tubeguard::server::StateStore;
using tubeguard::server::StoredCheckpoint;

struct Options {
  std::string dir;
  long sessions = 256, steps = 864'000, distinct = 2, checkpoint_steps = 200, max_samples = 36'000;
};

// What one really stepped session leaves to store.
struct Made {
  json doc;
  std::vector<unsigned char> checkpoint;
  LiveSession::CheckpointInfo info;
  long samples_k0 = 0, history_k0 = 0;
  std::vector<double> samples, history;  // rows up to K
  int sample_width = 0, history_width = 0;
  double seconds = 0.0;
};

json document(long seed) {
  return {{"name", "day-old-" + std::to_string(seed)},
          {"noise", {{"sensor_std", {0.002, 0.002}}, {"seed", seed}}},
          {"pace", 1.0}};
}

// The session as the server makes it (its LiveOptions: the solver caps of tubeguard serve's
// defaults), stepped to K.
Made make(long seed, const Options& o) {
  const auto t0 = std::chrono::steady_clock::now();
  Made m;
  m.doc = document(seed);
  tubeguard::api::ParseOptions po;
  po.allow_pace = true;
  po.require_duration = false;
  tubeguard::api::LiveOptions lo;
  lo.max_samples = static_cast<std::size_t>(o.max_samples);
  lo.solver_max_seconds = 5.0;
  lo.solver_max_iter = 1000;
  LiveSession live("bench", tubeguard::api::parse_scenario(m.doc, po), {}, lo);
  const long at = o.steps - (o.checkpoint_steps - 1);
  while (live.k() < at) live.step();
  m.checkpoint = live.checkpoint();
  m.info = LiveSession::checkpoint_info(m.checkpoint);
  // What the server keeps: the window before the checkpoint and its history, and the rows
  // after it up to K.
  m.samples_k0 = live.sample_rows(m.info.k - std::min(m.info.k, o.max_samples), m.samples);
  m.history_k0 = live.history_rows(m.info.history_from, m.history);
  while (live.k() < o.steps) live.step();
  live.sample_rows(m.info.k, m.samples);
  live.history_rows(m.info.k, m.history);
  m.sample_width = live.sample_width();
  m.history_width = live.history_width();
  m.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return m;
}

// Rows in blocks of 10 steps, as a session at 10 Hz leaves them.
void store_rows(StateStore& s, const std::string& id, RowKind kind, long k0,
                const std::vector<double>& rows, int width) {
  const long n = static_cast<long>(rows.size()) / width;
  for (long i = 0; i < n; i += 10) {
    const long len = std::min(10L, n - i);
    s.append_rows(
        id, kind, k0 + i, len,
        std::span<const double>(rows.data() + i * width, static_cast<std::size_t>(len * width)));
  }
}

void store(StateStore& s, const std::string& id, const Made& m, const Options& o) {
  s.begin();
  const json pace = tubeguard::api::pace_json({tubeguard::api::Pace::realtime, 1.0});
  s.put_session(id, m.doc["name"], m.doc.dump(), pace.dump(), 0.0);
  store_rows(s, id, RowKind::samples, m.samples_k0, m.samples, m.sample_width);
  store_rows(s, id, RowKind::history, m.history_k0, m.history, m.history_width);
  s.put_checkpoint(id, StoredCheckpoint{m.info.k, m.info.commands, m.info.history_from},
                   m.checkpoint);
  s.set_progress(id, o.steps);
  s.commit();
}

Options parse(int argc, char** argv) {
  Options o;
  if (argc < 2) {
    std::fprintf(stderr,
                 "usage: make_state DIR [--sessions N] [--steps K] [--distinct D] "
                 "[--checkpoint-steps C] [--max-samples M]\n");
    std::exit(2);
  }
  o.dir = argv[1];
  for (int i = 2; i + 1 < argc; i += 2) {
    const std::string k = argv[i];
    const long v = std::atol(argv[i + 1]);
    if (k == "--sessions")
      o.sessions = v;
    else if (k == "--steps")
      o.steps = v;
    else if (k == "--distinct")
      o.distinct = v;
    else if (k == "--checkpoint-steps")
      o.checkpoint_steps = v;
    else if (k == "--max-samples")
      o.max_samples = v;
    else {
      std::fprintf(stderr, "make_state: unknown option %s\n", k.c_str());
      std::exit(2);
    }
  }
  return o;
}

}  // namespace

int main(int argc, char** argv) {
  const Options o = parse(argc, argv);
  std::vector<Made> made(static_cast<std::size_t>(o.distinct));
  std::vector<std::thread> threads;
  for (long d = 0; d < o.distinct; ++d)
    threads.emplace_back([&, d] { made[static_cast<std::size_t>(d)] = make(100 + d, o); });
  for (auto& t : threads) t.join();
  for (const Made& m : made)
    std::printf("stepped %ld steps in %.0f s (checkpoint %zu bytes at k = %ld, history from %ld)\n",
                o.steps, m.seconds, m.checkpoint.size(), m.info.k, m.info.history_from);
  auto s = StateStore::open(o.dir);
  for (long i = 0; i < o.sessions; ++i) {
    char id[17];
    std::snprintf(id, sizeof id, "%016lx", 0xbe00000000000000UL + static_cast<unsigned long>(i));
    store(*s, id, made[static_cast<std::size_t>(i % o.distinct)], o);
  }
  s.reset();
  std::printf("%ld sessions stored in %s: %.0f MB\n", o.sessions, o.dir.c_str(),
              static_cast<double>(std::filesystem::file_size(std::filesystem::path(o.dir) /
                                                             StateStore::kFileName)) /
                  1e6);
  return 0;
}
