// The one mapping of exceptions to HTTP statuses.
#include "server/errors.hpp"

#include <nlohmann/json.hpp>

#include "api/error.hpp"
#include "render/figure.hpp"

namespace tubeguard::server {

std::string error_body(std::string_view code, std::string_view message, std::string_view path) {
  const nlohmann::json body = {
      {"error",
       {{"code", code},
        {"message", message},
        {"path", path.empty() ? nlohmann::json(nullptr) : nlohmann::json(path)}}}};
  return body.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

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

}  // namespace tubeguard::server
