// The service's random ids: a session's, a campaign's ("c" and these), a temporary folder's.
#pragma once

#include <cstdio>
#include <mutex>
#include <random>
#include <string>

namespace tubeguard::server {

// 16 hex digits, random.
inline std::string new_id() {
  static std::mutex m;
  static std::mt19937_64 rng{std::random_device{}()};
  const std::lock_guard lock(m);
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(rng()));
  return buf;
}

}  // namespace tubeguard::server
