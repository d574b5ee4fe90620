// The handlers of sessions and runs: creating, listing, reading and deleting them, and their
// commands, which run on the session's stepper between two steps.
#include "api/models.hpp"
#include "api/paths.hpp"
#include "server/handlers.hpp"
#include "server/log.hpp"
#include "server/service_options.hpp"

namespace tubeguard::server {

using nlohmann::json;

void SessionHandlers::create(const json& doc, std::optional<Reply> run_reply, bool keep, Made made,
                             Failed failed) {
  const bool run = run_reply.has_value();
  auto scenario = std::make_shared<api::Scenario>(factory_.scenario(doc, run));
  if (!registry_.has_room(steppers_.making())) throw registry_.full();
  // Its model's bytes are held from here (the compiled model is), by the task and then the entry.
  ModelMemory& memory = registry_.memory();
  const std::size_t bytes = api::run_model_bytes(*scenario->run.plant.compiled);
  auto lease = memory.take(bytes, registry_.spare_memory());
  if (!lease) throw memory.full(bytes, "plant.model");
  auto held = std::make_shared<ModelMemory::Lease>(std::move(*lease));
  const int stepper = steppers_.pick(*scenario, registry_.load(steppers_.size()));
  steppers_.making(stepper, 1);
  steppers_.post(
      stepper, [this, id = new_id(), stepper, scenario, held, doc, run_reply = std::move(run_reply),
                keep, made = std::move(made), failed = std::move(failed)](Round& round) {
        steppers_.making(stepper, -1);
        try {
          make(round, id, stepper, std::move(*scenario), std::move(*held), doc, run_reply, keep,
               made, failed);
        } catch (...) {
          failed(std::current_exception());
        }
      });
}

void SessionHandlers::make(Round& round, const std::string& id, int stepper, api::Scenario scenario,
                           ModelMemory::Lease memory, const json& doc,
                           std::optional<Reply> run_reply, bool keep, const Made& made,
                           const Failed& failed) {
  const bool run = run_reply.has_value();
  if (!registry_.has_room(0)) throw registry_.full();  // filled while it waited
  auto e = std::make_shared<Entry>();
  e->model_memory = std::move(memory);
  e->id = id;
  e->run = run;
  if (scenario.external) {
    e->document = doc;
    e->max_rate = scenario.external->max_rate;
  }
  e->live = factory_.make_live(id, std::move(scenario), run);
  e->watch();
  e->run_reply = std::move(run_reply);
  // In the round, which holds the store: a run evicted to make room is forgotten through it.
  registry_.add(
      e, steppers_.size(), [&round](const std::string& gone) { return round.forget(gone); },
      [&](const std::vector<long>&) {
        // Logged before the stepper steps it, so that this line comes before its events.
        json fields = {{"session", id}, {"name", e->live->scenario().name}};
        if (!run) fields["pace"] = api::pace_json(e->live->pace());
        if (e->live->scenario().steps > 0) fields["steps"] = e->live->scenario().steps;
        if (store_ && keep) round.put_session(*e, doc, run);
        log::info(run ? "run started" : "session created", fields);
        return stepper;
      });
  if (!e->kept) {
    made(e);
    if (external_) external_->drive(e);
    return;
  }
  // Answered once it would come back after a crash.
  round.on_commit(
      [this, made, e] {
        made(e);
        if (external_) external_->drive(e);
      },
      [this, e, failed](const std::string& why) {
        log::error("cannot store a session", {{"session", e->id}, {"error", why}});
        registry_.erase(e->id);
        e->close_streams();
        failed(std::make_exception_ptr(
            HttpError{503, "unavailable", "the session could not be stored", ""}));
      });
}

void SessionHandlers::create_run(Call& c) {
  // The stepper answers when the last step is done.
  create(
      parse_body(c.req), c.reply, true, [](const std::shared_ptr<Entry>&) {},
      [reply = c.responder()](const std::exception_ptr& error) { reply.fail(error); });
}

void SessionHandlers::list_sessions(Call& c) {
  std::string body = "{\"sessions\":[";
  bool first = true;
  registry_.each([&](Entry& e) {
    std::lock_guard l(e.snap_m);
    body += (first ? "" : ",") + e.snapshot;
    first = false;
  });
  body += "]}";
  Response r;
  r.body = std::move(body);
  c.send(std::move(r));
}

void SessionHandlers::create_session(Call& c) {
  create(
      parse_body(c.req), std::nullopt, true,
      [reply = c.responder()](const std::shared_ptr<Entry>& e) {
        Response r;
        r.status = 201;
        r.body = e->current_snapshot();
        r.headers.push_back({"Location", api::paths::of(api::paths::session, e->id)});
        reply.send(std::move(r));
      },
      [reply = c.responder()](const std::exception_ptr& error) { reply.fail(error); });
}

void SessionHandlers::get_session(Call& c) {
  Response r;
  r.body = c.entry->current_snapshot();
  c.send(std::move(r));
}

void SessionHandlers::delete_session(Call& c) {
  auto e = c.entry;
  const std::string id = c.session;
  // Out of the store first: a deletion answered must not be undone by a restart.
  if (e->kept && !store_.forget(id))
    throw HttpError{503, "unavailable", "the session could not be deleted from the state", ""};
  stop_modbus(*e);
  registry_.erase(id);
  e->close_streams();
  log::info("session deleted", {{"session", id}});
  steppers_.post(*e, [e](Round&) {
    std::lock_guard lock(e->m);
    if (e->run_reply) {
      Response r;
      r.status = 410;
      r.body = error_body("gone", "the run was deleted");
      (*e->run_reply)(std::move(r));
      e->run_reply.reset();
    }
  });
  c.send_json(200, {{"deleted", id}});
}

void SessionHandlers::list_commands(Call& c) {
  std::string body;
  {
    std::lock_guard lock(c.entry->m);
    body = text({{"commands", c.entry->live ? c.entry->live->commands() : c.entry->ended->log}});
  }
  Response r;
  r.body = std::move(body);
  c.send(std::move(r));
}

void SessionHandlers::result(Call& c) {
  json body;
  {
    std::lock_guard lock(c.entry->m);
    body = c.entry->live ? c.entry->live->result() : c.entry->ended->result;
  }
  c.send_json(200, body);
}

void SessionHandlers::alarms(Call& c) {
  json body;
  {
    std::lock_guard lock(c.entry->m);
    body = {{"alarms", c.entry->live ? c.entry->live->alarms()
                                     : c.entry->ended->result.value("alarms", json::array())}};
  }
  c.send_json(200, body);
}

// ---- Commands ---------------------------------------------------------------------------------

void SessionHandlers::command(Call& c) {
  json cmd = parse_body(c.req);
  std::string key = idempotency_key(c.req);
  // Commands run on the stepper between two steps: the answer's k is where it took effect.
  steppers_.post(*c.entry,
                 [this, e = c.entry, cmd = std::move(cmd), key = std::move(key),
                  reply = c.responder()](Round& round) { run_command(round, e, cmd, key, reply); });
}

void SessionHandlers::run_command(Round& round, const std::shared_ptr<Entry>& e, const json& cmd,
                                  const std::string& key, const Responder& reply) {
  std::unique_lock lock(e->m);
  try {
    if (!key.empty() && repeat(round, e, cmd, key, reply)) return;
    if (!e->live)
      throw HttpError{409, "conflict",
                      std::string("session is ") + api::state_name(e->current_state()) +
                          "; it takes no commands",
                      ""};
    apply_command(round, e, lock, cmd, key, reply);
  } catch (...) {
    if (lock.owns_lock()) lock.unlock();
    reply.error(http_error(std::current_exception()));
  }
}

bool SessionHandlers::repeat(Round& round, const std::shared_ptr<Entry>& e, const json& cmd,
                             const std::string& key, const Responder& reply) {
  const auto it = e->keys.find(key);
  if (it == e->keys.end()) return false;
  const json log = e->live ? e->live->commands() : e->ended->log;
  const json& first = log.at(static_cast<std::size_t>(it->second));
  if (first["command"] != cmd)
    throw HttpError{
        422, "invalid",
        "this Idempotency-Key came with another command (seq " + std::to_string(it->second) + ")",
        ""};
  if (first["command"].value("cmd", "") == "step" && !first["answer"].contains("k_end"))
    throw HttpError{409, "conflict",
                    "the step command of this Idempotency-Key is still running; repeat it once "
                    "it has been answered",
                    ""};
  const json& answer = first["answer"];
  if (!round.storing()) {
    reply.json(200, answer);
    return true;
  }
  // Once the round commits: the first may have been applied in this round.
  round.on_commit([reply, answer] { reply.json(200, answer); },
                  [reply](const std::string&) {
                    reply.error(503, "unavailable", "the state database could not be written");
                  });
  return true;
}

void SessionHandlers::apply_command(Round& round, const std::shared_ptr<Entry>& e,
                                    std::unique_lock<std::mutex>& lock, const json& cmd,
                                    const std::string& key, const Responder& reply) {
  const long k = e->live->k();
  const json answer = e->live->command(cmd);
  if (e->kept && !keep_command(round, *e, lock, answer, k, cmd, key, reply)) return;
  e->remember(key, answer["seq"].get<long>(), options_.max_idempotency_keys);
  const std::string name = cmd.value("cmd", "");
  if (name == "resume" || name == "pace") e->next_due = 0.0;
  e->refresh();
  if (e->kept) answer_on_commit(round, e, reply, answer, name == "step");
  if (name == "step") {
    // Answered by the stepper once the steps are done (see StepperPool::after_step()).
    e->step_reply = reply;
    return;
  }
  if (e->kept) return;
  lock.unlock();
  reply.json(200, answer);
}

// Stores an applied command; if it cannot be, the session now differs from what a restart would
// replay, so it stops there and the command is refused.
bool SessionHandlers::keep_command(Round& round, Entry& e, std::unique_lock<std::mutex>& lock,
                                   const json& answer, long k, const json& cmd,
                                   const std::string& key, const Responder& reply) {
  try {
    round.append_command(e, answer["seq"].get<long>(), k, cmd, key);
    return true;
  } catch (const StoreError& ex) {
    log::error("cannot store a command", {{"session", e.id}, {"error", ex.what()}});
    e.live->fail(std::string("a command could not be stored: ") + ex.what());
    e.refresh();
    auto end = SessionStore::end_record(e);
    lock.unlock();
    if (end) round.put_end(*end);
    reply.error(503, "unavailable", "the command could not be stored; the session has stopped");
    return false;
  }
}

// Answered when the round's transaction commits; if it does not, the session no longer matches
// what a restart would replay, so it stops.
void SessionHandlers::answer_on_commit(Round& round, const std::shared_ptr<Entry>& e,
                                       const Responder& reply, const json& answer, bool step) {
  round.on_commit(
      [reply, answer, step] {
        if (!step) reply.json(200, answer);
      },
      [this, e, reply](const std::string& why) {
        std::unique_lock l(e->m);
        log::error("cannot store a command", {{"session", e->live->id()}, {"error", why}});
        e->live->fail("a command could not be stored: " + why);
        e->refresh();
        e->step_reply.reset();
        auto end = SessionStore::end_record(*e);
        l.unlock();
        if (end) store_.put_end(*end);
        reply.error(503, "unavailable", "the command could not be stored; the session has stopped");
      });
}

}  // namespace tubeguard::server
