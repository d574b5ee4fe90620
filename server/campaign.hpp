// Running a campaign (api/campaign.hpp) into its output folder, on threads: shared by
// `tubeguard campaign` and the service's /v1/campaigns.
//
// The folder holds campaign.json (the document as run) and runs/NNNNNNNN.json, one record per run
// written atomically as the run ends, in any order; finish() reads them back in index order and
// writes runs.csv, summary.csv, summary.json and figures/, so those bytes do not depend on how
// the runs were split or when they ran. timings.csv (wall-clock solve times) is the exception.
#pragma once

#include <atomic>
#include <filesystem>
#include <functional>
#include <stdexcept>
#include <string>
#include <vector>

#include "api/campaign.hpp"
#include "render/figure.hpp"

namespace tubeguard::server {

// Something about the folder or its files: the message names the file.
class CampaignIoError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class CampaignDir {
 public:
  explicit CampaignDir(std::filesystem::path dir) : dir_(std::move(dir)) {}

  // Makes the folder and writes campaign.json. An existing folder must be empty, or with
  // `resume` hold the same campaign.json byte for byte.
  void prepare(const api::Campaign& c, bool resume) const;
  // Which runs have their record (a leftover temporary file is not one).
  std::vector<bool> done(long runs) const;
  void write_record(const api::RunRecord& r) const;
  api::RunRecord read_record(long index) const;
  bool has_record(long index) const;
  std::filesystem::path record_path(long index) const;
  // The outputs, from every run's record; throws CampaignIoError naming the first missing run.
  // `png` renders a figure (the caller's renderer); figures it cannot draw are left out.
  void finish(const api::Campaign& c,
              const std::function<std::string(const render::Figure&)>& png) const;
  const std::filesystem::path& path() const { return dir_; }
  // A file of the folder's own (the service's status.json), written atomically; read whole.
  void write_text(const std::string& name, const std::string& bytes) const;
  std::string read_text(const std::string& name) const;  // CampaignIoError if unreadable
  bool has_file(const std::string& name) const;

 private:
  std::filesystem::path dir_;
};

// The document text campaign.json holds (and a resume compares).
std::string campaign_json_text(const api::Campaign& c);

struct RunnerOptions {
  int jobs = 1;
  // After each run, from the thread that ran it (serialize inside if needed).
  std::function<void(long done, long total)> progress;
  const std::atomic<bool>* cancel = nullptr;  // checked at every step
  // Called before every step of every run: where a campaign in the service waits for the live
  // sessions (it may block).
  std::function<void()> yield;
  // Called between two Ipopt iterations of every solve (it may block): where a campaign in the
  // service gives way to a stepper that starts mid-solve.
  std::function<void()> between_iterations;
  int nice = 0;  // the threads (the caller's too) run at this nice value (0: as they are)
};

// Runs `todo` (run indices) on `jobs` threads, each run's record written as it ends. Returns how
// many were written; stops early, leaving whole records only, when cancelled. A run that throws
// anything but a cancellation stops the campaign and the error is rethrown here.
long run_campaign(const api::Campaign& c, const std::vector<long>& todo, const CampaignDir& dir,
                  const RunnerOptions& options);

// The figure files of a summary: name (e.g. "tradeoff.png") and figure.
std::vector<std::pair<std::string, render::Figure>> campaign_figures(const api::CampaignSummary& s);

}  // namespace tubeguard::server
