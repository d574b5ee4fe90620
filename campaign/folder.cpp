#include "campaign/folder.hpp"

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iterator>

#include "campaign/runs_csv.hpp"

namespace tubeguard::campaign {

namespace fs = std::filesystem;

namespace {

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

std::string campaign_json_text(const Campaign& c) { return c.document.dump(2) + "\n"; }

fs::path CampaignDir::record_path(long index) const {
  char name[32];
  std::snprintf(name, sizeof name, "%08ld.json", index);
  return dir_ / "runs" / name;
}

fs::path CampaignDir::samples_path(long index, SamplesForm form) const {
  char name[32];
  std::snprintf(name, sizeof name, "%08ld", index);
  return dir_ / "samples" / (name + std::string(samples_extension(form)));
}

bool CampaignDir::has_samples(long index, SamplesForm form) const {
  std::error_code ec;
  return fs::exists(samples_path(index, form), ec);
}

void CampaignDir::prepare(const Campaign& c, bool resume, bool samples) const {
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
  if (samples) make_dirs(dir_ / "samples");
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

void CampaignDir::write_record(const RunRecord& r) const {
  write_atomically(record_path(r.index), record_json(r).dump() + "\n");
}

RunRecord CampaignDir::read_record(long index) const {
  const fs::path p = record_path(index);
  try {
    RunRecord r = record_from_json(nlohmann::json::parse(read_file(p)));
    if (r.index != index)
      throw CampaignIoError(p.string() + " holds run " + std::to_string(r.index));
    return r;
  } catch (const nlohmann::json::exception& e) {
    throw CampaignIoError(p.string() + " is not a run record: " + e.what());
  }
}

void CampaignDir::finish(const Campaign& c, const FigureFiles& figures,
                         const Dataset* dataset) const {
  const long runs = c.runs();
  const std::vector<bool> have = done(runs);
  for (long i = 0; i < runs; ++i) {
    if (!have[static_cast<std::size_t>(i)])
      throw CampaignIoError(record_path(i).string() + " is missing (run " + std::to_string(i) +
                            " of " + std::to_string(runs) + " has not run)");
    if (dataset && !has_samples(i, dataset->form))
      throw CampaignIoError(samples_path(i, dataset->form).string() + " is missing (run " +
                            std::to_string(i) + " of " + std::to_string(runs) +
                            " ran without --samples)");
  }
  SummaryBuilder summary(c);
  std::string csv = runs_csv_header(c), timings = "index,median_solve_ms\n";
  for (long i = 0; i < runs; ++i) {
    const RunRecord r = read_record(i);
    csv += runs_csv_row(c, r);
    char line[64];
    std::snprintf(line, sizeof line, "%ld,%.4f\n", i, r.median_solve_ms);
    timings += line;
    summary.add(r);
  }
  const CampaignSummary s = summary.finish();
  write_atomically(dir_ / "runs.csv", csv);
  write_atomically(dir_ / "timings.csv", timings);
  write_atomically(dir_ / "summary.csv", summary_csv(s));
  write_atomically(dir_ / "summary.json", summary_json_text(s));
  try {
    if (dataset) write_dataset_files(*this, c, *dataset);
  } catch (const DatasetError& e) {
    throw CampaignIoError(e.what());
  }
  if (!figures) return;
  make_dirs(dir_ / "figures");
  for (const auto& [name, bytes] : figures(s)) write_atomically(dir_ / "figures" / name, bytes);
}

}  // namespace tubeguard::campaign
