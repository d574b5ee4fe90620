#include "server/model_memory.hpp"

#include <chrono>

namespace tubeguard::server {

ModelMemory::Lease& ModelMemory::Lease::operator=(Lease&& o) noexcept {
  if (this != &o) {
    release();
    owner_ = o.owner_;
    bytes_ = o.bytes_;
    o.owner_ = nullptr;
  }
  return *this;
}

void ModelMemory::Lease::release() {
  if (owner_) owner_->give_back(bytes_);
  owner_ = nullptr;
}

std::optional<ModelMemory::Lease> ModelMemory::take(std::size_t bytes, std::size_t spare) {
  std::lock_guard lock(m_);
  if (bytes > limit_ || held_ + bytes > limit_ + spare) return std::nullopt;
  held_ += bytes;
  return Lease(this, bytes);
}

ModelMemory::Lease ModelMemory::force(std::size_t bytes) {
  std::lock_guard lock(m_);
  held_ += bytes;
  return {this, bytes};
}

std::optional<ModelMemory::Lease> ModelMemory::wait(std::size_t bytes,
                                                    const std::atomic<bool>& stop) {
  std::unique_lock lock(m_);
  if (bytes > limit_) return std::nullopt;
  while (held_ + bytes > limit_) {
    if (stop.load()) return std::nullopt;
    freed_.wait_for(lock, std::chrono::milliseconds(100));
  }
  held_ += bytes;
  return Lease(this, bytes);
}

void ModelMemory::give_back(std::size_t bytes) {
  {
    std::lock_guard lock(m_);
    held_ -= bytes;
  }
  freed_.notify_all();
}

bool ModelMemory::over() const {
  std::lock_guard lock(m_);
  return held_ > limit_;
}

std::size_t ModelMemory::held() const {
  std::lock_guard lock(m_);
  return held_;
}

HttpError ModelMemory::full(std::size_t bytes, const std::string& path) const {
  const std::size_t now = held();
  return HttpError{429, "model_memory",
                   path + " needs " + std::to_string(bytes) + " bytes of model memory; " +
                       std::to_string(now) + " of the server's " + std::to_string(limit_) +
                       " (--max-model-memory) are held by its sessions, runs, campaign and model "
                       "checks",
                   path};
}

}  // namespace tubeguard::server
