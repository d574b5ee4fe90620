// The datasheet of a dataset (DATASET.md) and what the dataset's files share with it; inside
// campaign/ only.
#pragma once

#include <string>
#include <vector>

#include "api/scenario.hpp"
#include "campaign/campaign.hpp"
#include "campaign/dataset.hpp"

namespace tubeguard::campaign {

// A grid point's scenario and the profile types its document names.
struct PointInfo {
  api::Scenario scenario;
  std::vector<std::string> types;
  std::string model;
};

// "214901 bytes", "6231252 bytes (5.9 MiB)".
std::string bytes_text(double n);

// DATASET.md: the campaign, its points (in order), the files' sizes (on disk, of CSV text).
std::string datasheet(const Campaign& c, const Dataset& dataset,
                      const std::vector<PointInfo>& points, double file_bytes, double text_bytes);

}  // namespace tubeguard::campaign
