// Renders plots on a thread of its own, so that a slow figure never holds up an I/O thread or
// the stepper. One OpenGL context, made on first use; jobs beyond a small queue are refused
// rather than piled up (the caller answers 503).
#pragma once

#include <condition_variable>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include "render/render.hpp"

namespace tubeguard::server {

class RenderWorker {
 public:
  // The job gets the renderer, or null with the reason it could not be made.
  using Job = std::function<void(render::Renderer* renderer, const std::string& error)>;

  explicit RenderWorker(std::size_t max_pending = 8);
  ~RenderWorker();  // runs the queued jobs' replies with an error, then joins

  // False when the queue is full or the worker is stopping.
  bool submit(Job job);
  void stop();

 private:
  void run();

  std::size_t max_pending_;
  std::mutex m_;
  std::condition_variable cv_;
  std::deque<Job> jobs_;
  bool stopping_ = false;
  std::thread thread_;
};

}  // namespace tubeguard::server
