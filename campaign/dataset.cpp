#include "campaign/dataset.hpp"

#include <zlib.h>

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <map>
#include <optional>
#include <set>

#include "api/csv.hpp"
#include "campaign/cells.hpp"
#include "campaign/folder.hpp"
#include "engine/attack.hpp"
#include "engine/model.hpp"

namespace tubeguard::campaign {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

constexpr ColumnDoc kSampleDocs[] = {
    {"t", "time of step k, k dt (s); row k of the file is step k"},
    {"x", "the plant's true state x_k, one column per state (never seen by the controller)"},
    {"y",
     "the measurement the controller used at k: the measured states + noise + y^a, of the "
     "step it was taken at when late (y_age > 0), held when none arrived (y_lost)"},
    {"u", "the controller's input u*_{0|k}, one column per input (u alone for one input)"},
    {"u_applied", "the input the actuator applied: sat(u delivered + u^a)"},
    {"ref", "the reference ref[k] the tube residual is judged against (of the measurement's step)"},
    {"residual",
     "the tube residual |y_k - ref[k]|_2 (0 at k = 0 and on a step without a "
     "measurement)"},
    {"cusum", "the primary CUSUM's statistic S_{k+1} before any reset"},
    {"alarm", "1 when the primary CUSUM alarms at k"},
    {"slack", "the tube's slack in the applied plan (0 while the tube holds)"},
    {"ya",
     "the sensor attack's injected value y^a_k, per output: non-zero only while a sensor "
     "value attack on that output is active",
     true},
    {"ua",
     "the actuator attack's injected value u^a_k, per input: non-zero only while an "
     "actuator value attack on that input is active",
     true},
    {"solver_status", "Ipopt's status of the step's solve, by name"},
    {"iterations", "Ipopt's iterations of the step's solve"},
    {"attacks",
     "how many attacks (value attacks and channel effects) are active at k: the label "
     "of an attacked step is attacks > 0",
     true},
    {"tube", "1 while the tube constraint is enabled"},
    {"radius", "the tube's radius epsilon in force"},
    {"delta", "the primary CUSUM's drift delta in force"},
    {"threshold", "the primary CUSUM's threshold gamma in force"},
    {"setpoint", "the setpoint in force, per output"},
    {"response", "where the solve started: 0 the sensors, 1 the model (a response engaged)"},
    {"missed", "1 when an external plant's measurement never came (0 in a simulated run)", true},
    {"y_age",
     "the age in steps of the measurement the controller used (0 fresh): a sensor-path "
     "delay or loss",
     true},
    {"y_lost", "1 when no measurement arrived at k (the sensor path lost it or holds it)", true},
    {"u_age", "the age in steps of the command the actuator applied (0 fresh)", true},
    {"u_lost", "1 when no command arrived at the actuator at k (it holds the last)", true},
};

constexpr ColumnDoc kReadingDocs[] = {
    {"statistic", "the watching detector's statistic (column NAME_stat)"},
    {"level", "its statistic / threshold: an alarm is level > 1 (NAME_level)"},
    {"alarm", "1 when it alarms at k (NAME_alarm)"},
};

const ColumnDoc* doc_of(std::span<const ColumnDoc> docs, std::string_view name) {
  for (const ColumnDoc& d : docs)
    if (d.name == name) return &d;
  return nullptr;
}

// Deflates into gzip's form with zlib's default header (no name, mtime 0, the OS byte of the
// build): the same text gives the same bytes.
class Deflater {
 public:
  Deflater() {
    if (deflateInit2(&z_, 6, Z_DEFLATED, 15 + 16, 8, Z_DEFAULT_STRATEGY) != Z_OK)
      throw DatasetError("zlib: cannot start a gzip stream");
  }
  ~Deflater() { deflateEnd(&z_); }
  Deflater(const Deflater&) = delete;
  Deflater& operator=(const Deflater&) = delete;
  // Appends to `out` what `in` deflates to so far (all of it with `finish`).
  void run(std::string_view in, bool finish, std::string& out) {
    z_.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(in.data()));
    z_.avail_in = static_cast<uInt>(in.size());
    unsigned char buf[1 << 15];
    int rc = Z_OK;
    do {
      z_.next_out = buf;
      z_.avail_out = sizeof buf;
      rc = deflate(&z_, finish ? Z_FINISH : Z_NO_FLUSH);
      if (rc == Z_STREAM_ERROR) throw DatasetError("zlib: deflate failed");
      out.append(reinterpret_cast<const char*>(buf), sizeof buf - z_.avail_out);
    } while (z_.avail_out == 0 || (finish && rc != Z_STREAM_END));
  }

 private:
  z_stream z_{};
};

std::string read_bytes(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  if (!in) throw DatasetError("cannot read " + p.string());
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

std::vector<std::string_view> split(std::string_view line) {
  std::vector<std::string_view> cells;
  for (std::size_t from = 0;;) {
    const std::size_t comma = line.find(',', from);
    cells.push_back(line.substr(from, comma - from));
    if (comma == std::string_view::npos) return cells;
    from = comma + 1;
  }
}

double number(std::string_view cell) {
  return cell.empty() ? 0.0 : std::strtod(std::string(cell).c_str(), nullptr);
}

// What labels.csv needs of a run's samples: per step, the path columns.
struct StepFlags {
  bool y_lost = false, u_lost = false;
  bool y_late = false, u_late = false;
};

std::vector<StepFlags> step_flags(const std::string& text, const fs::path& p) {
  std::vector<StepFlags> steps;
  std::size_t at = text.find('\n');
  if (at == std::string::npos) return steps;
  const std::vector<std::string_view> head = split(std::string_view(text).substr(0, at));
  const auto column = [&](std::string_view name) {
    const auto it = std::find(head.begin(), head.end(), name);
    if (it == head.end()) throw DatasetError(p.string() + " has no column " + std::string(name));
    return static_cast<std::size_t>(it - head.begin());
  };
  const std::size_t yl = column("y_lost"), ya = column("y_age"), ul = column("u_lost"),
                    ua = column("u_age");
  for (++at; at < text.size();) {
    const std::size_t end = text.find('\n', at);
    const std::vector<std::string_view> row = split(std::string_view(text).substr(at, end - at));
    if (row.size() != head.size())
      throw DatasetError(p.string() + ": row " + std::to_string(steps.size()) + " has " +
                         std::to_string(row.size()) + " cells, not " + std::to_string(head.size()));
    StepFlags f;
    f.y_lost = number(row[yl]) != 0.0;
    f.u_lost = number(row[ul]) != 0.0;
    f.y_late = !f.y_lost && number(row[ya]) > 0.0;
    f.u_late = !f.u_lost && number(row[ua]) > 0.0;
    steps.push_back(f);
    if (end == std::string::npos) break;
    at = end + 1;
  }
  return steps;
}

// A grid point's scenario and the profile types its document names.
struct PointInfo {
  api::Scenario scenario;
  std::vector<std::string> types;
  std::string model;
};

PointInfo point_info(const Campaign& c, long run) {
  const json doc = run_document(c, run);
  PointInfo info{api::parse_scenario(doc), {}, {}};
  if (doc.contains("attacks"))
    for (const json& a : doc["attacks"])
      info.types.push_back(a["profile"]["type"].get<std::string>());
  info.model = info.scenario.run.plant.model;
  return info;
}

void cell(std::string& out, long v) { out += ',' + std::to_string(v); }
void cell(std::string& out, double v) {
  out += ',';
  append_num(out, v);
}

// labels.csv's rows of one run.
void label_rows(std::string& out, const Campaign& c, long run, const PointInfo& info,
                const std::vector<StepFlags>& steps) {
  const std::string lead = std::to_string(run) + "," + std::to_string(c.point_of(run)) + "," +
                           std::to_string(c.seed_of(run));
  const engine::RunConfig& cfg = info.scenario.run;
  if (cfg.attacks.empty()) {
    out += lead + ",,,,,,,,,,,\n";
    return;
  }
  const double dt = cfg.plant.dt, duration = static_cast<double>(info.scenario.steps) * dt;
  for (std::size_t j = 0; j < cfg.attacks.size(); ++j) {
    const engine::AttackConfig& a = cfg.attacks[j];
    const engine::Attack attack(a, dt);
    const bool effect = engine::channel_effect(a.profile);
    const bool sensor = a.channel == engine::Channel::sensor;
    std::optional<long> first, last;
    for (long k = 0; k < info.scenario.steps; ++k)
      if (attack.active(k)) {
        if (!first) first = k;
        last = k;
      }
    long active = 0, lost = 0, late = 0;
    if (first)
      for (long k = *first; k <= *last && k < static_cast<long>(steps.size()); ++k) {
        const StepFlags& f = steps[static_cast<std::size_t>(k)];
        ++active;
        lost += (sensor ? f.y_lost : f.u_lost) ? 1 : 0;
        late += (sensor ? f.y_late : f.u_late) ? 1 : 0;
      }
    out += lead;
    cell(out, static_cast<long>(j));
    out += sensor ? ",sensor" : ",actuator";
    out += effect ? std::string(",") : "," + std::to_string(a.index);
    out += "," + info.types[j];
    cell(out, std::min(a.start, duration));
    cell(out, std::min(a.end.value_or(duration), duration));
    out += ',';
    if (first) out += std::to_string(*first);
    out += ',';
    if (last) out += std::to_string(*last);
    cell(out, active);
    if (effect) {
      cell(out, lost);
      cell(out, late);
    } else {
      out += ",,";
    }
    out += '\n';
  }
}

std::string bytes_text(double n) {
  char buf[64];
  if (n >= 1024.0 * 1024.0)
    std::snprintf(buf, sizeof buf, "%.0f bytes (%.1f MiB)", n, n / (1024.0 * 1024.0));
  else
    std::snprintf(buf, sizeof buf, "%.0f bytes", n);
  return buf;
}

std::string code(std::string_view s) { return "`" + std::string(s) + "`"; }

// Text in a Markdown table's cell: a bar would end the cell.
std::string in_cell(std::string_view s) {
  std::string out;
  for (char ch : s) {
    if (ch == '|') out += '\\';
    out += ch;
  }
  return out;
}

// The columns of every point's header under the field they come from, in the header's order.
struct Columns {
  std::vector<std::string> fields;  // sample fields then reading fields, in order
  std::map<std::string, std::vector<std::string>> names;
  void add(const std::string& field, const std::string& column) {
    if (names.find(field) == names.end()) fields.push_back(field);
    auto& v = names[field];
    if (std::find(v.begin(), v.end(), column) == v.end()) v.push_back(column);
  }
};

Columns columns_of(const std::vector<const PointInfo*>& points) {
  Columns cols;
  for (const PointInfo* p : points) {
    const engine::Dims d = engine::dims(*p->scenario.run.plant.compiled);
    for (const engine::SampleField& f : engine::sample_fields) {
      if (!f.in_csv()) continue;
      for (int i = 0, n = f.width(d); i < n; ++i) cols.add(std::string(f.name), f.column(i, n));
    }
  }
  for (const PointInfo* p : points)
    for (const std::string& det : api::detector_names(p->scenario.run))
      for (const engine::ReadingField& f : engine::reading_fields)
        cols.add("reading:" + std::string(f.name), det + std::string(f.suffix));
  return cols;
}

std::string attack_text(const engine::AttackConfig& a, const std::string& type) {
  std::string s =
      code(type) + " on the " + (a.channel == engine::Channel::sensor ? "sensor" : "actuator");
  if (!engine::channel_effect(a.profile))
    s += " " + std::to_string(a.index);
  else
    s += " path";
  s += " from ";
  append_num(s, a.start);
  s += " s";
  if (a.end) {
    s += " to ";
    append_num(s, *a.end);
    s += " s";
  }
  return s;
}

std::string datasheet(const Campaign& c, const Dataset& dataset,
                      const std::vector<PointInfo>& points, double file_bytes, double text_bytes) {
  std::string md = "# Dataset: " + c.name + "\n\n";
  md +=
      "Generated by `tubeguard campaign FILE --samples` from the campaign in `campaign.json`. "
      "Every file here is a function of that document: running it again gives the same "
      "bytes.\n\n";
  if (const std::string d = c.document.value("description", std::string()); !d.empty())
    md += d + "\n\n";
  md += "## What it is\n\n";
  md += "- " + std::to_string(c.runs()) + " runs: " + std::to_string(c.points()) +
        " grid points times " + std::to_string(c.seeds.size()) + " noise seeds. Run `i` is grid " +
        "point `i / " + std::to_string(c.seeds.size()) + "` with seed number `i % " +
        std::to_string(c.seeds.size()) + "`; `tubeguard campaign campaign.json --print-run i` " +
        "prints its scenario, and `tubeguard run` of that gives the same samples.\n";
  md += "- Seeds: ";
  for (std::size_t i = 0; i < c.seeds.size(); ++i)
    md += (i ? ", " : "") + std::to_string(c.seeds[i]);
  md += ".\n";
  std::set<std::string> models;
  for (const PointInfo& p : points) models.insert(p.model);
  md += "- Plants: ";
  bool first = true;
  for (const std::string& m : models) md += (first ? "" : ", ") + code(m), first = false;
  md += ".\n";
  if (!c.grid.empty()) {
    md += "- Grid axes (the first varies slowest):\n";
    for (const CampaignAxis& a : c.grid) {
      md += "  - " + code(a.path) + ": ";
      for (std::size_t i = 0; i < a.values.size(); ++i)
        md += (i ? ", " : "") + code(a.values[i].dump());
      md += "\n";
    }
  }
  md +=
      "\n## Grid points\n\n| point | plant | steps | dt (s) | attacks (by index) |\n"
      "| --- | --- | --- | --- | --- |\n";
  for (std::size_t p = 0; p < points.size(); ++p) {
    const PointInfo& info = points[p];
    std::string attacks;
    for (std::size_t j = 0; j < info.scenario.run.attacks.size(); ++j)
      attacks += (j ? "; " : "") + std::to_string(j) + ": " +
                 attack_text(info.scenario.run.attacks[j], info.types[j]);
    std::string dt;
    append_num(dt, info.scenario.run.plant.dt);
    md += "| " + std::to_string(p) + " | " + code(info.model) + " | " +
          std::to_string(info.scenario.steps) + " | " + dt + " | " +
          (attacks.empty() ? "none" : in_cell(attacks)) + " |\n";
  }
  md += "\n## Files\n\n";
  md += "- `samples/NNNNNNNN" + std::string(samples_extension(dataset.form)) +
        "`: run NNNNNNNN's samples CSV, a row per step" +
        (dataset.form == SamplesForm::gzip ? ", gzip'd (`zcat`, Python's `gzip.open`)" : "") +
        ". " + std::to_string(c.runs()) + " files, " + bytes_text(file_bytes) + " in all (" +
        bytes_text(text_bytes) + " of CSV text).\n";
  md +=
      "- `labels.csv`: a row per run and attack (below); a run without attacks has one row "
      "with the attack's cells empty.\n";
  md +=
      "- `runs.csv`, `summary.csv`, `summary.json`: the campaign's detection statistics "
      "(api/CONTRACT.md, \"Campaigns\").\n\n";
  md +=
      "## The columns of the samples CSV\n\nLabels are ground truth: a detector must not "
      "read them; they say what was attacked and when.\n\n"
      "| columns | meaning | label |\n| --- | --- | --- |\n";
  std::vector<const PointInfo*> ptrs;
  for (const PointInfo& p : points) ptrs.push_back(&p);
  const Columns cols = columns_of(ptrs);
  for (const std::string& field : cols.fields) {
    const bool reading = field.rfind("reading:", 0) == 0;
    const ColumnDoc* d = reading ? doc_of(reading_column_docs(), field.substr(8))
                                 : doc_of(sample_column_docs(), field);
    std::string names;
    for (const std::string& n : cols.names.at(field))
      names += (names.empty() ? "" : ", ") + code(n);
    md += "| " + names + " | " + (d ? in_cell(d->meaning) : std::string()) + " | " +
          (d && d->label ? "yes" : "") + " |\n";
  }
  md +=
      "\nA plant with fewer states, outputs or inputs has fewer of the per-state, per-output and "
      "per-input columns (one input is `u`, several `u1`, `u2`, ...); each file's header names "
      "its own.\n\n";
  md +=
      "## How to read the labels\n\n"
      "- A step is attacked when `attacks` > 0. A value attack on sensor `i` makes `ya(i+1)` "
      "non-zero, one on actuator `i` the matching `ua` column (a profile may inject 0 at some "
      "active step, e.g. a sine's zero crossing: `attacks` is the label, `ya`/`ua` the "
      "magnitude).\n"
      "- Channel effects (`loss`, `gilbert_elliott`, `delay`, `dos`) inject no value: on the "
      "sensor path a lost step has `y_lost` = 1 (the controller holds the last measurement), a "
      "late one `y_age` > 0; on the actuator path `u_lost` and `u_age`.\n"
      "- `missed` is an external plant's step without a measurement (0 here).\n\n";
  md +=
      "`labels.csv` columns: `run`, `point`, `seed`, `attack` (its index in the scenario's "
      "`attacks`), `channel` (`sensor` or `actuator`), `index` (the component of a value "
      "attack; empty for a channel effect, which acts on the whole path), `profile` (its "
      "type), `start`, `end` (s, clipped to the run), `first_step`, `last_step` (the window's "
      "steps within the run, inclusive; empty when it starts after the run), `active_steps` "
      "(steps of the window in the samples), and for a channel effect `lost_steps` (on its "
      "path, in its window: `y_lost` or `u_lost` = 1) and `late_steps` (a packet arrived, sent "
      "earlier: age > 0 and not lost). Windows of several effects on one path overlap: a step's "
      "loss counts for each.\n\n";
  md += "## Reproducing\n\n```\ntubeguard campaign campaign.json --samples" +
        std::string(dataset.form == SamplesForm::gzip ? " --samples-gzip" : "") +
        " --out DIR\n```\n\nThe campaign's estimated size, which `--samples-limit` (default 4 GiB "
        "of CSV text) bounds before anything runs: " +
        bytes_text(dataset.estimate) + ".\n";
  return md;
}

}  // namespace

std::span<const ColumnDoc> sample_column_docs() { return kSampleDocs; }
std::span<const ColumnDoc> reading_column_docs() { return kReadingDocs; }

double samples_estimate(const Campaign& c) { return c.sample_values * kBytesPerValue; }

std::unique_ptr<Dataset> plan_dataset(const Campaign& c, const DatasetOptions& options) {
  auto d = std::make_unique<Dataset>();
  d->estimate = samples_estimate(c);
  d->limit = options.limit;
  if (d->estimate > d->limit)
    throw DatasetError("the samples would take about " + bytes_text(d->estimate) +
                       " of CSV text, more than the limit of " + bytes_text(d->limit) +
                       " (--samples-limit BYTES, or fewer runs or steps)");
  d->form = options.gzip || d->estimate > kGzipAbove ? SamplesForm::gzip : SamplesForm::csv;
  return d;
}

std::string_view samples_extension(SamplesForm form) {
  return form == SamplesForm::gzip ? ".csv.gz" : ".csv";
}

struct SamplesFile::Impl {
  fs::path path, tmp;
  const Dataset& dataset;
  std::vector<std::string> detectors;
  std::ofstream out;
  std::optional<Deflater> deflater;
  std::string row, packed;
  bool header = false, closed = false;

  void write(const std::string& text, bool finish) {
    const long long total = dataset.written += static_cast<long long>(text.size());
    if (static_cast<double>(total) > dataset.limit)
      throw DatasetError("the samples passed the limit of " + bytes_text(dataset.limit) +
                         " of CSV text at " + path.filename().string() + " (--samples-limit)");
    if (!deflater) {
      out.write(text.data(), static_cast<std::streamsize>(text.size()));
      return;
    }
    packed.clear();
    deflater->run(text, finish, packed);
    out.write(packed.data(), static_cast<std::streamsize>(packed.size()));
  }
};

SamplesFile::SamplesFile(fs::path path, const Dataset& dataset, std::vector<std::string> detectors)
    : impl_(new Impl{path,
                     path.string() + ".tmp",
                     dataset,
                     std::move(detectors),
                     {},
                     {},
                     {},
                     {},
                     false,
                     false}) {
  impl_->out.open(impl_->tmp, std::ios::binary | std::ios::trunc);
  if (!impl_->out) throw DatasetError("cannot write " + impl_->tmp.string());
  if (dataset.form == SamplesForm::gzip) impl_->deflater.emplace();
}

SamplesFile::~SamplesFile() {
  if (impl_->closed) return;
  impl_->out.close();
  std::error_code ec;
  fs::remove(impl_->tmp, ec);
}

void SamplesFile::add(const engine::Sample& s) {
  Impl& m = *impl_;
  m.row.clear();
  if (!m.header) {
    m.row = api::csv_header(
        {static_cast<int>(s.x.size()), static_cast<int>(s.y.size()), static_cast<int>(s.u.size())},
        m.detectors);
    m.header = true;
  }
  api::csv_row(s, m.row);
  m.write(m.row, false);
}

void SamplesFile::close() {
  Impl& m = *impl_;
  if (m.deflater) m.write({}, true);
  m.out.close();
  if (!m.out) throw DatasetError("cannot write " + m.tmp.string());
  std::error_code ec;
  fs::rename(m.tmp, m.path, ec);
  if (ec) throw DatasetError("cannot rename " + m.tmp.string() + ": " + ec.message());
  m.closed = true;
}

std::string gzip(std::string_view text) {
  Deflater d;
  std::string out;
  d.run(text, true, out);
  return out;
}

std::string read_samples(const fs::path& path) {
  const std::string bytes = read_bytes(path);
  if (path.extension() != ".gz") return bytes;
  z_stream z{};
  if (inflateInit2(&z, 15 + 16) != Z_OK) throw DatasetError("zlib: cannot start inflating");
  z.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(bytes.data()));
  z.avail_in = static_cast<uInt>(bytes.size());
  std::string text;
  unsigned char buf[1 << 15];
  int rc = Z_OK;
  while (rc != Z_STREAM_END) {
    z.next_out = buf;
    z.avail_out = sizeof buf;
    rc = inflate(&z, Z_NO_FLUSH);
    if (rc != Z_OK && rc != Z_STREAM_END) {
      inflateEnd(&z);
      throw DatasetError(path.string() + " is not a whole gzip file");
    }
    text.append(reinterpret_cast<const char*>(buf), sizeof buf - z.avail_out);
  }
  inflateEnd(&z);
  return text;
}

double samples_text_bytes(const fs::path& path) {
  std::error_code ec;
  const auto size = fs::file_size(path, ec);
  if (ec) return 0.0;
  if (path.extension() != ".gz") return static_cast<double>(size);
  if (size < 4) return 0.0;
  // gzip's trailer: the text's length modulo 2^32, little-endian.
  std::ifstream in(path, std::ios::binary);
  in.seekg(-4, std::ios::end);
  unsigned char b[4] = {};
  in.read(reinterpret_cast<char*>(b), 4);
  return static_cast<double>(static_cast<std::uint32_t>(b[0]) | (std::uint32_t{b[1]} << 8) |
                             (std::uint32_t{b[2]} << 16) | (std::uint32_t{b[3]} << 24));
}

void write_dataset_files(const CampaignDir& dir, const Campaign& c, const Dataset& dataset) {
  std::string labels =
      "run,point,seed,attack,channel,index,profile,start,end,first_step,last_step,"
      "active_steps,lost_steps,late_steps\n";
  std::vector<PointInfo> points;
  double file_bytes = 0.0, text_bytes = 0.0;
  for (long i = 0; i < c.runs(); ++i) {
    if (c.point_of(i) == static_cast<long>(points.size())) points.push_back(point_info(c, i));
    const fs::path p = dir.samples_path(i, dataset.form);
    const std::string text = read_samples(p);
    std::error_code ec;
    file_bytes += static_cast<double>(fs::file_size(p, ec));
    text_bytes += static_cast<double>(text.size());
    label_rows(labels, c, i, points.back(), step_flags(text, p));
  }
  dir.write_text("labels.csv", labels);
  dir.write_text("DATASET.md", datasheet(c, dataset, points, file_bytes, text_bytes));
}

}  // namespace tubeguard::campaign
