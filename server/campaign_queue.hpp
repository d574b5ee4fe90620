// The service's campaigns (POST/GET/DELETE /v1/campaigns): a bounded list of them, run one at a
// time on background threads that take only the CPU the live sessions leave (nice 19, and they
// wait while a stepper is busy), each into its own folder as `tubeguard campaign` writes.
#pragma once

#include <atomic>
#include <condition_variable>
#include <deque>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <thread>

#include "campaign/campaign.hpp"
#include "campaign/folder.hpp"
#include "server/model_memory.hpp"

namespace tubeguard::server {

struct CampaignLimits {
  std::size_t max_campaigns = 8;       // kept, finished or not; the oldest ended one makes room
  long max_runs = 2000;                // per campaign
  long max_steps = 5'000'000;          // per campaign, summed over its runs
  int jobs = 1;                        // threads of the running campaign
  int nice = 19;                       // of the campaign's threads
  double max_output_bytes = 64e6;      // what its outputs may take (campaign::output_bytes)
  double max_validation_bytes = 64e6;  // scenario text checked: the base's size x the points
};

// Caps on each solve of a campaign's runs over its document's: the sessions' bounds
// (ServiceOptions::solve_time_limit, solve_iteration_limit), which are the only setting of them.
struct CampaignSolveBounds {
  double max_seconds = 0.0;  // 0: the document's own
  int max_iterations = 0;
};

// Where a campaign of the queue is; status.json and the API spell it as campaign_state_name().
enum class CampaignState { queued, running, finished, failed, cancelled };
const char* campaign_state_name(CampaignState s);
std::optional<CampaignState> campaign_state_of(const std::string& name);

class CampaignQueue {
 public:
  // `dir`: where the campaigns' folders go (made when needed). `busy`: true while a live session
  // is being stepped, when campaign threads wait. `memory`: where each run holds its model's
  // share while it runs (a runner waits for room). `durable`: the folders outlive the process
  // (a state folder): those there are taken back first, finished ones listed and unfinished
  // ones resumed from their records.
  CampaignQueue(std::filesystem::path dir, CampaignLimits limits, CampaignSolveBounds solve,
                api::ParseOptions scenario, std::function<bool()> busy, ModelMemory& memory,
                bool durable = false);
  ~CampaignQueue();  // cancels the running one and joins

  // Validates and queues; returns the new campaign's description. Throws ScenarioError (422)
  // and api::LimitError (409) when full of unfinished campaigns.
  nlohmann::json create(const nlohmann::json& doc);
  // create() on the intake thread, so that checking a large document never holds an I/O thread;
  // `done` gets the description or what create() threw. Throws HttpError 503 when
  // kMaxPendingIntake documents already wait.
  using Created =
      std::function<void(const std::exception_ptr& error, const nlohmann::json& created)>;
  void submit(nlohmann::json doc, Created done);
  static constexpr std::size_t kMaxPendingIntake = 4;
  std::optional<nlohmann::json> describe(const std::string& id) const;
  nlohmann::json list() const;
  // Cancels (if still running) and deletes the campaign and its folder; false if unknown.
  bool remove(const std::string& id);
  // A finished campaign's output file (runs.csv, summary.csv, figures/NAME.png); nullopt when
  // the campaign is unknown, `ready` false while it is not finished.
  // Past `max_bytes`, nullopt (as for a missing file).
  std::optional<std::string> file(const std::string& id, const std::string& name, bool& ready,
                                  std::size_t max_bytes = SIZE_MAX) const;
  void stop();

 private:
  struct Job;
  void prepare(const Job& j) const;  // its folder, or HttpError 503
  campaign::CampaignOptions options() const;
  void recover();
  std::shared_ptr<Job> recover_one(const std::filesystem::path& folder);  // null: cancelled
  void keep_status(const Job& j) const;
  // Waits while a stepper is stepping, at most budget_s less what this thread waited in the
  // current step.
  void give_way(const Job& j, double budget_s) const;
  static double& waited_in_step();                 // the calling runner thread's
  static constexpr double kMaxWaitPerStep = 0.25;  // s: at most 0.5 s of a 2-core process's CPU
  void run();                                      // the campaign thread
  void intake();                                   // the intake thread
  void run_one(Job& j);

  std::filesystem::path dir_;
  CampaignLimits limits_;
  CampaignSolveBounds solve_;
  api::ParseOptions scenario_;
  std::function<bool()> busy_;
  ModelMemory& memory_;
  mutable std::mutex m_;
  std::condition_variable cv_;
  std::map<std::string, std::shared_ptr<Job>> jobs_;
  std::deque<std::string> order_;  // ids, oldest first
  std::deque<std::shared_ptr<Job>> queue_;
  long next_id_ = 1;
  bool stopping_ = false;
  bool durable_ = false;
  std::deque<std::pair<nlohmann::json, Created>> pending_;  // for the intake thread
  std::thread thread_, intake_;
};

}  // namespace tubeguard::server
