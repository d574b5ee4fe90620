#include "engine/channel.hpp"

#include <algorithm>
#include <string>

#include "engine/config.hpp"

namespace tubeguard::engine {

void ChannelPath::send(long k, const double* values, const ChannelDraw& draw) {
  if (draw.lost) return;
  Packet p{k, k + std::min(draw.delay, kMaxChannelDelay), {}};
  std::copy_n(values, width_, p.values.begin());
  in_flight_.push_back(p);
}

bool ChannelPath::deliver(long k) {
  const Packet* newest = nullptr;
  for (const Packet& p : in_flight_)
    if (p.arrives <= k && p.sent > held_step_ && (!newest || p.sent > newest->sent)) newest = &p;
  const bool arrived = newest != nullptr;
  if (newest) {
    held_step_ = newest->sent;
    held_ = newest->values;
  }
  // What arrived is taken or too old to matter; so is anything in flight older than the held.
  std::erase_if(in_flight_,
                [&](const Packet& p) { return p.arrives <= k || p.sent <= held_step_; });
  return arrived;
}

void ChannelPath::save(ByteWriter& w) const {
  w.i64(held_step_);
  w.doubles(std::span<const double>(held_.data(), static_cast<std::size_t>(width_)));
  w.u64(in_flight_.size());
  for (const Packet& p : in_flight_) {
    w.i64(p.sent);
    w.i64(p.arrives);
    w.doubles(std::span<const double>(p.values.data(), static_cast<std::size_t>(width_)));
  }
}

void ChannelPath::restore(ByteReader& r, long k) {
  held_step_ = r.bounded(-1, k - 1, "a channel's held packet");
  held_ = {};
  r.doubles_into(held_.data(), static_cast<std::size_t>(width_));
  const std::size_t n = r.length(kMaxChannelDelay + 1, 24);
  in_flight_.assign(n, Packet{});
  for (Packet& p : in_flight_) {
    p.sent = r.bounded(0, k - 1, "a packet's step");
    p.arrives = r.bounded(k, p.sent + kMaxChannelDelay, "a packet's arrival");
    p.values = {};
    r.doubles_into(p.values.data(), static_cast<std::size_t>(width_));
  }
}

}  // namespace tubeguard::engine
