// Running a campaign's runs on threads, each run's record written into its folder as it ends.
#pragma once

#include <atomic>
#include <functional>
#include <memory>
#include <vector>

#include "campaign/campaign.hpp"
#include "campaign/folder.hpp"

namespace tubeguard::campaign {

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
  // Called with each run's scenario before its session is made, on its thread; what it returns
  // is kept until the run has ended: where a campaign in the service holds its runs' share of
  // the model memory (it may block; what it throws stops the campaign).
  std::function<std::shared_ptr<void>(const api::Scenario&)> hold;
  // With a dataset, each run's samples file is written (whole, before its record).
  const Dataset* dataset = nullptr;
};

// Runs `todo` (run indices) on `jobs` threads, each run's record written as it ends. Returns how
// many were written; stops early, leaving whole records only, when cancelled. A run that throws
// anything but a cancellation stops the campaign and the error is rethrown here.
long run_campaign(const Campaign& c, const std::vector<long>& todo, const CampaignDir& dir,
                  const RunnerOptions& options);

}  // namespace tubeguard::campaign
