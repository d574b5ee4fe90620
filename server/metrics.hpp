// The service's counters: steps, alarms, missed steps, the solve-time histogram and the requests
// by route and status, written out as GET /metrics' Prometheus text. Steppers and every thread
// that answers a request add to them; only the gauges the caller reads (sessions by state, per
// stepper, streams, WebSockets) are given to text().
#pragma once

#include <atomic>
#include <iterator>
#include <map>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

namespace tubeguard::server {

// Upper bounds of the solve-time histogram, in seconds.
inline constexpr double kSolveBuckets[] = {0.0005, 0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.5};

class Metrics {
 public:
  void step() { ++steps_; }
  void alarm() { ++alarms_; }
  void missed() { ++missed_; }
  void external_missed() { ++external_missed_; }
  void measurement() { ++measurements_; }
  void solve(double seconds);
  // `route` is a pattern from the route table (or "unknown", "unauthorized"): a bounded set.
  void request(const std::string& route, int status);
  long requests(const std::string& route, int status);

  // The gauges of one moment, read by the caller under its own locks.
  struct Gauges {
    std::map<std::string, long> by_state;  // sessions by state name
    std::vector<long> pinned;              // unfinished sessions per stepper
    std::size_t streams = 0;
    std::size_t websockets = 0;
    std::size_t model_memory = 0, max_model_memory = 0;  // bytes held, and the bound
  };
  std::string text(const Gauges& g);

 private:
  std::atomic<long> steps_{0}, alarms_{0}, missed_{0};
  std::atomic<long> measurements_{0}, external_missed_{0};
  std::mutex m_;
  long solve_count_ = 0;
  double solve_sum_ = 0.0;
  long buckets_[std::size(kSolveBuckets)] = {};
  std::map<std::pair<std::string, int>, long> requests_;
};

}  // namespace tubeguard::server
