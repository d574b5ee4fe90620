#include "server/registry.hpp"

#include <algorithm>
#include <mutex>

#include "api/models.hpp"

namespace tubeguard::server {

std::shared_ptr<Entry> SessionRegistry::find(const std::string& id) const {
  std::shared_lock lock(m_);
  auto it = sessions_.find(id);
  return it == sessions_.end() ? nullptr : it->second;
}

void SessionRegistry::make_room(const std::function<bool(const std::string&)>& forget) {
  for (auto it = runs_.begin();
       (sessions_.size() >= max_sessions_ || memory_.over()) && it != runs_.end();) {
    auto s = sessions_.find(*it);
    const bool done = s == sessions_.end() || s->second->finished();
    if (!done) {
      ++it;
      continue;
    }
    if (s != sessions_.end()) {
      if (s->second->kept && !forget(*it)) break;  // it would come back: keep it
      s->second->model_memory.release();
      sessions_.erase(s);
    }
    it = runs_.erase(it);
  }
}

bool SessionRegistry::has_room(long pending) const {
  std::shared_lock lock(m_);
  std::size_t free = max_sessions_ > sessions_.size() ? max_sessions_ - sessions_.size() : 0;
  for (const std::string& id : runs_) {
    const auto s = sessions_.find(id);
    if (s == sessions_.end() || s->second->finished()) ++free;
  }
  return static_cast<std::size_t>(std::max(pending, 0L)) < free;
}

std::size_t SessionRegistry::spare_memory() const {
  std::shared_lock lock(m_);
  std::size_t bytes = 0;
  for (const std::string& id : runs_) {
    const auto s = sessions_.find(id);
    if (s != sessions_.end() && s->second->finished()) bytes += s->second->model_memory.bytes();
  }
  return bytes;
}

HttpError SessionRegistry::full() const {
  return HttpError{429, "too_many_sessions",
                   "at most " + std::to_string(max_sessions_) + " sessions", ""};
}

std::vector<long> SessionRegistry::load_locked(int steppers) const {
  std::vector<long> load(static_cast<std::size_t>(steppers), 0);
  for (auto& [id, e] : sessions_)
    if (e->unfinished()) ++load[static_cast<std::size_t>(e->stepper)];
  return load;
}

std::vector<long> SessionRegistry::load(int steppers) const {
  std::shared_lock lock(m_);
  return load_locked(steppers);
}

void SessionRegistry::add(const std::shared_ptr<Entry>& e, int steppers,
                          const std::function<bool(const std::string&)>& forget,
                          const Admit& admit) {
  std::unique_lock lock(m_);
  make_room(forget);
  if (sessions_.size() >= max_sessions_) throw full();
  if (memory_.over()) throw memory_.full(e->model_memory.bytes(), "plant.model");
  e->stepper = admit(load_locked(steppers));
  sessions_[e->id] = e;
  if (e->run) runs_.push_back(e->id);
}

void SessionRegistry::restore(const std::shared_ptr<Entry>& e) {
  if (e->live && e->model_memory.bytes() == 0)
    e->model_memory = memory_.force(api::run_model_bytes(*e->live->scenario().run.plant.compiled));
  std::unique_lock lock(m_);
  sessions_[e->id] = e;
  if (e->run) runs_.push_back(e->id);
}

void SessionRegistry::erase(const std::string& id) {
  std::unique_lock lock(m_);
  const auto it = sessions_.find(id);
  if (it == sessions_.end()) return;
  it->second->model_memory.release();
  sessions_.erase(it);
}

std::vector<std::shared_ptr<Entry>> SessionRegistry::entries(int stepper) const {
  std::vector<std::shared_ptr<Entry>> out;
  std::shared_lock lock(m_);
  for (auto& [id, e] : sessions_)
    if (stepper < 0 || e->stepper == stepper) out.push_back(e);
  return out;
}

void SessionRegistry::each(const std::function<void(Entry&)>& f) const {
  std::shared_lock lock(m_);
  for (auto& [id, e] : sessions_) f(*e);
}

}  // namespace tubeguard::server
