// The handlers of what a session has produced: its samples, as JSON or CSV, and its plot.
#include <algorithm>
#include <cmath>
#include <utility>

#include "report/figure.hpp"
#include "server/handlers.hpp"

namespace tubeguard::server {

using nlohmann::json;

namespace {

// Drawn on the render worker's thread, which answers the client.
RenderWorker::Job plot_job(api::Trace trace, const report::ReportOptions& options,
                           const Responder& reply) {
  return [trace = std::move(trace), options, reply](render::Renderer* renderer,
                                                    const std::string& error) {
    if (!renderer) return reply.error(503, "unavailable", "cannot render: " + error);
    try {
      Response r;
      r.content_type = "image/png";
      r.headers.emplace_back("Cache-Control", "no-store");
      r.body = renderer->png(report::report_figure(trace, options));
      reply.send(std::move(r));
    } catch (...) {
      reply.error(http_error(std::current_exception()));
    }
  };
}

}  // namespace

void OutputHandlers::samples(Call& c) {
  const long from = query_long(c.query, "from", 0, 0, 1L << 50);
  const long to = query_long(c.query, "to", 1L << 50, 0, 1L << 50);
  const long every = query_long(c.query, "every", 1, 1, 1000000);
  std::string format = "json";
  if (auto it = c.query.find("format"); it != c.query.end()) format = it->second;
  if (format != "json" && format != "csv")
    throw HttpError{422, "invalid", "must be json or csv", "format"};
  if (!c.entry->live) throw not_kept();
  Response r;
  {
    std::lock_guard lock(c.entry->m);
    if (format == "csv") {
      r.content_type = "text/csv";
      r.body = c.entry->live->samples_csv(from, to, every);
    } else {
      r.body = c.entry->live->samples_json_text(from, to, every);
    }
  }
  c.send(std::move(r));
}

void OutputHandlers::plot(Call& c) {
  report::ReportOptions options;
  for (const auto& [key, value] : c.query) report::set_report_option(options, key, value);
  if (options.from && options.to && !(*options.from < *options.to))
    throw HttpError{422, "invalid", "the window must have from < to", "from"};
  if (!c.entry->live) throw not_kept();
  api::Trace trace;
  {
    std::lock_guard lock(c.entry->m);
    const api::LiveSession& live = *c.entry->live;
    // What the scenario says, as `tubeguard run --png` draws it; the query chose the rest.
    options = report::with_scenario(std::move(options), live.scenario());
    if (options.title.empty()) options.title = live.id();
    trace = live.trace(options.from.value_or(-INFINITY), options.to.value_or(INFINITY));
  }
  if (trace.size() == 0) throw HttpError{409, "no_samples", "the session has no samples yet", ""};
  if (!renderer_.submit(
          plot_job(std::move(trace), options, Responder(c.reply, c.metrics, c.label))))
    throw HttpError{503, "busy", "too many plots are being drawn; retry shortly", ""};
}

}  // namespace tubeguard::server
