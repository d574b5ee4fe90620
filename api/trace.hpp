// A run's samples as columns: what plots and reports read, filled sample by sample from a run
// or a live session, or parsed back from a samples CSV (api/csv.hpp).
#pragma once

#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "engine/session.hpp"

namespace tubeguard::api {

// A samples CSV that cannot be read; the message names the line and the column.
class CsvError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct Trace {
  using Column = std::vector<double>;
  int nx = 0, nu = 0;
  Column t, residual, cusum, alarm, slack;
  std::vector<Column> x, y, ref, ya, u, u_applied, ua;
  // Absent (empty) in CSV files written before these columns existed.
  Column attacks, tube, radius, delta, threshold;
  std::vector<Column> setpoint;

  std::size_t size() const { return t.size(); }
  void add(const engine::Sample& s);
};

// Reads the header and rows of a samples CSV. Columns are found by name, so extra or
// reordered columns are fine; t is required, and the x/y/u families decide nx and nu.
Trace parse_samples_csv(std::string_view text);

}  // namespace tubeguard::api
