// The statistics of a campaign's summary, computed the same way on every machine.
#pragma once

#include <utility>
#include <vector>

namespace tubeguard::campaign {

// The exact two-sided 95% interval of a Poisson mean from n events (Garwood): {lo, hi}.
std::pair<double, double> poisson_interval(long n);

// The q-quantile of ascending values, interpolated linearly between the nearest two.
double percentile_of(const std::vector<double>& sorted, double q);

}  // namespace tubeguard::campaign
