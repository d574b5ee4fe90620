// The model memory the service holds for its clients, bounded by --max-model-memory: the bytes
// (api::run_model_bytes) of every session and run in the registry and every one being made, of
// every model check under way and of the current campaign's runs. Each holder keeps a Lease, which
// gives its share back when it goes: a creation that fails, a deleted session, an evicted run, a
// check answered, a campaign run ended.
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstddef>
#include <mutex>
#include <optional>
#include <string>

#include "server/errors.hpp"

namespace tubeguard::server {

class ModelMemory {
 public:
  explicit ModelMemory(std::size_t limit) : limit_(limit) {}
  ModelMemory(const ModelMemory&) = delete;
  ModelMemory& operator=(const ModelMemory&) = delete;

  class Lease {
   public:
    Lease() = default;
    Lease(Lease&& o) noexcept : owner_(o.owner_), bytes_(o.bytes_) { o.owner_ = nullptr; }
    Lease& operator=(Lease&& o) noexcept;
    Lease(const Lease&) = delete;
    Lease& operator=(const Lease&) = delete;
    ~Lease() { release(); }
    void release();  // now rather than at its end (once)
    std::size_t bytes() const { return owner_ ? bytes_ : 0; }

   private:
    friend class ModelMemory;
    Lease(ModelMemory* owner, std::size_t bytes) : owner_(owner), bytes_(bytes) {}
    ModelMemory* owner_ = nullptr;
    std::size_t bytes_ = 0;
  };

  // A share of `bytes` if they fit beside the held ones, `spare` over the limit allowed: the
  // registry's finished runs, which it evicts to make room before it admits the session (and
  // refuses it if the held bytes are still over the limit then).
  std::optional<Lease> take(std::size_t bytes, std::size_t spare = 0);
  // Without the bound: the sessions brought back at start, as the registry takes them.
  Lease force(std::size_t bytes);
  // Waits until `bytes` fit (a campaign's run); nullopt once `stop` is set (checked every 100 ms)
  // or if they never can (more than the limit).
  std::optional<Lease> wait(std::size_t bytes, const std::atomic<bool>& stop);
  bool over() const;
  std::size_t held() const;
  std::size_t limit() const { return limit_; }
  // The 429 of a share that does not fit, at `path` (the model's field).
  HttpError full(std::size_t bytes, const std::string& path) const;

 private:
  void give_back(std::size_t bytes);

  const std::size_t limit_;
  mutable std::mutex m_;
  std::condition_variable freed_;
  std::size_t held_ = 0;
};

}  // namespace tubeguard::server
