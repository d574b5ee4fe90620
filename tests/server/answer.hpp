// The answer a server::Reply receives in an in-process test, from whichever thread sends it.
#pragma once

#include <gtest/gtest.h>

#include <chrono>
#include <condition_variable>
#include <mutex>
#include <optional>

#include "server/http.hpp"

namespace tubeguard::server::test {

struct Answer {
  std::mutex m;
  std::condition_variable cv;
  std::optional<Response> response;

  Reply reply() {
    return [this](Response r) {
      std::lock_guard lock(m);
      response = std::move(r);
      cv.notify_all();
    };
  }
  // Waits for it, bounded, so that a lost reply fails the test instead of hanging it: without
  // one, a Response of status 0.
  Response get() {
    std::unique_lock lock(m);
    cv.wait_for(lock, std::chrono::seconds(120), [this] { return response.has_value(); });
    EXPECT_TRUE(response.has_value()) << "no reply came";
    if (response) return *response;
    Response none;
    none.status = 0;
    return none;
  }
};

}  // namespace tubeguard::server::test
