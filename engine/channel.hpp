// The network between plant and controller: a path (the sensor's or the actuator's) carries one
// packet a step, every component of its channel at once, which the channel effects of the run's
// attacks (engine/config.hpp: Loss, GilbertElliott, Delay, Dos) lose or delay.
//
// What the loop makes of it (engine/session.cpp): the receiving end takes, at each step, the
// newest packet arrived by then if it is newer than the one it holds, and drops the older ones.
// The controller predicts a missing measurement with its model and propagates a late one with
// its commanded inputs; the primary detector judges each measurement once, when it arrives,
// against the reference of the step it was taken at; an actuator without a new command holds the
// one it applies.
#pragma once

#include <array>
#include <vector>

#include "engine/checkpoint.hpp"
#include "engine/types.hpp"

namespace tubeguard::engine {

// What the channel effects active at one step do to that step's packet.
struct ChannelDraw {
  bool lost = false;
  int delay = 0;  // steps, at most kMaxChannelDelay
};

class ChannelPath {
 public:
  explicit ChannelPath(int width) : width_(width) {}

  // Sends step k's packet, unless lost, to arrive at k + delay.
  void send(long k, const double* values, const ChannelDraw& draw);
  // Takes what has arrived by step k: whether a packet newer than the one held arrived (it is
  // then the one held).
  bool deliver(long k);
  // The step the held packet was sent at; -1 before any arrived.
  long held_step() const { return held_step_; }
  const double* held() const { return held_.data(); }
  // Steps since the held packet was sent at step k (k + 1 before any arrived).
  int age(long k) const { return static_cast<int>(held_step_ < 0 ? k + 1 : k - held_step_); }

  void save(ByteWriter& w) const;
  void restore(ByteReader& r, long k);

 private:
  struct Packet {
    long sent, arrives;
    std::array<double, kMaxDim> values;
  };
  int width_;
  std::vector<Packet> in_flight_;  // at most kMaxChannelDelay + 1: one sent a step
  long held_step_ = -1;
  std::array<double, kMaxDim> held_{};
};

}  // namespace tubeguard::engine
