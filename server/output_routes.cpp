// The handlers of what a session has produced: its samples, as JSON or CSV, and its plot.
#include <algorithm>
#include <cmath>
#include <utility>

#include "report/figure.hpp"
#include "server/service.hpp"
#include "server/service_parts.hpp"

namespace tubeguard::server {

using nlohmann::json;

void Service::Routes::samples(Service& s, Call& c) {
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
  s.metrics_->request(c.label, 200);
  c.reply(std::move(r));
}

void Service::Routes::plot(Service& s, Call& c) {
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
    report::ReportOptions drawn = report::options_for(live.scenario());
    options.title = drawn.title.empty() ? live.id() : drawn.title;
    options.u_bounds = std::move(drawn.u_bounds);
    options.brim = drawn.brim;
    trace = live.trace(options.from.value_or(-INFINITY), options.to.value_or(INFINITY));
  }
  if (trace.size() == 0) throw HttpError{409, "no_samples", "the session has no samples yet", ""};
  if (!s.renderer_.submit(plot_job(s, std::move(trace), options, c.reply, c.label)))
    throw HttpError{503, "busy", "too many plots are being drawn; retry shortly", ""};
}

// Drawn on the render worker's thread, which answers the client.
RenderWorker::Job Service::Routes::plot_job(Service& s, api::Trace trace,
                                            const report::ReportOptions& options,
                                            const Reply& reply, const std::string& label) {
  return [&s, trace = std::move(trace), options, reply, label](render::Renderer* renderer,
                                                               const std::string& error) {
    if (!renderer)
      return s.reply_error(reply, 503, "unavailable", "cannot render: " + error, "", label);
    try {
      Response r;
      r.content_type = "image/png";
      r.headers.emplace_back("Cache-Control", "no-store");
      r.body = renderer->png(report::report_figure(trace, options));
      s.metrics_->request(label, 200);
      reply(std::move(r));
    } catch (...) {
      s.reply_error(reply, http_error(std::current_exception()), label);
    }
  };
}

}  // namespace tubeguard::server
