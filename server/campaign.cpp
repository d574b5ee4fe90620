#include "server/campaign.hpp"

#include <sys/resource.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <exception>
#include <fstream>
#include <iterator>
#include <mutex>
#include <sstream>
#include <thread>

#include "report/campaign_figure.hpp"

namespace tubeguard::server {

namespace fs = std::filesystem;

namespace {

struct Cancelled {};

std::string read_file(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  if (!in) throw CampaignIoError("cannot read " + p.string());
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

// Written to a temporary file and renamed: a reader (or a resume after a kill) sees the whole
// file or none of it.
void write_atomically(const fs::path& p, const std::string& bytes) {
  const fs::path tmp = p.string() + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    out.close();
    if (!out) throw CampaignIoError("cannot write " + tmp.string());
  }
  std::error_code ec;
  fs::rename(tmp, p, ec);
  if (ec) throw CampaignIoError("cannot rename " + tmp.string() + ": " + ec.message());
}

void make_dirs(const fs::path& p) {
  std::error_code ec;
  fs::create_directories(p, ec);
  if (ec) throw CampaignIoError("cannot create " + p.string() + ": " + ec.message());
}

}  // namespace

std::string campaign_json_text(const api::Campaign& c) { return c.document.dump(2) + "\n"; }

fs::path CampaignDir::record_path(long index) const {
  char name[32];
  std::snprintf(name, sizeof name, "%08ld.json", index);
  return dir_ / "runs" / name;
}

void CampaignDir::prepare(const api::Campaign& c, bool resume) const {
  const std::string text = campaign_json_text(c);
  std::error_code ec;
  if (fs::exists(dir_ / "campaign.json", ec)) {
    if (!resume)
      throw CampaignIoError(dir_.string() + " holds a campaign already (--resume goes on with it)");
    if (read_file(dir_ / "campaign.json") != text)
      throw CampaignIoError(dir_.string() + "/campaign.json is another campaign: cannot resume it");
  } else if (fs::exists(dir_, ec) && !fs::is_empty(dir_, ec)) {
    throw CampaignIoError(dir_.string() + " exists and is not empty");
  }
  make_dirs(dir_ / "runs");
  if (!fs::exists(dir_ / "campaign.json", ec)) write_atomically(dir_ / "campaign.json", text);
}

void CampaignDir::write_text(const std::string& name, const std::string& bytes) const {
  write_atomically(dir_ / name, bytes);
}

std::string CampaignDir::read_text(const std::string& name) const { return read_file(dir_ / name); }

bool CampaignDir::has_file(const std::string& name) const {
  std::error_code ec;
  return fs::exists(dir_ / name, ec);
}

bool CampaignDir::has_record(long index) const {
  std::error_code ec;
  return fs::exists(record_path(index), ec);
}

std::vector<bool> CampaignDir::done(long runs) const {
  std::vector<bool> d(static_cast<std::size_t>(runs), false);
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir_ / "runs", ec)) {
    const std::string n = e.path().filename().string();
    if (n.size() != 13 || n.substr(8) != ".json") continue;
    char* end = nullptr;
    const long i = std::strtol(n.c_str(), &end, 10);
    if (end == n.c_str() + 8 && i >= 0 && i < runs) d[static_cast<std::size_t>(i)] = true;
  }
  return d;
}

void CampaignDir::write_record(const api::RunRecord& r) const {
  write_atomically(record_path(r.index), api::record_json(r).dump() + "\n");
}

api::RunRecord CampaignDir::read_record(long index) const {
  const fs::path p = record_path(index);
  try {
    api::RunRecord r = api::record_from_json(nlohmann::json::parse(read_file(p)));
    if (r.index != index)
      throw CampaignIoError(p.string() + " holds run " + std::to_string(r.index));
    return r;
  } catch (const nlohmann::json::exception& e) {
    throw CampaignIoError(p.string() + " is not a run record: " + e.what());
  }
}

void CampaignDir::finish(const api::Campaign& c,
                         const std::function<std::string(const render::Figure&)>& png) const {
  const long runs = c.runs();
  const std::vector<bool> have = done(runs);
  for (long i = 0; i < runs; ++i)
    if (!have[static_cast<std::size_t>(i)])
      throw CampaignIoError(record_path(i).string() + " is missing (run " + std::to_string(i) +
                            " of " + std::to_string(runs) + " has not run)");
  api::SummaryBuilder summary(c);
  std::string csv = api::runs_csv_header(c), timings = "index,median_solve_ms\n";
  for (long i = 0; i < runs; ++i) {
    const api::RunRecord r = read_record(i);
    csv += api::runs_csv_row(c, r);
    char line[64];
    std::snprintf(line, sizeof line, "%ld,%.4f\n", i, r.median_solve_ms);
    timings += line;
    summary.add(r);
  }
  const api::CampaignSummary s = summary.finish();
  write_atomically(dir_ / "runs.csv", csv);
  write_atomically(dir_ / "timings.csv", timings);
  write_atomically(dir_ / "summary.csv", api::summary_csv(s));
  write_atomically(dir_ / "summary.json", api::summary_json_text(s));
  if (!png) return;
  make_dirs(dir_ / "figures");
  for (const auto& [name, figure] : campaign_figures(s))
    write_atomically(dir_ / "figures" / name, png(figure));
}

namespace {

// The runs of one call of run_campaign, shared by its threads.
struct Pool {
  Pool(const api::Campaign& c_, const std::vector<long>& todo_, const CampaignDir& dir_,
       const RunnerOptions& options_)
      : c(c_), todo(todo_), dir(dir_), options(options_) {}
  const api::Campaign& c;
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
    const api::RunRecord r = api::run_campaign_run(c, todo[i], hooks);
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
    hooks.clock = [] {  // the solve times of timings.csv, and nothing else
      return std::chrono::duration<double, std::milli>(
                 std::chrono::steady_clock::now().time_since_epoch())
          .count();
    };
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

long run_campaign(const api::Campaign& c, const std::vector<long>& todo, const CampaignDir& dir,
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

std::vector<std::pair<std::string, render::Figure>> campaign_figures(
    const api::CampaignSummary& s) {
  std::vector<std::pair<std::string, render::Figure>> out;
  const std::pair<const char*, render::Figure (*)(const api::CampaignSummary&)> kinds[] = {
      {"tradeoff.png", report::tradeoff_figure},
      {"roc.png", report::roc_figure},
      {"delays.png", report::delay_figure}};
  for (const auto& [name, make] : kinds) {
    try {
      out.emplace_back(name, make(s));
    } catch (const render::RenderError&) {
      // Not this campaign's figure: a trade-off needs a numeric grid, a ROC attack-free time.
    }
  }
  return out;
}

}  // namespace tubeguard::server
