// Server-Sent Events: GET /v1/sessions/{id}/stream.
#include <algorithm>

#include "server/handlers.hpp"
#include "server/service_options.hpp"

namespace tubeguard::server {

void StreamHandlers::stream(Call& c) {
  const long every = query_long(c.query, "every", 1, 1, 1000000);
  Entry& e = *c.entry;
  if (c.head) {  // the headers a GET would have; no stream is opened
    Response r;
    r.content_type = "text/event-stream";
    return c.send(std::move(r));
  }
  auto stream = std::make_shared<EventStream>(options_.stream_buffer);
  {
    std::lock_guard lock(e.subs_m);
    std::erase_if(e.subs, [](auto& x) { return x.first->closed(); });
    if (e.subs.size() >= options_.max_streams)
      throw HttpError{429, "too_many_streams",
                      "at most " + std::to_string(options_.max_streams) + " streams per session",
                      ""};
    if (open_->load() >= options_.max_streams_total)
      throw HttpError{429, "too_many_streams",
                      "at most " + std::to_string(options_.max_streams_total) + " streams in all",
                      ""};
    // Counted while open: the stream's end gives its place back.
    ++*open_;
    stream->on_close([counter = open_] { --*counter; });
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
  c.send(std::move(r));
}

}  // namespace tubeguard::server
