// A campaign's output folder, shared by `tubeguard campaign` and the service's /v1/campaigns.
//
// The folder holds campaign.json (the document as run) and runs/NNNNNNNN.json, one record per run
// written atomically as the run ends, in any order (with --samples, samples/NNNNNNNN.csv before
// it); finish() reads them back in index order and
// writes runs.csv, summary.csv, summary.json and figures/, so those bytes do not depend on how
// the runs were split or when they ran. timings.csv (wall-clock solve times) is the exception.
#pragma once

#include <filesystem>
#include <functional>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "campaign/campaign.hpp"
#include "campaign/dataset.hpp"
#include "campaign/record.hpp"
#include "campaign/summary.hpp"

namespace tubeguard::campaign {

// Something about the folder or its files: the message names the file.
class CampaignIoError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// The figure files of a summary: name ("tradeoff.png") and bytes (report::campaign_figure_files).
using FigureFiles =
    std::function<std::vector<std::pair<std::string, std::string>>(const CampaignSummary&)>;

class CampaignDir {
 public:
  explicit CampaignDir(std::filesystem::path dir) : dir_(std::move(dir)) {}

  // Makes the folder (and samples/ for a dataset) and writes campaign.json. An existing folder
  // must be empty, or with `resume` hold the same campaign.json byte for byte.
  void prepare(const Campaign& c, bool resume, bool samples = false) const;
  // Which runs have their record (a leftover temporary file is not one).
  std::vector<bool> done(long runs) const;
  void write_record(const RunRecord& r) const;
  RunRecord read_record(long index) const;
  bool has_record(long index) const;
  std::filesystem::path record_path(long index) const;
  // A run's samples file (samples/NNNNNNNN.csv or .csv.gz), and whether it is there whole.
  std::filesystem::path samples_path(long index, SamplesForm form) const;
  bool has_samples(long index, SamplesForm form) const;
  // The outputs, from every run's record; throws CampaignIoError naming the first missing run.
  // `figures` draws the figures (the caller's renderer); none without it. With a `dataset`,
  // every run's samples file must be there too, and labels.csv and DATASET.md are written.
  void finish(const Campaign& c, const FigureFiles& figures,
              const Dataset* dataset = nullptr) const;
  const std::filesystem::path& path() const { return dir_; }
  // A file of the folder's own (the service's status.json), written atomically; read whole.
  void write_text(const std::string& name, const std::string& bytes) const;
  std::string read_text(const std::string& name) const;  // CampaignIoError if unreadable
  bool has_file(const std::string& name) const;

 private:
  std::filesystem::path dir_;
};

// The document text campaign.json holds (and a resume compares).
std::string campaign_json_text(const Campaign& c);

}  // namespace tubeguard::campaign
