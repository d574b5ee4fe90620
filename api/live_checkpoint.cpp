// LiveSession::checkpoint and LiveSession::restore: a live session's state around its engine
// session's (engine/checkpoint.hpp's format, magic "TGLV").
#include <string>

#include "api/live.hpp"

namespace tubeguard::api {

using nlohmann::json;

namespace {

constexpr const char* kMagic = "TGLV";
constexpr std::uint32_t kVersion = 2;  // 2: the result counts the channels' steps
constexpr const char* kWhat = "session checkpoint";

constexpr long kMaxStep = 1L << 50;

LiveSession::CheckpointInfo read_info(engine::ByteReader& r) {
  LiveSession::CheckpointInfo i;
  i.k = r.bounded(0, kMaxStep, "its step");
  i.history_from = r.bounded(0, i.k, "its history's first step");
  i.commands = r.bounded(0, kMaxStep, "its commands");
  return i;
}

}  // namespace

std::vector<unsigned char> LiveSession::checkpoint() const {
  if (interrupted_ || (state_ != State::running && state_ != State::paused)) return {};
  // An external plant's session comes back by replaying its stored exchanges from the start, so
  // that its record is whole again.
  if (external()) return {};
  engine::ByteWriter w(kMagic, kVersion);
  w.i64(k());
  w.i64(session_.history_first_step());
  w.i64(static_cast<long>(log_.size()));
  w.blob(session_.save());
  w.i64(state_ == State::paused ? 1 : 0);
  w.i64(static_cast<long>(pace_.kind));
  w.f64(pace_.factor);
  w.text(log_.dump(-1, ' ', false, json::error_handler_t::replace));
  for (long v : {unacknowledged_, pending_steps_, step_k0_}) w.i64(v);
  w.u64(step_log_);
  w.flag(step_open_);
  w.u64(series_values_);
  result_.save(w);
  return w.seal();
}

LiveSession::CheckpointInfo LiveSession::checkpoint_info(std::span<const unsigned char> bytes) {
  engine::ByteReader r(bytes, kMagic, kVersion, kWhat);
  return read_info(r);
}

void LiveSession::restore(std::span<const unsigned char> bytes, std::span<const double> samples,
                          std::span<const double> history) {
  engine::ByteReader r(bytes, kMagic, kVersion, kWhat);
  const CheckpointInfo info = read_info(r);
  session_.restore(r.blob(), history);
  if (session_.k() != info.k) r.fail("its engine checkpoint is of another step");
  restore_state(r);
  if (static_cast<long>(log_.size()) != info.commands)
    r.fail("its command log has " + std::to_string(log_.size()) + " commands, not " +
           std::to_string(info.commands));
  result_.restore(r);
  r.finish();
  restore_samples(samples);
}

void LiveSession::restore_state(engine::ByteReader& r) {
  state_ = r.bounded(0, 1, "its state") == 1 ? State::paused : State::running;
  pace_.kind = static_cast<Pace::Kind>(r.bounded(0, 2, "its pace"));
  pace_.factor = r.f64();
  const bool timed = pace_.kind == Pace::realtime;
  if (!(pace_.factor >= 0.0 && pace_.factor <= 1e9 && (!timed || pace_.factor > 0.0)))
    r.fail("its pace factor is out of range");
  log_ = json::parse(r.text(), nullptr, false);
  if (!log_.is_array()) r.fail("its command log is not a JSON array");
  unacknowledged_ = r.bounded(0, kMaxStep, "its unacknowledged alarms");
  pending_steps_ = r.bounded(0, 1000, "its pending steps");
  step_k0_ = r.bounded(0, k(), "the step its step command started at");
  step_log_ = static_cast<std::size_t>(r.bounded(0, kMaxStep, "its step command"));
  step_open_ = r.flag();
  series_values_ = static_cast<std::size_t>(r.bounded(0, kMaxStep, "its series values"));
  if ((step_open_ || pending_steps_ > 0) &&
      !(step_open_ && step_log_ < log_.size() && log_[step_log_].is_object() &&
        log_[step_log_].contains("answer") && log_[step_log_]["answer"].is_object()))
    r.fail("its step command under way is not in its log");
}

void LiveSession::restore_samples(std::span<const double> rows) {
  const auto width = static_cast<std::size_t>(samples_.width());
  const std::size_t n = rows.size() / width;
  const auto fail = [](const std::string& why) {
    throw engine::CheckpointError(std::string(kWhat) + ": its retained samples " + why);
  };
  if (rows.size() % width != 0) fail("are not whole rows");
  if (n > options_.max_samples || static_cast<long>(n) > k()) fail("are more than it keeps");
  const long first = k() - static_cast<long>(n);
  for (std::size_t i = 0; i < n; ++i)
    if (rows[i * width] != static_cast<double>(first + static_cast<long>(i)))
      fail("are not the steps before its step");
  samples_.restore(rows, first);
}

}  // namespace tubeguard::api
