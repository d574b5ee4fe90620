// A client socket to a port on loopback, for the targets that fuzz the server over TCP.
#pragma once

#include <netinet/in.h>
#include <sys/socket.h>

#include <cerrno>
#include <cstdint>
#include <cstring>

#include "tests/fuzz/fuzz.hpp"

namespace tubeguard::fuzz {

// Connected to 127.0.0.1:port from a source address that turns over 127.0.0.2..127.0.0.251.
// A client that closes first leaves its port in TIME_WAIT for a minute: at the hundreds of
// connections a second that fuzzing makes, one source address runs out of ports in a long run.
inline int connect_loopback(std::uint16_t port) {
  static unsigned turn = 0;
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  require(fd >= 0, "a client socket opens", std::strerror(errno));
  const int one = 1;
  (void)::setsockopt(fd, IPPROTO_IP, IP_BIND_ADDRESS_NO_PORT, &one, sizeof one);
  sockaddr_in from{};
  from.sin_family = AF_INET;
  from.sin_addr.s_addr = htonl(INADDR_LOOPBACK + 1 + (turn++ % 250));
  require(::bind(fd, reinterpret_cast<sockaddr*>(&from), sizeof from) == 0,
          "the client binds a loopback address", std::strerror(errno));
  sockaddr_in to{};
  to.sin_family = AF_INET;
  to.sin_port = htons(port);
  to.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  const int connected = ::connect(fd, reinterpret_cast<sockaddr*>(&to), sizeof to);
  require(connected == 0, "the client connects", connected == 0 ? "" : std::strerror(errno));
  return fd;
}

}  // namespace tubeguard::fuzz
