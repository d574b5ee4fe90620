#include "server/campaign_queue.hpp"

#include <pthread.h>

#include <algorithm>
#include <csignal>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <stdexcept>

#include "api/json_text.hpp"
#include "api/live.hpp"
#include "api/models.hpp"
#include "api/paths.hpp"
#include "campaign/clock.hpp"
#include "campaign/runner.hpp"
#include "render/render.hpp"
#include "report/campaign_figure.hpp"
#include "server/errors.hpp"
#include "server/id.hpp"
#include "server/log.hpp"

namespace tubeguard::server {

using nlohmann::json;
namespace fs = std::filesystem;

struct CampaignQueue::Job {  // NOLINT(bugprone-exception-escape)
  std::string id;
  campaign::Campaign campaign;
  std::unique_ptr<campaign::CampaignDir> dir;
  std::atomic<long> done{0};
  std::atomic<bool> cancel{false};
  CampaignState state = CampaignState::queued;  // under m_
  std::string error;
  long seq = 0;      // the order campaigns were made in, kept across restarts
  long resumed = 0;  // runs whose records were there when it (re)started
};

namespace {

bool ended(CampaignState s) { return s != CampaignState::queued && s != CampaignState::running; }

// Process signals go to the threads that wait for them (the I/O threads', asio's signal_set),
// not to this one, which may sleep for hours on its condition variable (under ThreadSanitizer a
// signal delivered to a thread blocked there waits until it wakes).
void block_async_signals() {
  sigset_t async;
  sigemptyset(&async);
  for (int sig : {SIGINT, SIGTERM, SIGHUP, SIGQUIT, SIGUSR1, SIGUSR2, SIGALRM, SIGCHLD})
    sigaddset(&async, sig);
  pthread_sigmask(SIG_BLOCK, &async, nullptr);
}

// The spelling of each state in status.json and the API, in the order of CampaignState.
constexpr const char* kStateNames[] = {"queued", "running", "finished", "failed", "cancelled"};

}  // namespace

const char* campaign_state_name(CampaignState s) { return kStateNames[static_cast<int>(s)]; }

std::optional<CampaignState> campaign_state_of(const std::string& name) {
  for (std::size_t i = 0; i < std::size(kStateNames); ++i)
    if (name == kStateNames[i]) return static_cast<CampaignState>(i);
  return std::nullopt;
}

CampaignQueue::CampaignQueue(fs::path dir, CampaignLimits limits, CampaignSolveBounds solve,
                             api::ParseOptions scenario, std::function<bool()> busy,
                             ModelMemory& memory, bool durable)
    : dir_(std::move(dir)),
      limits_(limits),
      solve_(solve),
      scenario_(scenario),
      busy_(std::move(busy)),
      memory_(memory) {
  if (durable) recover();
  thread_ = std::thread([this] { run(); });
  intake_ = std::thread([this] { intake(); });
}

// ---- Durability: each campaign's folder is its record -------------------------------------------
//
// campaign.json is the document (what `tubeguard campaign --resume` compares), runs/ the records
// of the runs done, and status.json the service's word on it (its order and state), written at
// every change of state. At start every folder is taken back: a finished campaign is listed
// again with its outputs, an unfinished one resumes from its records, a cancelled one or a
// folder a crash left half made is removed.

void CampaignQueue::keep_status(const Job& j) const {
  if (!durable_) return;
  json st = {{"seq", j.seq}, {"state", campaign_state_name(j.state)}};
  if (!j.error.empty()) st["error"] = j.error;
  try {
    j.dir->write_text("status.json", st.dump() + "\n");
  } catch (const campaign::CampaignIoError& e) {
    log::error("cannot keep a campaign's state", {{"campaign", j.id}, {"error", e.what()}});
  }
}

std::shared_ptr<CampaignQueue::Job> CampaignQueue::recover_one(const fs::path& folder) {
  auto j = std::make_shared<Job>();
  j->id = folder.filename().string();
  j->dir = std::make_unique<campaign::CampaignDir>(folder);
  const json st = api::parse_json_text(j->dir->read_text("status.json"));
  // The next campaign's number follows the highest one found: one past 2^53 or not an integer
  // (an edit, damage) is read as 0 and the campaign shown failed, as for an unknown state.
  std::optional<long> seq;
  try {
    if (const long n = api::json_integer<long>(st.at("seq")); n >= 0 && n <= (1L << 53)) seq = n;
  } catch (const json::exception&) {
  }
  const bool seq_valid = seq.has_value();
  j->seq = seq.value_or(0);
  const std::string state = st.at("state").get<std::string>();
  // A state this version does not know (a newer one's, an edit) is shown failed, saying so:
  // the folder and its records are kept, never removed.
  const std::optional<CampaignState> known = seq_valid ? campaign_state_of(state) : std::nullopt;
  j->state = known.value_or(CampaignState::failed);
  if (j->state == CampaignState::cancelled) return nullptr;
  // Taken back as it was accepted; one still to run must also be within today's limits.
  const std::string text = j->dir->read_text("campaign.json");
  j->campaign = campaign::parse_campaign_text(text);
  j->campaign.max_solve_seconds = solve_.max_seconds;
  j->campaign.max_solve_iterations = solve_.max_iterations;
  if (j->state == CampaignState::finished && !j->dir->has_file("summary.json"))
    j->state = CampaignState::queued;
  if (j->state == CampaignState::failed)
    j->error = known       ? st.value("error", "")
               : seq_valid ? "status.json holds the unknown state " + state
                           : std::string("status.json holds no valid seq");
  if (!ended(j->state)) {
    j->state = CampaignState::queued;
    try {
      campaign::parse_campaign_text(text, options());
    } catch (const api::ScenarioError& e) {
      j->state = CampaignState::failed;
      j->error = std::string("not resumed: past this server's limits: ") + e.what();
    }
  }
  const std::vector<bool> have = j->dir->done(j->campaign.runs());
  j->resumed = std::count(have.begin(), have.end(), true);
  j->done = j->resumed;
  return j;
}

void CampaignQueue::recover() {
  durable_ = true;
  std::error_code ec;
  std::vector<std::shared_ptr<Job>> found;
  for (const auto& e : fs::directory_iterator(dir_, ec)) {
    if (!e.is_directory(ec)) continue;
    std::shared_ptr<Job> j;
    try {
      j = recover_one(e.path());
    } catch (const std::exception& ex) {
      log::warning("campaign folder removed: it holds no campaign that can be taken back",
                   {{"campaign", e.path().filename().string()}, {"error", ex.what()}});
    }
    if (!j) {
      fs::remove_all(e.path(), ec);
      continue;
    }
    found.push_back(j);
  }
  std::sort(found.begin(), found.end(),
            [](const auto& a, const auto& b) { return a->seq < b->seq; });
  for (const auto& j : found) {
    next_id_ = std::max(next_id_, j->seq + 1);
    jobs_[j->id] = j;
    order_.push_back(j->id);
    if (j->state == CampaignState::queued) queue_.push_back(j);
    log::info("campaign recovered", {{"campaign", j->id},
                                     {"state", campaign_state_name(j->state)},
                                     {"runs_done", j->done.load()},
                                     {"runs", j->campaign.runs()}});
  }
}

CampaignQueue::~CampaignQueue() { stop(); }

void CampaignQueue::stop() {
  {
    const std::lock_guard lock(m_);
    if (stopping_ && !thread_.joinable()) return;
    stopping_ = true;
    for (auto& [_, j] : jobs_) j->cancel = true;
  }
  cv_.notify_all();
  if (thread_.joinable()) thread_.join();
  if (intake_.joinable()) intake_.join();
}

void CampaignQueue::submit(json doc, Created done) {
  {
    const std::lock_guard lock(m_);
    if (pending_.size() >= kMaxPendingIntake)
      throw HttpError{503,
                      "unavailable",
                      "campaign documents are being checked: try again shortly",
                      "",
                      {{"Retry-After", "1"}}};
    pending_.emplace_back(std::move(doc), std::move(done));
  }
  cv_.notify_all();
}

void CampaignQueue::intake() {
  block_async_signals();
  for (;;) {
    std::pair<json, Created> next;
    {
      std::unique_lock lock(m_);
      cv_.wait(lock, [this] { return stopping_ || !pending_.empty(); });
      if (stopping_) return;  // the waiting requests are answered 503 as their replies go
      next = std::move(pending_.front());
      pending_.pop_front();
    }
    json created;
    std::exception_ptr error;
    try {
      created = create(next.first);
    } catch (...) {
      error = std::current_exception();
    }
    next.first = json();  // the document's memory goes before the answer is written
    next.second(error, created);
  }
}

// A folder that cannot be written (a full or read-only state disk) is the service's trouble, as
// for sessions: 503, and the path only in the log.
void CampaignQueue::prepare(const Job& j) const {
  try {
    j.dir->prepare(j.campaign, false);
  } catch (const campaign::CampaignIoError& e) {
    log::error("cannot write a campaign's folder", {{"campaign", j.id}, {"error", e.what()}});
    std::error_code ec;
    fs::remove_all(j.dir->path(), ec);
    throw HttpError{503, "unavailable", "the campaign could not be stored: no room for its outputs",
                    ""};
  }
}

campaign::CampaignOptions CampaignQueue::options() const {
  campaign::CampaignOptions o;
  o.max_runs = limits_.max_runs;
  o.max_total_steps = limits_.max_steps;
  o.max_output_bytes = limits_.max_output_bytes;
  o.max_validation_bytes = limits_.max_validation_bytes;
  o.scenario = scenario_;
  return o;
}

json CampaignQueue::create(const json& doc) {
  auto j = std::make_shared<Job>();
  j->campaign = campaign::parse_campaign(doc, options());  // ScenarioError: 422 naming the field
  j->campaign.max_solve_seconds = solve_.max_seconds;
  j->campaign.max_solve_iterations = solve_.max_iterations;
  {
    const std::lock_guard lock(m_);
    if (jobs_.size() >= limits_.max_campaigns) {
      // The oldest ended campaign gives its place; unfinished ones are never dropped.
      auto old = std::find_if(order_.begin(), order_.end(),
                              [this](const std::string& id) { return ended(jobs_[id]->state); });
      if (old == order_.end())
        throw api::LimitError("", "the service holds " + std::to_string(limits_.max_campaigns) +
                                      " unfinished campaigns: delete one or wait");
      std::error_code ec;
      fs::remove_all(jobs_[*old]->dir->path(), ec);
      jobs_.erase(*old);
      order_.erase(old);
    }
    j->id = "c" + new_id();
    j->seq = next_id_++;
    j->dir = std::make_unique<campaign::CampaignDir>(dir_ / j->id);
    prepare(*j);
    keep_status(*j);
    jobs_[j->id] = j;
    order_.push_back(j->id);
    queue_.push_back(j);
  }
  cv_.notify_all();
  return *describe(j->id);
}

std::optional<json> CampaignQueue::describe(const std::string& id) const {
  const std::lock_guard lock(m_);
  const auto it = jobs_.find(id);
  if (it == jobs_.end()) return std::nullopt;
  const Job& j = *it->second;
  const long runs = j.campaign.runs(), done = j.done.load();
  json d = {{"id", j.id},
            {"name", j.campaign.name},
            {"state", campaign_state_name(j.state)},
            {"runs", runs},
            {"runs_done", done},
            {"progress", runs > 0 ? static_cast<double>(done) / static_cast<double>(runs) : 0.0}};
  if (!j.error.empty()) d["error"] = j.error;
  if (j.state == CampaignState::finished) {
    namespace paths = api::paths;
    d["files"] = {{"runs_csv", paths::of(paths::campaign_runs_csv, j.id)},
                  {"summary_csv", paths::of(paths::campaign_summary_csv, j.id)},
                  {"summary_json", paths::of(paths::campaign_summary_json, j.id)},
                  {"figures", json::array()}};
    std::error_code ec;
    std::vector<std::string> names;
    for (const auto& f : fs::directory_iterator(j.dir->path() / "figures", ec))
      names.push_back(f.path().stem().string());
    std::sort(names.begin(), names.end());
    for (const auto& n : names) {
      std::string url = paths::of(paths::campaign_figure, j.id);
      url += "?name=";
      url += n;
      d["files"]["figures"].push_back(url);
    }
  }
  return d;
}

json CampaignQueue::list() const {
  std::vector<std::string> ids;
  {
    const std::lock_guard lock(m_);
    ids.assign(order_.begin(), order_.end());
  }
  json out = json::array();
  for (const auto& id : ids)
    if (auto d = describe(id)) {
      d->erase("summary");
      out.push_back(std::move(*d));
    }
  return {{"campaigns", out}};
}

bool CampaignQueue::remove(const std::string& id) {
  std::shared_ptr<Job> j;
  {
    const std::lock_guard lock(m_);
    const auto it = jobs_.find(id);
    if (it == jobs_.end()) return false;
    j = it->second;
    j->cancel = true;
    j->state = CampaignState::cancelled;
    keep_status(*j);  // should the process die before the folder goes, a restart removes it
    jobs_.erase(it);
    order_.erase(std::find(order_.begin(), order_.end(), id));
    queue_.erase(std::remove(queue_.begin(), queue_.end(), j), queue_.end());
  }
  // A running campaign's threads stop at their next step; its folder goes once they have (the
  // campaign thread removes it then, as it holds the last reference).
  if (j.use_count() == 1) {
    std::error_code ec;
    fs::remove_all(j->dir->path(), ec);
  }
  return true;
}

std::optional<std::string> CampaignQueue::file(const std::string& id, const std::string& name,
                                               bool& ready, std::size_t max_bytes) const {
  fs::path p;
  {
    const std::lock_guard lock(m_);
    const auto it = jobs_.find(id);
    if (it == jobs_.end()) return std::nullopt;
    ready = it->second->state == CampaignState::finished;
    if (!ready) return std::string();
    p = it->second->dir->path() / name;
  }
  std::error_code ec;
  const auto size = fs::file_size(p, ec);
  if (ec || size > max_bytes) return std::nullopt;
  std::ifstream in(p, std::ios::binary);
  if (!in) return std::nullopt;
  return std::string(std::istreambuf_iterator<char>(in), {});
}

void CampaignQueue::run() {
  block_async_signals();  // the runner threads inherit the mask
  for (;;) {
    std::shared_ptr<Job> j;
    {
      std::unique_lock lock(m_);
      cv_.wait(lock, [this] { return stopping_ || !queue_.empty(); });
      if (stopping_) return;
      j = queue_.front();
      queue_.pop_front();
      j->state = CampaignState::running;
      keep_status(*j);
    }
    run_one(*j);
    const std::lock_guard lock(m_);
    if (!jobs_.count(j->id)) {  // deleted while it ran
      std::error_code ec;
      fs::remove_all(j->dir->path(), ec);
    }
  }
}

double& CampaignQueue::waited_in_step() {
  thread_local double waited = 0.0;
  return waited;
}

void CampaignQueue::give_way(const Job& j, double budget_s) const {
  if (!busy_ || !busy_()) return;
  const double t0 = campaign::now_s();
  double waited = 0.0;
  while (busy_() && !j.cancel.load() && waited_in_step() + waited < budget_s) {
    std::this_thread::sleep_for(std::chrono::microseconds(100));
    waited = campaign::now_s() - t0;
  }
  waited_in_step() += waited;
}

void CampaignQueue::run_one(Job& j) {  // NOLINT(readability-function-size)
  // The runs without a record: all of them, or what a restart left to do.
  std::vector<long> todo;
  const std::vector<bool> have = j.dir->done(j.campaign.runs());
  for (long i = 0; i < j.campaign.runs(); ++i)
    if (!have[static_cast<std::size_t>(i)]) todo.push_back(i);
  campaign::RunnerOptions o;
  o.jobs = limits_.jobs;
  o.cancel = &j.cancel;
  o.nice = limits_.nice;
  o.progress = [&j](long n, long) { j.done = j.resumed + n; };
  // Nice 19 does not keep a runner off the core (or the hyperthread sibling) a stepper needs:
  // so a runner waits while any stepper is stepping, before each step and between the Ipopt
  // iterations of its solve, which gives way within an iteration (~0.2 ms). Waiting changes no
  // number of the run; but Ipopt's CPU-time limit counts the whole process's CPU, so the waits
  // of one step are capped (kMaxWaitPerStep) to leave a solve its limit.
  o.yield = [this, &j] {
    give_way(j, 1e9);  // no solve is under way: as long as the steppers step
    waited_in_step() = 0.0;
  };
  o.between_iterations = [this, &j] { give_way(j, kMaxWaitPerStep); };
  // The sessions come first: a run waits until its model fits beside theirs.
  o.hold = [this, &j](const api::Scenario& s) -> std::shared_ptr<void> {
    const std::size_t bytes = api::run_model_bytes(*s.run.plant.compiled);
    std::optional<ModelMemory::Lease> held = memory_.wait(bytes, j.cancel);
    if (held) return std::make_shared<ModelMemory::Lease>(std::move(*held));
    if (j.cancel) return nullptr;  // its first step stops it
    throw std::runtime_error("a run's model needs " + std::to_string(bytes) +
                             " bytes of model memory, more than --max-model-memory (" +
                             std::to_string(memory_.limit()) + ")");
  };
  CampaignState state = CampaignState::finished;
  std::string error;
  try {
    // In a thread of its own: the campaign thread stays at normal priority for the next one.
    std::exception_ptr failure;
    std::thread worker([&] {
      try {
        campaign::run_campaign(j.campaign, todo, *j.dir, o);
        if (j.cancel) return;
        std::unique_ptr<render::Renderer> renderer;
        const auto png = [&renderer](const render::Figure& f) {
          if (!renderer) renderer = std::make_unique<render::Renderer>();
          return renderer->png(f);
        };
        j.dir->finish(j.campaign, [&png](const campaign::CampaignSummary& s) {
          return report::campaign_figure_files(s, png);
        });
      } catch (...) {
        failure = std::current_exception();
      }
    });
    worker.join();
    if (failure) std::rethrow_exception(failure);
    if (j.cancel) state = CampaignState::cancelled;
  } catch (const campaign::CampaignIoError& e) {
    state = CampaignState::failed;
    error = "its outputs could not be written (is the state disk full?)";  // no paths to clients
    log::error("campaign failed", {{"campaign", j.id}, {"error", e.what()}});
  } catch (const std::exception& e) {
    state = CampaignState::failed;
    error = e.what();
    log::error("campaign failed", {{"campaign", j.id}, {"error", error}});
  }
  const std::lock_guard lock(m_);
  // Stopped by the service's shutdown, not by DELETE: it stays running, to resume at the start.
  if (stopping_ && state == CampaignState::cancelled && j.state != CampaignState::cancelled) return;
  if (j.state == CampaignState::cancelled) return;  // deleted meanwhile
  j.state = state;
  j.error = error;
  keep_status(j);
}

}  // namespace tubeguard::server
