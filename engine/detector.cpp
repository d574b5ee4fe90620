#include "engine/detector.hpp"

#include <algorithm>

namespace tubeguard::engine {

Cusum::Update Cusum::update(double residual) {
  const double next = std::max(0.0, s_ + residual - config_.delta);
  const bool alarm = next > config_.threshold;
  s_ = alarm ? 0.0 : next;
  return {next, alarm};
}

}  // namespace tubeguard::engine
