// The progress bar of `tubeguard run` and `tubeguard campaign` on stderr, when a person is
// watching: `[####    ] done/total UNIT` and either the rate or the time left.
#pragma once

#include <mutex>

namespace tubeguard::app {

struct ProgressStyle {
  int width;          // of the bar, at most 40
  const char* unit;   // "steps", "runs"
  double delay_s;     // shown only once the work has taken this long
  double interval_s;  // between two redraws (the last is always drawn)
  bool time_left;     // "XmYYs left" rather than "N UNIT/s"
};

// update() may be called from any thread.
class Progress {
 public:
  Progress(bool enabled, ProgressStyle style);
  void update(long done, long total);

 private:
  bool enabled_;
  ProgressStyle style_;
  double start_, last_ = 0.0;
  std::mutex m_;
};

}  // namespace tubeguard::app
