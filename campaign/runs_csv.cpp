#include "campaign/runs_csv.hpp"

#include "campaign/cells.hpp"

namespace tubeguard::campaign {

using nlohmann::json;

namespace {

// Each cell with the comma before it.
void cells(std::string& out, const RecordField&, const Campaign&, long v) {
  out += ',' + std::to_string(v);
}
void cells(std::string& out, const RecordField&, const Campaign&, std::uint64_t v) {
  out += ',' + std::to_string(v);
}
void cells(std::string& out, const RecordField& f, const Campaign&, double v) {
  out += ',';
  append_num(out, f.csv == RunsColumns::hours ? v / 3600.0 : v);
}
void cells(std::string& out, const RecordField&, const Campaign&, bool v) {
  out += v ? ",1" : ",0";
}
void cells(std::string& out, const RecordField&, const Campaign&, const std::optional<double>& v) {
  out += ',';
  append_opt(out, v);
}
void cells(std::string& out, const RecordField&, const Campaign&,
           const std::optional<std::string>& v) {
  out += v ? ",1" : ",0";
}
void cells(std::string& out, const RecordField&, const Campaign& c, const std::vector<double>& v) {
  for (int i = 0; i < c.nx; ++i) {
    out += ',';
    if (static_cast<std::size_t>(i) < v.size()) append_num(out, v[static_cast<std::size_t>(i)]);
  }
}
void cells(std::string& out, const RecordField&, const Campaign&,
           const std::vector<Detection>& ds) {
  for (const Detection& d : ds)
    for (const DetectionField& f : detection_fields)
      std::visit(
          [&](auto m) {
            if constexpr (std::is_same_v<decltype(d.*m), const long&>) {
              out += ',' + std::to_string(d.*m);
            } else {
              out += ',';
              append_opt(out, d.*m);
            }
          },
          f.member);
}

}  // namespace

std::string runs_csv_header(const Campaign& c) {
  std::string h;
  for (const RecordField& f : record_fields) {
    const std::string name(f.csv_name());
    switch (f.csv) {
      case RunsColumns::none:
        continue;
      case RunsColumns::per_setting:
        for (const DetectorSetting& s : c.settings)
          for (const DetectionField& d : detection_fields)
            h += "," + s.label + "_" + std::string(d.name);
        break;
      case RunsColumns::per_state:
        for (int i = 0; i < c.nx; ++i) h += "," + name + std::to_string(i + 1);
        break;
      default:
        h += "," + name;
    }
    if (&f == &record_fields[0])
      for (const CampaignAxis& a : c.grid) h += "," + a.path;
  }
  return h.substr(1) + "\n";
}

std::string runs_csv_row(const Campaign& c, const RunRecord& r) {
  std::string out;
  for (const RecordField& f : record_fields) {
    if (f.csv == RunsColumns::none) continue;
    std::visit([&](auto m) { cells(out, f, c, r.*m); }, f.member);
    if (&f == &record_fields[0])
      for (const json& v : c.point_values(c.point_of(r.index))) {
        out += ',';
        append_value(out, v);
      }
  }
  return out.substr(1) + "\n";
}

}  // namespace tubeguard::campaign
