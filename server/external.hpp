// The exchange of an external session (api/external.hpp): one measurement in, the input to apply
// out, the same for every transport (HTTP, WebSocket, the Modbus client).
#pragma once

#include <functional>
#include <string>

namespace tubeguard::server {

// The HTTP status and the answer body (JSON text): 200 with {k, u, alarm, statistic, response,
// missed}, else an error body {"error": {...}}.
using ExchangeDone = std::function<void(int status, std::string body)>;

class ExternalExchange {
 public:
  virtual ~ExternalExchange() = default;
  // Runs one exchange of session `id`: `body` is the request ({k, y, x_true?}) as JSON text.
  // `done` is called exactly once, from whichever thread finishes (the session's stepper once
  // the step is stored, or the caller's for a request refused at once).
  virtual void exchange(const std::string& id, std::string body, ExchangeDone done) = 0;
};

}  // namespace tubeguard::server
