#include "campaign/runner.hpp"

#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <exception>
#include <mutex>
#include <optional>
#include <thread>

#include "campaign/clock.hpp"
#include "campaign/run.hpp"

namespace tubeguard::campaign {

namespace {

struct Cancelled {};

// The runs of one call of run_campaign, shared by its threads.
struct Pool {
  Pool(const Campaign& c_, const std::vector<long>& todo_, const CampaignDir& dir_,
       const RunnerOptions& options_)
      : c(c_), todo(todo_), dir(dir_), options(options_) {}
  const Campaign& c;
  const std::vector<long>& todo;
  const CampaignDir& dir;
  const RunnerOptions& options;
  std::atomic<std::size_t> next{0};
  std::atomic<long> written{0};
  std::atomic<bool> stop{false};
  std::mutex error_mutex;
  std::exception_ptr error;

  bool cancelled() const { return stop.load() || (options.cancel && options.cancel->load()); }

  void one(std::size_t i, const api::RunHooks& hooks) {
    std::optional<SamplesFile> samples;
    api::RunHooks run_hooks = hooks;
    if (options.dataset) {
      samples.emplace(dir.samples_path(todo[i], options.dataset->form), *options.dataset,
                      c.detectors);
      run_hooks.sample = [&samples](const engine::Sample& s) { samples->add(s); };
    }
    const RunRecord r = run_campaign_run(c, todo[i], run_hooks, options.hold);
    if (samples) samples->close();  // the record says the run is done: its samples go first
    dir.write_record(r);
    const long n = ++written;
    if (options.progress) options.progress(n, static_cast<long>(todo.size()));
  }

  void work() {
    // Nice 19 in the service, this thread only (Linux's setpriority takes a thread id): the live
    // sessions' steppers, at 0, get ~98% of a contended core. SCHED_IDLE would starve a campaign
    // behind any other process of the machine, not just the service's sessions.
    if (options.nice > 0) setpriority(PRIO_PROCESS, static_cast<id_t>(gettid()), options.nice);
    api::RunHooks hooks;
    hooks.clock = now_ms;  // the solve times of timings.csv, and nothing else
    hooks.progress = [this](long, long) {
      if (cancelled()) throw Cancelled{};
      if (options.yield) options.yield();
    };
    hooks.between_iterations = options.between_iterations;
    for (std::size_t i; !stop.load() && (i = next.fetch_add(1)) < todo.size();) {
      try {
        one(i, hooks);
      } catch (const Cancelled&) {
        return;
      } catch (...) {
        const std::lock_guard lock(error_mutex);
        if (!error) error = std::current_exception();
        stop = true;
        return;
      }
    }
  }
};

}  // namespace

long run_campaign(const Campaign& c, const std::vector<long>& todo, const CampaignDir& dir,
                  const RunnerOptions& options) {
  Pool pool(c, todo, dir, options);
  // Runs whose solves serialize in the engine (MUMPS) would only wait for each other.
  const int jobs = c.process_exclusive
                       ? 1
                       : std::max(1, std::min<int>(options.jobs, static_cast<int>(todo.size())));
  std::vector<std::thread> threads;
  for (int j = 1; j < jobs; ++j) threads.emplace_back([&pool] { pool.work(); });
  pool.work();
  for (auto& t : threads) t.join();
  if (pool.error) std::rethrow_exception(pool.error);
  return pool.written.load();
}

}  // namespace tubeguard::campaign
