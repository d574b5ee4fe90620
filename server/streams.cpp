// Server-Sent Events: GET /v1/sessions/{id}/stream and what a session publishes to its streams.
#include <algorithm>

#include "server/service.hpp"
#include "server/service_parts.hpp"

namespace tubeguard::server {

using nlohmann::json;

namespace {

std::string sse(const api::LiveEvent& event) {
  return std::string("event: ") + api::event_name(event) +
         "\ndata: " + text(api::event_data(event)) + "\n\n";
}

}  // namespace

void Service::Entry::publish(const api::LiveEvent& event) {
  std::lock_guard lock(subs_m);
  std::erase_if(subs, [](auto& s) { return s.first->closed(); });
  if (subs.empty()) return;
  const auto* sample = std::get_if<api::SampleEvent>(&event);
  std::string event_text;  // made once, for the first stream that takes it
  for (auto& [stream, every] : subs) {
    if (sample && sample->sample.k % every != 0) continue;
    if (event_text.empty()) event_text = sse(event);
    stream->push(event_text);
  }
}

void Service::Entry::close_streams() {
  std::lock_guard lock(subs_m);
  for (auto& s : subs) s.first->close();
  subs.clear();
}

void Service::Routes::stream(Service& s, Call& c) {
  const long every = query_long(c.query, "every", 1, 1, 1000000);
  Entry& e = *c.entry;
  if (c.head) {  // the headers a GET would have; no stream is opened
    Response r;
    r.content_type = "text/event-stream";
    s.metrics_->request(c.label, 200);
    return c.reply(std::move(r));
  }
  auto stream = std::make_shared<EventStream>(s.options_.stream_buffer);
  {
    std::lock_guard lock(e.subs_m);
    std::erase_if(e.subs, [](auto& x) { return x.first->closed(); });
    if (e.subs.size() >= s.options_.max_streams)
      throw HttpError{429, "too_many_streams",
                      "at most " + std::to_string(s.options_.max_streams) + " streams per session",
                      ""};
    if (s.streams_->load() >= s.options_.max_streams_total)
      throw HttpError{429, "too_many_streams",
                      "at most " + std::to_string(s.options_.max_streams_total) + " streams in all",
                      ""};
    // Counted while open: the stream's end gives its place back.
    ++*s.streams_;
    stream->on_close([counter = s.streams_] { --*counter; });
    stream->push("event: state\ndata: " + e.current_snapshot() + "\n\n");
    e.subs.emplace_back(stream, every);
  }
  {
    std::lock_guard lock(e.m);
    const auto st = e.live ? e.live->state() : api::State::finished;
    if (st == api::State::finished || st == api::State::failed) stream->close();
  }
  Response r;
  r.stream = stream;
  s.metrics_->request(c.label, 200);
  c.reply(std::move(r));
}

}  // namespace tubeguard::server
