// External plants' sessions: the exchange of a measurement for an input, and the record.
#include <algorithm>
#include <cmath>

#include "api/json_text.hpp"
#include "server/handlers.hpp"
#include "server/log.hpp"

namespace tubeguard::server {

using nlohmann::json;

namespace {

std::string conflict_body(const api::StepError& e) {
  return text({{"error",
                {{"code", "conflict"},
                 {"message", e.message()},
                 {"path", "k"},
                 {"expected_k", e.expected_k()}}}});
}

std::string error_text(const HttpError& e) { return error_body(e.code, e.message, e.path); }

// The earliest the next measurement may come: one per 1/max_rate seconds, with a burst of a
// tenth of a second's worth (at least one), so that a plant that is briefly late may catch up.
bool admitted(Entry& e, double max_rate, double now) {
  const double interval = 1.0 / max_rate;
  const double burst = std::max(interval, 0.1);
  std::lock_guard lock(e.rate_m);
  const double next = std::max(e.rate_next, now);
  if (next - now > burst) return false;
  e.rate_next = next + interval;
  return true;
}

}  // namespace

void ExternalHandlers::measurements(Call& c) {
  json msg = parse_body(c.req);
  exchange(c.entry, std::move(msg), [reply = c.responder()](int status, std::string body) {
    Response r;
    r.status = status;
    r.body = std::move(body);
    reply.send(std::move(r));
  });
}

void ExternalHandlers::exchange(const std::string& id, std::string body, ExchangeDone done) {
  auto e = registry_.find(id);
  if (!e || e->recovering)
    return done(404, error_body("not_found", "no session " + echo(id, 64), ""));
  json msg;
  try {
    msg = api::parse_json_text(body);
  } catch (const api::ScenarioError& ex) {
    return done(ex.path().empty() ? 400 : 422,
                error_body(ex.path().empty() ? "bad_request" : "invalid", ex.message(), ex.path()));
  }
  exchange(e, std::move(msg), std::move(done));
}

void ExternalHandlers::exchange(const std::shared_ptr<Entry>& e, json msg, ExchangeDone done) {
  const double max_rate = e->max_rate;
  if (max_rate > 0.0 && !admitted(*e, max_rate, now_s()))
    return done(429, error_body("rate",
                                "more measurements than external.max_rate (" +
                                    std::to_string(static_cast<long>(max_rate)) + " a second)",
                                "external.max_rate"));
  steppers_.post(*e, [this, e, msg = std::move(msg), done = std::move(done)](
                         SessionStore::Round& round) { run(round, e, msg, done); });
}

void ExternalHandlers::run(SessionStore::Round& round, const std::shared_ptr<Entry>& e,
                           const json& msg, const ExchangeDone& done) {
  std::unique_lock lock(e->m);
  int status = 200;
  std::string body;
  bool stored = false;
  try {
    if (!e->live)
      throw HttpError{409, "conflict", "the session has ended; it takes no measurements", ""};
    const long k = e->live->k();
    const json answer = e->live->measure(msg);
    if (e->live->k() != k) {  // a step ran (not a retry)
      e->next_due = now_s() + e->live->scenario().external->timeout;
      metrics_.measurement();
      metrics_.step();
      if (answer.value("alarm", false)) metrics_.alarm();
    }
    body = text(answer);
    if (round.storing() && e->kept) {
      try {
        round.append_exchanges(*e);
      } catch (const StoreError& ex) {
        log::error("cannot store a measurement", {{"session", e->id}, {"error", ex.what()}});
        e->live->fail(std::string("a measurement could not be stored: ") + ex.what());
        e->refresh();
        throw HttpError{503, "unavailable",
                        "the measurement could not be stored; the session has stopped", ""};
      }
      stored = true;
    }
    settle(round, *e, lock);
  } catch (const api::StepError& ex) {
    status = 409;
    body = conflict_body(ex);
  } catch (...) {
    const HttpError h = http_error(std::current_exception());
    status = h.status;
    body = error_text(h);
    if (lock.owns_lock() && e->live && e->live->state() == api::State::failed)
      settle(round, *e, lock);
  }
  if (lock.owns_lock()) lock.unlock();
  if (!stored) return done(status, std::move(body));
  // Answered once the round commits, as a command is: the plant applies only inputs that a
  // restart would replay.
  round.on_commit([done, body = std::move(body)] { done(200, body); },
                  [this, e, done](const std::string& why) {
                    std::unique_lock l(e->m);
                    log::error("cannot store a measurement", {{"session", e->id}, {"error", why}});
                    if (e->live) e->live->fail("a measurement could not be stored: " + why);
                    e->refresh();
                    auto end = SessionStore::end_record(*e);
                    l.unlock();
                    if (end) store_.put_end(*end);
                    done(503, error_body("unavailable",
                                         "the measurement could not be stored; the session has "
                                         "stopped",
                                         ""));
                  });
}

void ExternalHandlers::drive(const std::shared_ptr<Entry>& e) {
  std::lock_guard lock(e->m);
  if (!e->live || !e->live->external() || !e->live->scenario().external->modbus) return;
  const api::ExternalConfig& x = *e->live->scenario().external;
  ModbusDriver::Hooks hooks;
  hooks.exchange = modbus_exchange(*this, e->id);
  // By id, not by reference: the driver never keeps its session alive.
  hooks.expected_k = [this, id = e->id]() -> long {
    const auto s = registry_.find(id);
    if (!s) return 0;
    std::lock_guard l(s->m);
    return s->live ? s->live->k() : 0;
  };
  hooks.deadline_missed = [this, id = e->id] {
    const auto s = registry_.find(id);
    if (!s) return false;
    std::lock_guard l(s->m);
    return s->live && s->live->consecutive_missed() > 0;
  };
  e->modbus = std::make_unique<ModbusDriver>(*x.modbus, x.modbus->poll.value_or(e->live->dt()),
                                             x.safe_input, std::move(hooks), e->id);
  // A late answer is still the step's until the deadline, past which the session misses it.
  e->modbus->set_answer_wait(x.timeout);
  e->modbus->start();
}

// After a step: the snapshot, and a session that ended stored through the round, which holds the
// store's lock (StepperPool::after_step would take it again), with the entry let go.
void ExternalHandlers::settle(SessionStore::Round& round, Entry& e,
                              std::unique_lock<std::mutex>& lock) {
  e.refresh();
  const api::State st = e.live->state();
  if (st != api::State::finished && st != api::State::failed) return;
  if (auto end = SessionStore::end_record(e)) {
    lock.unlock();
    round.put_end(*end);
    lock.lock();
  }
  e.close_streams();
}

void ExternalHandlers::record(Call& c) {
  json body;
  {
    std::lock_guard lock(c.entry->m);
    if (!c.entry->live && !c.entry->document.is_null()) {
      body = api::record_json(stored_record(*c.entry));
    } else if (!c.entry->live || !c.entry->live->external()) {
      throw HttpError{409, "conflict", "this session simulates its plant: it has no record", ""};
    } else {
      body = api::record_json(c.entry->live->record(c.entry->document));
    }
    body["session"] = c.entry->id;
  }
  c.send_json(200, body);
}

// An external session that had ended before a restart: its exchanges from the state database.
api::Record ExternalHandlers::stored_record(Entry& e) {
  if (!store_) throw HttpError{404, "not_found", "the record is not kept", ""};
  api::ParseOptions po;
  po.require_duration = false;
  po.allow_pace = true;
  po.allow_external = true;
  const api::Scenario scenario = api::parse_scenario(e.document, po);
  const engine::Dims d{static_cast<int>(scenario.run.plant.x0.size()),
                       static_cast<int>(scenario.measured.size()),
                       static_cast<int>(scenario.labels.inputs.size())};
  const std::size_t width = 2 + static_cast<std::size_t>(d.ny) + static_cast<std::size_t>(d.nx) +
                            static_cast<std::size_t>(d.nu);
  std::vector<double> rows;
  store_.with([&](StateStore& db) {
    long first = 0;
    rows = db.read_rows(e.id, RowKind::exchanges, 0, db.rows_end(e.id, RowKind::exchanges), width,
                        first);
  });
  api::Record r;
  r.scenario = e.document;
  r.commands = e.ended ? e.ended->log : json::array();
  r.exchanges = api::LiveSession::exchanges_of_rows(rows, d);
  return r;
}

}  // namespace tubeguard::server
