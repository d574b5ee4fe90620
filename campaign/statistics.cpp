#include "campaign/statistics.hpp"

#include <algorithm>
#include <cmath>

namespace tubeguard::campaign {

namespace {

// The regularized lower incomplete gamma function P(a, x), a > 0 (series below a + 1, Lentz's
// continued fraction for Q above).
double gamma_p(double a, double x) {
  if (x <= 0.0) return 0.0;
  const double lg = std::lgamma(a);
  if (x < a + 1.0) {
    double term = 1.0 / a, sum = term;
    for (int n = 1; n < 10000; ++n) {
      term *= x / (a + n);
      sum += term;
      if (std::abs(term) < std::abs(sum) * 1e-16) break;
    }
    return sum * std::exp(-x + a * std::log(x) - lg);
  }
  constexpr double tiny = 1e-300;
  double b = x + 1.0 - a, cc = 1.0 / tiny, d = 1.0 / b, h = d;
  for (int i = 1; i < 10000; ++i) {
    const double an = -i * (i - a);
    b += 2.0;
    d = an * d + b;
    if (std::abs(d) < tiny) d = tiny;
    cc = b + an / cc;
    if (std::abs(cc) < tiny) cc = tiny;
    d = 1.0 / d;
    const double del = d * cc;
    h *= del;
    if (std::abs(del - 1.0) < 1e-16) break;
  }
  return 1.0 - std::exp(-x + a * std::log(x) - lg) * h;
}

// x with P(a, x) = p, by bisection (monotone, and the same steps on every machine).
double gamma_quantile(double a, double p) {
  double lo = 0.0, hi = std::max(1.0, 2.0 * a + 40.0);
  while (gamma_p(a, hi) < p) hi *= 2.0;
  for (int i = 0; i < 200 && hi - lo > 1e-15 * hi; ++i) {
    const double mid = 0.5 * (lo + hi);
    (gamma_p(a, mid) < p ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

}  // namespace

std::pair<double, double> poisson_interval(long n) {
  const double lo = n == 0 ? 0.0 : gamma_quantile(static_cast<double>(n), 0.025);
  return {lo, gamma_quantile(static_cast<double>(n) + 1.0, 0.975)};
}

}  // namespace tubeguard::campaign
