#include "server/render_worker.hpp"

namespace tubeguard::server {

RenderWorker::RenderWorker(std::size_t max_pending) : max_pending_(max_pending) {}

RenderWorker::~RenderWorker() { stop(); }

bool RenderWorker::submit(Job job) {
  {
    std::lock_guard lock(m_);
    if (stopping_ || jobs_.size() >= max_pending_) return false;
    jobs_.push_back(std::move(job));
    // Started on first use: a server that never plots never makes a GL context.
    if (!thread_.joinable()) thread_ = std::thread([this] { run(); });
  }
  cv_.notify_one();
  return true;
}

void RenderWorker::stop() {
  {
    std::lock_guard lock(m_);
    stopping_ = true;
  }
  cv_.notify_all();
  if (thread_.joinable()) thread_.join();
}

void RenderWorker::run() {
  std::unique_ptr<render::Renderer> renderer;
  std::string error;
  for (;;) {
    Job job;
    {
      std::unique_lock lock(m_);
      cv_.wait(lock, [this] { return stopping_ || !jobs_.empty(); });
      if (jobs_.empty()) return;
      job = std::move(jobs_.front());
      jobs_.pop_front();
      if (stopping_) {
        lock.unlock();
        try {
          job(nullptr, "the server is shutting down");
        } catch (...) {
        }
        continue;
      }
    }
    if (!renderer && error.empty()) {
      try {
        renderer = std::make_unique<render::Renderer>();
      } catch (const std::exception& e) {
        error = e.what();  // kept: the cause (a missing font, no GL) does not go away
      }
    }
    // A job answers its own client; one that throws must not end the thread (and with it the
    // process): the next plots still get drawn.
    try {
      job(renderer.get(), error);
    } catch (...) {
    }
  }
}

}  // namespace tubeguard::server
