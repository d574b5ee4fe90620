// GET /metrics: the Prometheus text of the counters the steppers and the replies keep.
#include "server/metrics.hpp"

#include "server/handlers.hpp"

#include <sstream>

namespace tubeguard::server {

void Metrics::solve(double seconds) {
  std::lock_guard lock(m_);
  ++solve_count_;
  solve_sum_ += seconds;
  for (std::size_t i = 0; i < std::size(kSolveBuckets); ++i)
    if (seconds <= kSolveBuckets[i]) ++buckets_[i];
}

void Metrics::request(const std::string& route, int status) {
  std::lock_guard lock(m_);
  ++requests_[{route, status}];
}

long Metrics::requests(const std::string& route, int status) {
  std::lock_guard lock(m_);
  const auto it = requests_.find({route, status});
  return it == requests_.end() ? 0 : it->second;
}

namespace {

void write_counters(std::ostream& m, const std::map<std::string, long>& by_state, long steps,
                    long alarms, long missed, std::size_t streams) {
  m << "# HELP tubeguard_sessions Sessions by state.\n# TYPE tubeguard_sessions gauge\n";
  for (auto& [st, n] : by_state) m << "tubeguard_sessions{state=\"" << st << "\"} " << n << "\n";
  m << "# HELP tubeguard_steps_total Closed-loop steps run.\n# TYPE tubeguard_steps_total "
       "counter\n"
    << "tubeguard_steps_total " << steps << "\n"
    << "# HELP tubeguard_alarms_total CUSUM alarms raised.\n# TYPE tubeguard_alarms_total "
       "counter\n"
    << "tubeguard_alarms_total " << alarms << "\n"
    << "# HELP tubeguard_missed_steps_total Steps that started more than a period late.\n"
    << "# TYPE tubeguard_missed_steps_total counter\n"
    << "tubeguard_missed_steps_total " << missed << "\n"
    << "# HELP tubeguard_streams Open Server-Sent Event streams.\n"
    << "# TYPE tubeguard_streams gauge\n"
    << "tubeguard_streams " << streams << "\n";
}

}  // namespace

std::string Metrics::text(const Gauges& g) {
  std::ostringstream m;
  write_counters(m, g.by_state, steps_, alarms_, missed_, g.streams);
  m << "# HELP tubeguard_measurements_total Measurements external plants sent that ran a step.\n"
    << "# TYPE tubeguard_measurements_total counter\n"
    << "tubeguard_measurements_total " << measurements_ << "\n"
    << "# HELP tubeguard_external_missed_total Steps of external plants whose measurement did not "
       "come by the deadline.\n"
    << "# TYPE tubeguard_external_missed_total counter\n"
    << "tubeguard_external_missed_total " << external_missed_ << "\n";
  m << "# HELP tubeguard_websockets Open WebSockets of external sessions.\n"
    << "# TYPE tubeguard_websockets gauge\n"
    << "tubeguard_websockets " << g.websockets << "\n";
  m << "# HELP tubeguard_stepper_sessions Unfinished sessions pinned to each stepper thread.\n"
    << "# TYPE tubeguard_stepper_sessions gauge\n";
  for (std::size_t i = 0; i < g.pinned.size(); ++i)
    m << "tubeguard_stepper_sessions{stepper=\"" << i << "\"} " << g.pinned[i] << "\n";
  m << "# HELP tubeguard_model_memory_bytes Model memory held for sessions, runs, model checks "
       "and campaign runs.\n"
    << "# TYPE tubeguard_model_memory_bytes gauge\n"
    << "tubeguard_model_memory_bytes " << g.model_memory << "\n"
    << "# HELP tubeguard_model_memory_limit_bytes Its bound (--max-model-memory).\n"
    << "# TYPE tubeguard_model_memory_limit_bytes gauge\n"
    << "tubeguard_model_memory_limit_bytes " << g.max_model_memory << "\n";
  std::lock_guard lock(m_);
  m << "# HELP tubeguard_solve_seconds Time of one NMPC solve.\n"
    << "# TYPE tubeguard_solve_seconds histogram\n";
  for (std::size_t i = 0; i < std::size(kSolveBuckets); ++i)
    m << "tubeguard_solve_seconds_bucket{le=\"" << kSolveBuckets[i] << "\"} " << buckets_[i]
      << "\n";
  m << "tubeguard_solve_seconds_bucket{le=\"+Inf\"} " << solve_count_ << "\n"
    << "tubeguard_solve_seconds_sum " << solve_sum_ << "\n"
    << "tubeguard_solve_seconds_count " << solve_count_ << "\n"
    << "# HELP tubeguard_http_requests_total HTTP requests by route and status.\n"
    << "# TYPE tubeguard_http_requests_total counter\n";
  // Labels are route patterns from the table: no client text reaches them.
  for (auto& [key, n] : requests_)
    m << "tubeguard_http_requests_total{route=\"" << key.first << "\",status=\"" << key.second
      << "\"} " << n << "\n";
  return m.str();
}

void ServiceHandlers::metrics(Call& c) {
  Metrics::Gauges g;
  g.by_state = {{"running", 0}, {"paused", 0}, {"finished", 0}, {"failed", 0}};
  g.pinned.assign(static_cast<std::size_t>(steppers_), 0);
  registry_.each([&](Entry& e) {
    const api::State st = e.current_state();
    ++g.by_state[api::state_name(st)];
    if (!e.ended && st != api::State::finished && st != api::State::failed)
      ++g.pinned[static_cast<std::size_t>(e.stepper)];
  });
  g.streams = streams_.load();
  g.websockets = websockets_.load();
  g.model_memory = registry_.memory().held();
  g.max_model_memory = registry_.memory().limit();
  Response r;
  r.content_type = "text/plain; version=0.0.4";
  r.body = metrics_.text(g);
  c.send(std::move(r));
}

}  // namespace tubeguard::server
