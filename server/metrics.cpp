// GET /metrics: the Prometheus text of the counters the steppers and the replies keep.
#include <sstream>

#include "server/service.hpp"
#include "server/service_parts.hpp"

namespace tubeguard::server {

void Service::Metrics::solve(double seconds) {
  std::lock_guard lock(m);
  ++solve_count;
  solve_sum += seconds;
  for (std::size_t i = 0; i < std::size(kSolveBuckets); ++i)
    if (seconds <= kSolveBuckets[i]) ++buckets[i];
}

void Service::Metrics::request(const std::string& route, int status) {
  std::lock_guard lock(m);
  ++requests[{route, status}];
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

void Service::Routes::metrics(Service& s, Call& c) {
  std::map<std::string, long> by_state = {
      {"running", 0}, {"paused", 0}, {"finished", 0}, {"failed", 0}};
  std::vector<long> pinned(s.steppers_.size(), 0);
  {
    std::shared_lock lock(s.registry_m_);
    for (auto& [id, e] : s.sessions_) {
      const api::State st = e->current_state();
      ++by_state[api::state_name(st)];
      if (!e->ended && st != api::State::finished && st != api::State::failed) ++pinned[e->stepper];
    }
  }
  Metrics& mt = *s.metrics_;
  std::ostringstream m;
  write_counters(m, by_state, mt.steps, mt.alarms, mt.missed, s.streams_->load());
  m << "# HELP tubeguard_stepper_sessions Unfinished sessions pinned to each stepper thread.\n"
    << "# TYPE tubeguard_stepper_sessions gauge\n";
  for (std::size_t i = 0; i < pinned.size(); ++i)
    m << "tubeguard_stepper_sessions{stepper=\"" << i << "\"} " << pinned[i] << "\n";
  {
    std::lock_guard lock(mt.m);
    m << "# HELP tubeguard_solve_seconds Time of one NMPC solve.\n"
      << "# TYPE tubeguard_solve_seconds histogram\n";
    for (std::size_t i = 0; i < std::size(kSolveBuckets); ++i)
      m << "tubeguard_solve_seconds_bucket{le=\"" << kSolveBuckets[i] << "\"} " << mt.buckets[i]
        << "\n";
    m << "tubeguard_solve_seconds_bucket{le=\"+Inf\"} " << mt.solve_count << "\n"
      << "tubeguard_solve_seconds_sum " << mt.solve_sum << "\n"
      << "tubeguard_solve_seconds_count " << mt.solve_count << "\n"
      << "# HELP tubeguard_http_requests_total HTTP requests by route and status.\n"
      << "# TYPE tubeguard_http_requests_total counter\n";
    // Labels are route patterns from the table: no client text reaches them.
    for (auto& [key, n] : mt.requests)
      m << "tubeguard_http_requests_total{route=\"" << key.first << "\",status=\"" << key.second
        << "\"} " << n << "\n";
  }
  Response r;
  r.content_type = "text/plain; version=0.0.4";
  r.body = m.str();
  s.metrics_->request(c.label, 200);
  c.reply(std::move(r));
}

}  // namespace tubeguard::server
