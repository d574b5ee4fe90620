// The handlers of sessions and runs: creating, listing, reading and deleting them, and their
// commands, which run on the session's stepper between two steps.
#include "api/paths.hpp"
#include "server/log.hpp"
#include "server/service.hpp"
#include "server/service_parts.hpp"

namespace tubeguard::server {

using nlohmann::json;

void Service::Routes::create_run(Service& s, Call& c) {
  s.create(parse_body(c.req), c.reply);  // the stepper answers when the last step is done
}

void Service::Routes::list_sessions(Service& s, Call& c) {
  std::string body = "{\"sessions\":[";
  {
    std::shared_lock lock(s.registry_m_);
    bool first = true;
    for (auto& [id, e] : s.sessions_) {
      std::lock_guard l(e->snap_m);
      body += (first ? "" : ",") + e->snapshot;
      first = false;
    }
  }
  body += "]}";
  Response r;
  r.body = std::move(body);
  s.metrics_->request(c.label, 200);
  c.reply(std::move(r));
}

void Service::Routes::create_session(Service& s, Call& c) {
  const std::string id = s.create(parse_body(c.req));
  auto e = s.find(id);
  Response r;
  r.status = 201;
  r.body = e ? e->current_snapshot() : text({{"id", id}});  // already deleted by another client
  r.headers.push_back({"Location", api::paths::of(api::paths::session, id)});
  s.metrics_->request(c.label, 201);
  c.reply(std::move(r));
}

void Service::Routes::get_session(Service& s, Call& c) {
  Response r;
  r.body = c.entry->current_snapshot();
  s.metrics_->request(c.label, 200);
  c.reply(std::move(r));
}

void Service::Routes::delete_session(Service& s, Call& c) {
  auto e = c.entry;
  const std::string id = c.session;
  // Out of the store first: a deletion answered must not be undone by a restart.
  if (e->kept && !s.forget(id))
    throw HttpError{503, "unavailable", "the session could not be deleted from the state", ""};
  {
    std::unique_lock lock(s.registry_m_);
    s.sessions_.erase(id);
  }
  e->close_streams();
  log::info("session deleted", {{"session", id}});
  s.post(*e, [e] {
    std::lock_guard lock(e->m);
    if (e->run_reply) {
      Response r;
      r.status = 410;
      r.body = R"({"error":{"code":"gone","message":"the run was deleted","path":null}})";
      (*e->run_reply)(std::move(r));
      e->run_reply.reset();
    }
  });
  s.reply_json(c.reply, 200, {{"deleted", id}}, c.label);
}

void Service::Routes::list_commands(Service& s, Call& c) {
  std::string body;
  {
    std::lock_guard lock(c.entry->m);
    body = text({{"commands", c.entry->live ? c.entry->live->commands() : c.entry->ended->log}});
  }
  Response r;
  r.body = std::move(body);
  s.metrics_->request(c.label, 200);
  c.reply(std::move(r));
}

void Service::Routes::result(Service& s, Call& c) {
  json body;
  {
    std::lock_guard lock(c.entry->m);
    body = c.entry->live ? c.entry->live->result() : c.entry->ended->result;
  }
  s.reply_json(c.reply, 200, body, c.label);
}

void Service::Routes::alarms(Service& s, Call& c) {
  json body;
  {
    std::lock_guard lock(c.entry->m);
    body = {{"alarms", c.entry->live ? c.entry->live->alarms()
                                     : c.entry->ended->result.value("alarms", json::array())}};
  }
  s.reply_json(c.reply, 200, body, c.label);
}

// ---- Commands ---------------------------------------------------------------------------------

void Service::Routes::command(Service& s, Call& c) {
  json cmd = parse_body(c.req);
  std::string key = idempotency_key(c.req);
  // Commands run on the stepper between two steps: the answer's k is where it took effect.
  s.post(*c.entry, [&s, e = c.entry, cmd = std::move(cmd), key = std::move(key), reply = c.reply,
                    label = c.label] { run_command(s, e, cmd, key, reply, label); });
}

void Service::Routes::run_command(Service& s, const std::shared_ptr<Entry>& e, const json& cmd,
                                  const std::string& key, Reply reply, const std::string& label) {
  std::unique_lock lock(e->m);
  try {
    if (!key.empty() && repeat(s, e, cmd, key, reply, label)) return;
    if (!e->live)
      throw HttpError{409, "conflict",
                      std::string("session is ") + api::state_name(e->current_state()) +
                          "; it takes no commands",
                      ""};
    apply_command(s, e, lock, cmd, key, reply, label);
  } catch (...) {
    if (lock.owns_lock()) lock.unlock();
    s.reply_error(reply, http_error(std::current_exception()), label, e->id);
  }
}

bool Service::Routes::repeat(Service& s, const std::shared_ptr<Entry>& e, const json& cmd,
                             const std::string& key, const Reply& reply, const std::string& label) {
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
  if (!s.store_) {
    s.reply_json(reply, 200, answer, label);
    return true;
  }
  // Once the round commits: the first may have been applied in this round.
  s.stepper_of(*e).uncommitted.push_back(
      {[&s, reply, answer, label] { s.reply_json(reply, 200, answer, label); },
       [&s, reply, label, id = e->id](const std::string&) {
         s.reply_error(reply, 503, "unavailable", "the state database could not be written", "",
                       label, id);
       }});
  return true;
}

void Service::Routes::apply_command(Service& s, const std::shared_ptr<Entry>& e,
                                    std::unique_lock<std::mutex>& lock, const json& cmd,
                                    const std::string& key, Reply& reply,
                                    const std::string& label) {
  const long k = e->live->k();
  const json answer = e->live->command(cmd);
  if (e->kept && !keep_command(s, *e, lock, answer, k, cmd, key, reply, label)) return;
  e->remember(key, answer["seq"].get<long>(), s.options_.max_idempotency_keys);
  const std::string name = cmd.value("cmd", "");
  if (name == "resume" || name == "pace") e->next_due = 0.0;
  e->refresh();
  if (e->kept)
    s.stepper_of(*e).uncommitted.push_back(
        answer_on_commit(s, e, reply, answer, label, name == "step"));
  if (name == "step") {
    // Answered by the stepper once the steps are done (see after_step()).
    e->step_reply = std::move(reply);
    return;
  }
  if (e->kept) return;
  lock.unlock();
  s.reply_json(reply, 200, answer, label);
}

// Stores an applied command; if it cannot be, the session now differs from what a restart would
// replay, so it stops there and the command is refused.
bool Service::Routes::keep_command(Service& s, Entry& e, std::unique_lock<std::mutex>& lock,
                                   const json& answer, long k, const json& cmd,
                                   const std::string& key, const Reply& reply,
                                   const std::string& label) {
  try {
    s.keep_command(e, answer["seq"].get<long>(), k, cmd, key);
    return true;
  } catch (const StoreError& ex) {
    log::error("cannot store a command", {{"session", e.id}, {"error", ex.what()}});
    e.live->fail(std::string("a command could not be stored: ") + ex.what());
    e.refresh();
    auto end = s.end_record(e);
    lock.unlock();
    if (end) s.keep_end(*end);
    s.reply_error(reply, 503, "unavailable",
                  "the command could not be stored; the session has stopped", "", label, e.id);
    return false;
  }
}

// Answered when the round's transaction commits; if it does not, the session no longer matches
// what a restart would replay, so it stops.
Service::Uncommitted Service::Routes::answer_on_commit(Service& s, const std::shared_ptr<Entry>& e,
                                                       const Reply& reply, const json& answer,
                                                       const std::string& label, bool step) {
  return {[&s, reply, answer, label, step] {
            if (!step) s.reply_json(reply, 200, answer, label);
          },
          [&s, e, reply, label](const std::string& why) {
            std::unique_lock l(e->m);
            log::error("cannot store a command", {{"session", e->live->id()}, {"error", why}});
            e->live->fail("a command could not be stored: " + why);
            e->refresh();
            e->step_reply.reset();
            auto end = s.end_record(*e);
            l.unlock();
            if (end) s.keep_end(*end);
            s.reply_error(reply, 503, "unavailable",
                          "the command could not be stored; the session has stopped", "", label,
                          e->live->id());
          }};
}

}  // namespace tubeguard::server
