#include "app/progress.hpp"

#include <algorithm>
#include <cstdio>

#include "campaign/clock.hpp"

namespace tubeguard::app {

Progress::Progress(bool enabled, ProgressStyle style)
    : enabled_(enabled), style_(style), start_(campaign::now_s()) {}

void Progress::update(long done, long total) {
  if (!enabled_) return;
  const std::lock_guard lock(m_);
  const double t = campaign::now_s(), elapsed = t - start_;
  if (elapsed < style_.delay_s || (t - last_ < style_.interval_s && done != total)) return;
  last_ = t;
  const int width = std::min(style_.width, 40);
  const int filled = static_cast<int>(width * done / std::max(total, 1L));
  std::fprintf(stderr, "\r[%.*s%*s] %ld/%ld %s, ", filled,
               "########################################", width - filled, "", done, total,
               style_.unit);
  if (style_.time_left) {
    const double left = done > 0 ? elapsed * static_cast<double>(total - done) / done : 0.0;
    std::fprintf(stderr, "%ldm%02lds left ", static_cast<long>(left) / 60,
                 static_cast<long>(left) % 60);
  } else {
    std::fprintf(stderr, "%.0f %s/s", done / elapsed, style_.unit);
  }
  if (done == total) std::fputc('\n', stderr);
  std::fflush(stderr);
}

}  // namespace tubeguard::app
