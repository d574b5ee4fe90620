// The one base of every error the api layer raises: what kind of mistake it is, which field of
// the input it is about (a JSON path such as "controller.horizon", or "") and the message without
// that path. A transport maps the kind to its own status in one place (server/errors.cpp).
#pragma once

#include <stdexcept>
#include <string>
#include <utility>

namespace tubeguard::api {

enum class ErrorKind {
  invalid,   // the input is wrong where path() says: it must change (ScenarioError, CsvError)
  limit,     // a bound of what a session may hold would be exceeded (LimitError)
  state,     // the session's state does not allow it now (StateError)
  mismatch,  // stored data no longer fits the session made from it (ReplayError)
};

class Error : public std::runtime_error {
 public:
  ErrorKind kind() const { return kind_; }
  const std::string& path() const { return path_; }
  const std::string& message() const { return message_; }

 protected:
  // what() is `what`: each error keeps the text its callers print, with or without the path.
  Error(ErrorKind kind, std::string path, std::string message, const std::string& what)
      : std::runtime_error(what),
        kind_(kind),
        path_(std::move(path)),
        message_(std::move(message)) {}

 private:
  ErrorKind kind_;
  std::string path_, message_;
};

}  // namespace tubeguard::api
