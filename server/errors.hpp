// How a failed request is answered. Every refusal is an HttpError by the time it is sent:
// the route table and the handlers throw one directly (404, 415, 429, ...), and everything
// else thrown while answering is mapped to one by http_error(), the only place that turns an
// exception into an HTTP status.
#pragma once

#include <exception>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace tubeguard::server {

struct HttpError {
  int status;
  const char* code;     // the error body's "code"
  std::string message;  // without the path
  std::string path;     // the JSON path of the field at fault, or "" (null in the body)
  std::vector<std::pair<std::string, std::string>> headers = {};
};

// HttpError as thrown; api::Error by its kind (invalid 422, limit 409, state 409 "conflict",
// a stored log that no longer fits 500); render::RenderError 422 at its field; anything else
// 500 "internal" with what().
HttpError http_error(const std::exception_ptr& error);

// The body of every refusal, {"error":{"code","message","path"}} (path null when empty); text
// that is not UTF-8 becomes U+FFFD.
std::string error_body(std::string_view code, std::string_view message, std::string_view path = {});

}  // namespace tubeguard::server
