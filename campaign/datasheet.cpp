#include "campaign/datasheet.hpp"

#include <cstdio>
#include <map>
#include <set>

#include "api/csv.hpp"
#include "campaign/cells.hpp"
#include "engine/model.hpp"

namespace tubeguard::campaign {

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
    {"solver_status", "the status of the step's solve, by Ipopt's names"},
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

template <class T, class F>
std::string joined(const std::vector<T>& v, const F& text) {
  std::string s;
  for (const T& x : v) s += (s.empty() ? "" : ", ") + text(x);
  return s;
}

std::string overview(const Campaign& c, const std::vector<PointInfo>& points) {
  const std::string n = std::to_string(c.seeds.size());
  std::string md = "## What it is\n\n- " + std::to_string(c.runs()) +
                   " runs: " + std::to_string(c.points()) + " grid points times " + n +
                   " noise seeds. Run `i` is grid point `i / " + n + "` with seed number `i % " +
                   n +
                   "`; `tubeguard campaign campaign.json --print-run i` prints its scenario, and "
                   "`tubeguard run` of that gives the same samples.\n";
  md += "- Seeds: " + joined(c.seeds, [](std::uint64_t s) { return std::to_string(s); }) + ".\n";
  std::set<std::string> models;
  for (const PointInfo& p : points) models.insert(p.model);
  md += "- Plants: " +
        joined(std::vector<std::string>(models.begin(), models.end()),
               [](const std::string& m) { return code(m); }) +
        ".\n";
  if (c.grid.empty()) return md;
  md += "- Grid axes (the first varies slowest):\n";
  for (const CampaignAxis& a : c.grid)
    md += "  - " + code(a.path) + ": " +
          joined(a.values, [](const json& v) { return code(v.dump()); }) + "\n";
  return md;
}

std::string points_table(const std::vector<PointInfo>& points) {
  std::string md =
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
  return md;
}

std::string files_section(const Campaign& c, const Dataset& dataset, double file_bytes,
                          double text_bytes) {
  return "\n## Files\n\n- `samples/NNNNNNNN" + std::string(samples_extension(dataset.form)) +
         "`: run NNNNNNNN's samples CSV, a row per step" +
         (dataset.form == SamplesForm::gzip ? ", gzip'd (`zcat`, Python's `gzip.open`)" : "") +
         ". " + std::to_string(c.runs()) + " files, " + bytes_text(file_bytes) + " in all (" +
         bytes_text(text_bytes) +
         " of CSV text).\n"
         "- `labels.csv`: a row per run and attack (below); a run without attacks has one row "
         "with the attack's cells empty.\n"
         "- `runs.csv`, `summary.csv`, `summary.json`: the campaign's detection statistics "
         "(api/CONTRACT.md, \"Campaigns\").\n\n";
}

std::string columns_section(const std::vector<PointInfo>& points) {
  std::string md =
      "## The columns of the samples CSV\n\nLabels are ground truth: a detector must not "
      "read them; they say what was attacked and when.\n\n"
      "| columns | meaning | label |\n| --- | --- | --- |\n";
  std::vector<const PointInfo*> ptrs;
  ptrs.reserve(points.size());
  for (const PointInfo& p : points) ptrs.push_back(&p);
  const Columns cols = columns_of(ptrs);
  for (const std::string& field : cols.fields) {
    const bool reading = field.rfind("reading:", 0) == 0;
    const ColumnDoc* d = reading ? doc_of(reading_column_docs(), field.substr(8))
                                 : doc_of(sample_column_docs(), field);
    md += "| " + joined(cols.names.at(field), [](const std::string& n) { return code(n); }) +
          " | " + (d ? in_cell(d->meaning) : std::string()) + " | " + (d && d->label ? "yes" : "") +
          " |\n";
  }
  return md +
         "\nA plant with fewer states, outputs or inputs has fewer of the per-state, per-output "
         "and per-input columns (one input is `u`, several `u1`, `u2`, ...); each file's header "
         "names its own.\n\n";
}

constexpr std::string_view kReadingTheLabels =
    "## How to read the labels\n\n"
    "- A step is attacked when `attacks` > 0. A value attack on sensor `i` makes `ya(i+1)` "
    "non-zero, one on actuator `i` the matching `ua` column (a profile may inject 0 at some "
    "active step, e.g. a sine's zero crossing: `attacks` is the label, `ya`/`ua` the "
    "magnitude).\n"
    "- Channel effects (`loss`, `gilbert_elliott`, `delay`, `dos`) inject no value: on the "
    "sensor path a lost step has `y_lost` = 1 (the controller holds the last measurement), a "
    "late one `y_age` > 0; on the actuator path `u_lost` and `u_age`.\n"
    "- `missed` is an external plant's step without a measurement (0 here).\n\n"
    "`labels.csv` columns: `run`, `point`, `seed`, `attack` (its index in the scenario's "
    "`attacks`), `channel` (`sensor` or `actuator`), `index` (the component of a value "
    "attack; empty for a channel effect, which acts on the whole path), `profile` (its "
    "type), `start`, `end` (s, clipped to the run), `first_step`, `last_step` (the window's "
    "steps within the run, inclusive; empty when it starts after the run), `active_steps` "
    "(steps of the window in the samples), and for a channel effect `lost_steps` (on its "
    "path, in its window: `y_lost` or `u_lost` = 1) and `late_steps` (a packet arrived, sent "
    "earlier: age > 0 and not lost). Windows of several effects on one path overlap: a step's "
    "loss counts for each.\n\n";

}  // namespace

std::span<const ColumnDoc> sample_column_docs() { return kSampleDocs; }
std::span<const ColumnDoc> reading_column_docs() { return kReadingDocs; }

std::string bytes_text(double n) {
  char buf[64];
  if (n >= 1024.0 * 1024.0)
    std::snprintf(buf, sizeof buf, "%.0f bytes (%.1f MiB)", n, n / (1024.0 * 1024.0));
  else
    std::snprintf(buf, sizeof buf, "%.0f bytes", n);
  return buf;
}

std::string datasheet(const Campaign& c, const Dataset& dataset,
                      const std::vector<PointInfo>& points, double file_bytes, double text_bytes) {
  std::string md = "# Dataset: " + c.name +
                   "\n\nGenerated by `tubeguard campaign FILE --samples` from the campaign in "
                   "`campaign.json`. Every file here is a function of that document: running it "
                   "again gives the same bytes.\n\n";
  if (const std::string d = c.document.value("description", std::string()); !d.empty())
    md += d + "\n\n";
  md += overview(c, points) + points_table(points) +
        files_section(c, dataset, file_bytes, text_bytes) + columns_section(points);
  md += kReadingTheLabels;
  md += "## Reproducing\n\n```\ntubeguard campaign campaign.json --samples" +
        std::string(dataset.form == SamplesForm::gzip ? " --samples-gzip" : "") +
        " --out DIR\n```\n\nThe campaign's estimated size, which `--samples-limit` (default 4 "
        "GiB of CSV text) bounds before anything runs: " +
        bytes_text(dataset.estimate) + ".\n";
  return md;
}

}  // namespace tubeguard::campaign
