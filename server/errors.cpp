// Every error answer: the one mapping of exceptions to HTTP statuses, and the error body.
#include "server/errors.hpp"

#include <mutex>

#include "api/error.hpp"
#include "render/figure.hpp"
#include "server/log.hpp"
#include "server/service.hpp"
#include "server/service_parts.hpp"

namespace tubeguard::server {

using nlohmann::json;

HttpError http_error(const std::exception_ptr& error) {
  try {
    std::rethrow_exception(error);
  } catch (const HttpError& e) {
    return e;
  } catch (const api::Error& e) {
    switch (e.kind()) {
      case api::ErrorKind::invalid:
        return {422, "invalid", e.message(), e.path()};
      case api::ErrorKind::limit:
        return {409, "limit", e.message(), e.path()};
      case api::ErrorKind::state:
        return {409, "conflict", e.message(), e.path()};
      case api::ErrorKind::mismatch:
        break;  // the server's own data is at fault, not the request
    }
    return {500, "internal", e.what(), ""};
  } catch (const render::RenderError& e) {
    return {422, "invalid", e.message(), e.field()};
  } catch (const std::exception& e) {
    return {500, "internal", e.what(), ""};
  } catch (...) {
    return {500, "internal", "unknown error", ""};
  }
}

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

void Service::reply_json(const Reply& reply, int status, const json& body,
                         const std::string& route) {
  Response r;
  r.status = status;
  r.body = text(body);
  metrics_->request(route, status);
  reply(std::move(r));
}

void Service::reply_error(const Reply& reply, int status, const char* code,
                          const std::string& message, const std::string& path,
                          const std::string& route, const std::string& session) {
  // Server faults are errors; a client's mistakes only interest whoever debugs the client.
  long suppressed = 0;
  if ((status >= 500 && error_log_limiter().allow(suppressed)) ||
      (status < 500 && log::enabled(log::Level::debug))) {
    json f = {{"route", route}, {"status", status}, {"code", code}, {"error", message}};
    if (!session.empty()) f["session"] = session;
    if (suppressed > 0) f["suppressed"] = suppressed;
    log::write(status >= 500 ? log::Level::error : log::Level::debug,
               status >= 500 ? "request failed" : "request rejected", f);
  }
  reply_json(reply, status,
             {{"error",
               {{"code", code},
                {"message", message},
                {"path", path.empty() ? json(nullptr) : json(path)}}}},
             route);
}

void Service::reply_error(const Reply& reply, const HttpError& error, const std::string& route,
                          const std::string& session) {
  reply_error(reply, error.status, error.code, error.message, error.path, route, session);
}

}  // namespace tubeguard::server
