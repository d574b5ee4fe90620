// Non-parametric CUSUM on the residual: S <- max(0, S + r - delta), alarm when S > threshold,
// then S restarts at 0 (the run goes on).
#pragma once

#include "engine/config.hpp"

namespace tubeguard::engine {

class Cusum {
 public:
  struct Update {
    double statistic;  // S_{k+1}, before any reset
    bool alarm;
  };

  explicit Cusum(DetectorConfig config) : config_(config) {}

  Update update(double residual);

  double statistic() const { return s_; }
  DetectorConfig& config() { return config_; }
  const DetectorConfig& config() const { return config_; }

 private:
  DetectorConfig config_;
  double s_ = 0.0;
};

}  // namespace tubeguard::engine
