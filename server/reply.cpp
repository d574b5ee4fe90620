// Every answer of the service: counted under its route, and the error body.
#include "server/reply.hpp"

#include <mutex>

#include "server/log.hpp"

namespace tubeguard::server {

namespace {

// At most this many "request failed" lines a second: a client that finds a fault cannot flood
// the journal with it.
class ErrorLogLimiter {
 public:
  bool allow(long& suppressed) {
    std::lock_guard lock(m_);
    const double now = now_s();
    if (now - window_ >= 1.0) {
      window_ = now;
      count_ = 0;
    }
    if (++count_ > kPerSecond) {
      ++suppressed_;
      return false;
    }
    suppressed = suppressed_;
    suppressed_ = 0;
    return true;
  }

 private:
  static constexpr int kPerSecond = 10;
  std::mutex m_;
  double window_ = 0.0;
  int count_ = 0;
  long suppressed_ = 0;
};

ErrorLogLimiter& error_log_limiter() {
  static ErrorLogLimiter limiter;
  return limiter;
}

}  // namespace

void Responder::send(Response r) const {
  metrics_->request(label_, r.status);
  reply_(std::move(r));
}

void Responder::json(int status, const nlohmann::json& body) const {
  Response r;
  r.status = status;
  r.body = text(body);
  send(std::move(r));
}

void Responder::error(int status, const char* code, const std::string& message,
                      const std::string& path) const {
  // Server faults are errors; a client's mistakes only interest whoever debugs the client.
  long suppressed = 0;
  if ((status >= 500 && error_log_limiter().allow(suppressed)) ||
      (status < 500 && log::enabled(log::Level::debug))) {
    nlohmann::json f = {{"route", label_}, {"status", status}, {"code", code}, {"error", message}};
    if (!session_.empty()) f["session"] = session_;
    if (suppressed > 0) f["suppressed"] = suppressed;
    log::write(status >= 500 ? log::Level::error : log::Level::debug,
               status >= 500 ? "request failed" : "request rejected", f);
  }
  Response r;
  r.status = status;
  r.body = error_body(code, message, path);
  send(std::move(r));
}

void Responder::error(const HttpError& e) const { error(e.status, e.code, e.message, e.path); }

void Responder::fail(const std::exception_ptr& thrown) const {
  const HttpError e = http_error(thrown);
  Responder with_headers = *this;
  with_headers.reply_ = [reply = reply_, headers = e.headers,
                         close = e.status >= 500 &&
                                 std::string_view(e.code) == "internal"](Response r) {
    for (auto& h : headers) r.headers.push_back(h);
    r.close = close;
    reply(std::move(r));
  };
  with_headers.error(e.status, e.code, echo(e.message), e.path.empty() ? "" : echo(e.path));
}

}  // namespace tubeguard::server
