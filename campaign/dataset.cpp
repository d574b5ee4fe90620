#include "campaign/dataset.hpp"

#include <zlib.h>

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <optional>

#include "api/csv.hpp"
#include "campaign/cells.hpp"
#include "campaign/datasheet.hpp"
#include "campaign/folder.hpp"
#include "engine/attack.hpp"

namespace tubeguard::campaign {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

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

// An attack's steps within a run of `steps` steps, inclusive (none: it starts after the run).
struct Window {
  std::optional<long> first, last;
};

Window window_of(const engine::Attack& attack, long steps) {
  Window w;
  for (long k = 0; k < steps; ++k)
    if (attack.active(k)) {
      if (!w.first) w.first = k;
      w.last = k;
    }
  return w;
}

// The window's steps in the samples, and the lost and late ones on the attack's path.
struct WindowCounts {
  long active = 0, lost = 0, late = 0;
};

WindowCounts count_window(const Window& w, bool sensor, const std::vector<StepFlags>& steps) {
  WindowCounts n;
  if (!w.first) return n;
  const long end = std::min(*w.last + 1, static_cast<long>(steps.size()));
  for (long k = *w.first; k < end; ++k) {
    const StepFlags& f = steps[static_cast<std::size_t>(k)];
    ++n.active;
    n.lost += (sensor ? f.y_lost : f.u_lost) ? 1 : 0;
    n.late += (sensor ? f.y_late : f.u_late) ? 1 : 0;
  }
  return n;
}

void optional_cell(std::string& out, const std::optional<long>& v) {
  out += ',';
  if (v) out += std::to_string(*v);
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
    const bool effect = engine::channel_effect(a.profile);
    const bool sensor = a.channel == engine::Channel::sensor;
    const Window w = window_of(engine::Attack(a, dt), info.scenario.steps);
    const WindowCounts n = count_window(w, sensor, steps);
    out += lead;
    cell(out, static_cast<long>(j));
    out += sensor ? ",sensor" : ",actuator";
    out += effect ? std::string(",") : "," + std::to_string(a.index);
    out += "," + info.types[j];
    cell(out, std::min(a.start, duration));
    cell(out, std::min(a.end.value_or(duration), duration));
    optional_cell(out, w.first);
    optional_cell(out, w.last);
    cell(out, n.active);
    out += effect ? "," + std::to_string(n.lost) + "," + std::to_string(n.late) : ",,";
    out += '\n';
  }
}
}  // namespace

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

SamplesFile::SamplesFile(const fs::path& path, const Dataset& dataset,
                         std::vector<std::string> detectors)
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
  std::string bytes = read_bytes(path);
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