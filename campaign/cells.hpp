// The cells of a campaign's CSV files (runs.csv, summary.csv): numbers in their shortest form
// that reads back exactly, a missing value as an empty cell.
#pragma once

#include <nlohmann/json.hpp>
#include <optional>
#include <string>

namespace tubeguard::campaign {

void append_num(std::string& out, double v);
void append_opt(std::string& out, const std::optional<double>& v);
// A grid value: its compact JSON, quoted when it holds a comma or a quote.
void append_value(std::string& out, const nlohmann::json& v);

}  // namespace tubeguard::campaign
