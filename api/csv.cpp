#include "api/csv.hpp"

#include <charconv>

#include "engine/controller.hpp"

namespace tubeguard::api {
namespace {

void append(std::string& out, double v) {
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  out.append(buf, r.ptr);
}

void append(std::string& out, long v) {
  char buf[24];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  out.append(buf, r.ptr);
}

// One cell of a value of the given kind.
void append(std::string& out, engine::Kind kind, double v) {
  switch (kind) {
    case engine::Kind::real:
      // t is already on the nanosecond grid (engine::step_time): its shortest form is 59.3.
      append(out, v);
      break;
    case engine::Kind::integer:
      append(out, static_cast<long>(v));
      break;
    case engine::Kind::flag:
      out += v != 0.0 ? '1' : '0';
      break;
    case engine::Kind::status:
      out += engine::Nmpc::status_name(static_cast<int>(v));
      break;
  }
}

}  // namespace

std::vector<std::string> detector_names(const engine::RunConfig& run) {
  std::vector<std::string> names;
  names.reserve(run.detectors.size());
  for (const auto& d : run.detectors) names.push_back(d.name);
  return names;
}

std::string csv_header(const engine::Dims& dims, const std::vector<std::string>& detectors) {
  std::string h;
  for (const engine::SampleField& f : engine::sample_fields) {
    if (!f.in_csv()) continue;
    const int n = f.width(dims);
    for (int i = 0; i < n; ++i) {
      if (!h.empty()) h += ',';
      h += f.column(i, n);
    }
  }
  for (const std::string& d : detectors)
    for (const engine::ReadingField& f : engine::reading_fields)
      h.append(",").append(d).append(f.suffix);
  h += '\n';
  return h;
}

void csv_row(const engine::Sample& s, std::string& out) {
  bool first = true;
  for (const engine::SampleField& f : engine::sample_fields) {
    if (!f.in_csv()) continue;
    for (int i = 0, n = f.size(s); i < n; ++i) {
      if (!first) out += ',';
      first = false;
      append(out, f.kind(), f.get(s, i));
    }
  }
  for (const engine::DetectorReading& d : s.detectors)
    for (const engine::ReadingField& f : engine::reading_fields) {
      out += ',';
      append(out, f.kind(), f.get(d));
    }
  out += '\n';
}

}  // namespace tubeguard::api
