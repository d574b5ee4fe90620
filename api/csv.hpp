// The samples CSV of the contract: t,x1,x2,y1,y2,u,u_applied,ref1,ref2,residual,cusum,alarm,
// slack, then tubeguard's own columns: injected signals, solver status and iterations, the number
// of active attacks, the parameters in force (tube, radius, delta, threshold, setpoint) and
// response (where the solve started); the columns are the CSV fields of engine::sample_fields,
// in its order, x per state, y, ref, ya and setpoint per output, u, u_applied and ua per input.
// After them, a column per value of engine::reading_fields for each watching detector, in the
// order of the scenario's detectors: NAME_stat (its statistic), NAME_level (statistic /
// threshold) and NAME_alarm. Numbers are written in the shortest form that reads back to the
// same double, so the file is exact and the same run always gives the same bytes.
#pragma once

#include <string>
#include <vector>

#include "engine/config.hpp"
#include "engine/sample.hpp"

namespace tubeguard::api {

std::string csv_header(const engine::Dims& dims, const std::vector<std::string>& detectors = {});
// The names of a run's watching detectors, in order (what csv_header takes).
std::vector<std::string> detector_names(const engine::RunConfig& run);
// Appends one row (with its newline) to `out`.
void csv_row(const engine::Sample& s, std::string& out);

}  // namespace tubeguard::api
