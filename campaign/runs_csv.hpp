// runs.csv: a row per run in index order, its columns those of campaign/record.hpp's table (the
// grid point's values after the index).
#pragma once

#include <string>

#include "campaign/campaign.hpp"
#include "campaign/record.hpp"

namespace tubeguard::campaign {

std::string runs_csv_header(const Campaign& c);
std::string runs_csv_row(const Campaign& c, const RunRecord& r);

}  // namespace tubeguard::campaign
