// The statistics of a campaign's summary, computed the same way on every machine.
#pragma once

#include <utility>
#include <vector>

namespace tubeguard::campaign {

// The exact two-sided 95% interval of a Poisson mean from n events (Garwood): {lo, hi}.
std::pair<double, double> poisson_interval(long n);

}  // namespace tubeguard::campaign
