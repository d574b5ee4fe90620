// The monotonic clock of everything above the api that times itself: the runner's solve times,
// the service's deadlines and metrics, the CLI's progress and the benches. The api and the
// engine read no clock (a run's time comes in through api::RunHooks::clock), so this is the
// lowest layer that may hold it; render keeps its own copy because it may include only render/.
#pragma once

#include <chrono>

namespace tubeguard::campaign {

inline double now_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

inline double now_ms() {
  return std::chrono::duration<double, std::milli>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

}  // namespace tubeguard::campaign
