// Shared by the fuzz targets: how a broken property ends the run (abort, so that libFuzzer
// keeps the input as a crash).
#pragma once

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <string_view>

namespace tubeguard::fuzz {

inline std::string_view text_of(const std::uint8_t* data, std::size_t size) {
  return {reinterpret_cast<const char*>(data), size};
}

[[noreturn]] inline void fail(const char* property, std::string_view detail = {}) {
  std::fprintf(stderr, "fuzz property broken: %s\n", property);
  if (!detail.empty())
    std::fprintf(stderr, "  detail: %.*s\n",
                 static_cast<int>(std::min<std::size_t>(detail.size(), 2000)), detail.data());
  std::abort();
}

inline void require(bool ok, const char* property, std::string_view detail = {}) {
  if (!ok) fail(property, detail);
}

}  // namespace tubeguard::fuzz
