#include "api/trace.hpp"

#include <charconv>
#include <cmath>
#include <map>

namespace tubeguard::api {
namespace {

void push(std::vector<Trace::Column>& cols, const engine::Vec& v) {
  cols.resize(v.size());
  for (int i = 0; i < v.size(); ++i) cols[i].push_back(v[i]);
}

}  // namespace

void Trace::add(const engine::Sample& s) {
  nx = static_cast<int>(s.x.size());
  nu = static_cast<int>(s.u.size());
  t.push_back(s.t);
  residual.push_back(s.residual);
  cusum.push_back(s.cusum);
  alarm.push_back(s.alarm ? 1.0 : 0.0);
  slack.push_back(s.slack);
  push(x, s.x);
  push(y, s.y);
  push(ref, s.ref);
  push(ya, s.sensor_attack);
  push(u, s.u);
  push(u_applied, s.u_applied);
  push(ua, s.actuator_attack);
  attacks.push_back(s.attacks_active);
  tube.push_back(s.tube_enabled ? 1.0 : 0.0);
  radius.push_back(s.radius);
  delta.push_back(s.delta);
  threshold.push_back(s.threshold);
  push(setpoint, s.setpoint);
}

Trace parse_samples_csv(std::string_view text) {
  std::size_t pos = 0;
  long line = 0;
  auto next_line = [&](std::string_view& out) {
    if (pos >= text.size()) return false;
    std::size_t end = text.find('\n', pos);
    if (end == std::string_view::npos) end = text.size();
    out = text.substr(pos, end - pos);
    if (!out.empty() && out.back() == '\r') out.remove_suffix(1);
    pos = end + 1;
    ++line;
    return true;
  };
  std::string_view header;
  if (!next_line(header) || header.empty()) throw CsvError("line 1: no header row");

  std::vector<std::string> names;
  for (std::size_t b = 0;;) {
    const std::size_t e = header.find(',', b);
    names.emplace_back(
        header.substr(b, e == std::string_view::npos ? std::string_view::npos : e - b));
    if (e == std::string_view::npos) break;
    b = e + 1;
  }
  std::map<std::string, std::size_t> index;
  for (std::size_t i = 0; i < names.size(); ++i) index.emplace(names[i], i);
  if (!index.count("t")) throw CsvError("line 1: no column 't'");

  Trace tr;
  // Column targets: (column index, destination); status columns hold names, not numbers.
  std::vector<std::pair<std::size_t, Trace::Column*>> targets;
  auto bind = [&](const std::string& name, Trace::Column& col) {
    if (auto it = index.find(name); it != index.end()) targets.emplace_back(it->second, &col);
  };
  auto family = [&](const std::string& stem, int n, std::vector<Trace::Column>& cols,
                    bool suffix_single) {
    cols.assign(n, {});
    for (int i = 0; i < n; ++i)
      bind(n > 1 || suffix_single ? stem + std::to_string(i + 1) : stem, cols[i]);
  };
  auto count = [&](const std::string& stem, bool suffix_single) {
    if (!suffix_single && index.count(stem)) return 1;
    int n = 0;
    while (n < 8 && index.count(stem + std::to_string(n + 1))) ++n;
    return n;
  };
  tr.nx = count("x", true);
  tr.nu = count("u", false);
  bind("t", tr.t);
  bind("residual", tr.residual);
  bind("cusum", tr.cusum);
  bind("alarm", tr.alarm);
  bind("slack", tr.slack);
  bind("attacks", tr.attacks);
  bind("tube", tr.tube);
  bind("radius", tr.radius);
  bind("delta", tr.delta);
  bind("threshold", tr.threshold);
  family("x", tr.nx, tr.x, true);
  family("y", tr.nx, tr.y, true);
  family("ref", tr.nx, tr.ref, true);
  family("ya", tr.nx, tr.ya, true);
  family("setpoint", tr.nx, tr.setpoint, true);
  family("u", tr.nu, tr.u, false);
  family("u_applied", tr.nu, tr.u_applied, false);
  family("ua", tr.nu, tr.ua, false);

  std::vector<Trace::Column*> by_index(names.size(), nullptr);
  for (const auto& [i, col] : targets) by_index[i] = col;
  std::string_view row;
  while (next_line(row)) {
    if (row.empty()) continue;
    std::size_t field = 0, b = 0;
    for (;; ++field) {
      const std::size_t e = row.find(',', b);
      const std::string_view cell =
          row.substr(b, e == std::string_view::npos ? std::string_view::npos : e - b);
      if (field >= names.size())
        throw CsvError("line " + std::to_string(line) + ": more fields than the header's " +
                       std::to_string(names.size()));
      if (Trace::Column* col = by_index[field]) {
        double v = 0;
        const auto r = std::from_chars(cell.data(), cell.data() + cell.size(), v);
        if (cell.empty() || r.ec != std::errc() || r.ptr != cell.data() + cell.size()) {
          if (cell == "nan" || cell == "NaN") {
            v = std::nan("");
          } else {
            throw CsvError("line " + std::to_string(line) + ": column '" + names[field] +
                           "': not a number: '" + std::string(cell.substr(0, 40)) + "'");
          }
        }
        col->push_back(v);
      }
      if (e == std::string_view::npos) break;
      b = e + 1;
    }
    if (field + 1 != names.size())
      throw CsvError("line " + std::to_string(line) + ": " + std::to_string(field + 1) +
                     " fields, the header has " + std::to_string(names.size()));
    const std::size_t n = tr.t.size();
    if (!std::isfinite(tr.t[n - 1]))
      throw CsvError("line " + std::to_string(line) + ": column 't': must be a finite time");
    if (n >= 2 && !(tr.t[n - 1] > tr.t[n - 2]))
      throw CsvError("line " + std::to_string(line) + ": t must increase");
  }
  return tr;
}

}  // namespace tubeguard::api
