// A campaign as a labelled dataset (`tubeguard campaign FILE --samples`): every run's samples CSV
// under samples/ (the bytes `tubeguard run --samples` writes for the run's scenario, gzip'd when
// large), and beside them labels.csv (every attack's window per run, with the lost and late
// steps of a channel effect counted from the samples) and DATASET.md, a datasheet for whoever
// trains a detector on it. Everything here is a function of the campaign and the samples: the
// same bytes for any split of the runs.
#pragma once

#include <atomic>
#include <filesystem>
#include <memory>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>

#include "campaign/campaign.hpp"
#include "engine/sample.hpp"

namespace tubeguard::campaign {

class CampaignDir;

enum class SamplesForm { csv, gzip };

// The defaults of the CLI's --samples-limit and of when it compresses (api/CONTRACT.md, "Labelled
// datasets"). The size of a dataset is that of its CSV text, before any compression.
inline constexpr double kDefaultSamplesLimit = 4.0 * 1024 * 1024 * 1024;  // 4 GiB
inline constexpr double kGzipAbove = 256.0 * 1024 * 1024;                 // 256 MiB estimated
// What the estimate takes a value to cost with its comma: a noisy level in its shortest form is
// 18 to 22 characters, a flag or a status 1 to 12.
inline constexpr double kBytesPerValue = 16.0;

struct DatasetOptions {
  double limit = kDefaultSamplesLimit;
  bool gzip = false;  // compress whatever the estimate
};

// What a dataset is asked to be, and what it has written so far.
struct Dataset {
  SamplesForm form = SamplesForm::csv;
  double limit = kDefaultSamplesLimit;
  double estimate = 0.0;                      // bytes of CSV text, samples_estimate()
  mutable std::atomic<long long> written{0};  // bytes of CSV text, the files already there too
};

class DatasetError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Runs × steps × columns × kBytesPerValue, summed over the grid points.
double samples_estimate(const Campaign& c);
// The form and the bound; throws DatasetError when the estimate is over the limit.
std::unique_ptr<Dataset> plan_dataset(const Campaign& c, const DatasetOptions& options);
std::string_view samples_extension(SamplesForm form);  // ".csv", ".csv.gz"

// One run's samples file: the CSV streamed into a temporary file (deflated for gzip) and renamed
// when closed, so a run has its whole file or none. Each row counts towards the dataset's limit
// (DatasetError past it).
class SamplesFile {
 public:
  SamplesFile(const std::filesystem::path& path, const Dataset& dataset,
              std::vector<std::string> detectors);
  ~SamplesFile();
  SamplesFile(const SamplesFile&) = delete;
  SamplesFile& operator=(const SamplesFile&) = delete;
  void add(const engine::Sample& s);
  void close();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// The CSV text of a samples file of either form; throws DatasetError.
std::string read_samples(const std::filesystem::path& path);
// Gzip of `text`, byte-deterministic (no name, mtime 0): what a .csv.gz holds.
std::string gzip(std::string_view text);
// Bytes of CSV text a samples file holds (a .csv.gz's trailer says it).
double samples_text_bytes(const std::filesystem::path& path);

// labels.csv and DATASET.md, from the campaign and every run's samples file.
void write_dataset_files(const CampaignDir& dir, const Campaign& c, const Dataset& dataset);

// What each column of the samples CSV means, one row per CSV field of engine::sample_fields and
// per value of engine::reading_fields (a test checks that the tables cover them).
struct ColumnDoc {
  std::string_view name;  // the field's name (its columns are named after it)
  std::string_view meaning;
  bool label = false;  // ground truth a detector must not read
};
std::span<const ColumnDoc> sample_column_docs();
std::span<const ColumnDoc> reading_column_docs();

}  // namespace tubeguard::campaign
