// Test harness for the server's integration tests: a `tubeguard serve` child process, a small
// synchronous HTTP/1.1 client on Boost.Beast, a raw-socket client for malformed requests, and
// an incremental Server-Sent-Events reader. Everything talks real HTTP over loopback.
#pragma once

#include <utility>  // before Asio: Boost 1.74's awaitable.hpp misses std::exchange under C++20

#include <sys/types.h>

#include <boost/asio/ip/tcp.hpp>
#include <boost/beast/core/flat_buffer.hpp>
#include <boost/beast/core/tcp_stream.hpp>
#include <chrono>
#include <map>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <thread>
#include <vector>

namespace tubeguard::test {

using nlohmann::json;
using Clock = std::chrono::steady_clock;

// ---- The server process ---------------------------------------------------------------------

class ServerProcess {
 public:
  ServerProcess() = default;
  ServerProcess(const ServerProcess&) = delete;
  ServerProcess& operator=(const ServerProcess&) = delete;
  ~ServerProcess();

  // Starts `tubeguard serve ARGS...` and waits (up to `timeout`) for its "listening on" event.
  // Returns false if the process exited or did not announce a port in time; `stderr_text()`
  // then says why.
  bool start(const std::vector<std::string>& args,
             std::chrono::milliseconds timeout = std::chrono::seconds(20));
  unsigned short port() const { return port_; }
  pid_t pid() const { return pid_; }
  bool running() const { return pid_ > 0 && !exit_status_; }

  // Sends `sig` and waits up to `timeout` for the exit; the exit status (as from waitpid) or
  // nullopt if it did not exit in time.
  std::optional<int> signal_and_wait(int sig, std::chrono::milliseconds timeout);
  // Waits for the process to exit on its own.
  std::optional<int> wait(std::chrono::milliseconds timeout);
  // SIGTERM, then SIGKILL after two seconds. Idempotent.
  void stop();
  std::string stderr_text() const;

 private:
  void drain();  // reads the child's stderr until EOF, on its own thread

  pid_t pid_ = -1;
  int err_fd_ = -1;
  unsigned short port_ = 0;
  std::optional<int> exit_status_;
  mutable std::mutex m_;
  std::string err_;
  std::thread drainer_;
};

// Runs the server binary with ARGS and no port wait; returns its exit status (waitpid form) or
// nullopt if it did not exit within `timeout` (it is then killed).
std::optional<int> run_binary(const std::vector<std::string>& args,
                              std::chrono::milliseconds timeout, std::string* err = nullptr);

// ---- HTTP -----------------------------------------------------------------------------------

struct HttpResponse {
  int status = 0;
  std::map<std::string, std::string> headers;  // lower-case names
  std::string body;

  std::string header(const std::string& lower_name) const {
    auto it = headers.find(lower_name);
    return it == headers.end() ? "" : it->second;
  }
  // The body as JSON; a discarded value if it is not JSON (tests then fail on content).
  json json_body() const { return json::parse(body, nullptr, false); }
  // For failure messages: "status 422, body {...}".
  std::string describe() const;
};

// A synchronous keep-alive client for one server. Reconnects when the server closed the
// connection. Every call has a timeout; a timeout or transport error gives status 0 and the
// error text in the body.
class HttpClient {
 public:
  explicit HttpClient(unsigned short port, std::string token = "")
      : port_(port), token_(std::move(token)) {}
  ~HttpClient();

  HttpResponse request(const std::string& method, const std::string& target,
                       const std::string& body = "", const std::string& content_type = "",
                       const std::vector<std::pair<std::string, std::string>>& headers = {},
                       std::chrono::milliseconds timeout = std::chrono::seconds(30));

  HttpResponse get(const std::string& target,
                   std::chrono::milliseconds timeout = std::chrono::seconds(30)) {
    return request("GET", target, "", "", {}, timeout);
  }
  HttpResponse del(const std::string& target) { return request("DELETE", target); }
  HttpResponse post(const std::string& target, const json& body,
                    std::chrono::milliseconds timeout = std::chrono::seconds(30)) {
    return request("POST", target, body.dump(), "application/json", {}, timeout);
  }
  HttpResponse post_text(const std::string& target, const std::string& body,
                         const std::string& content_type = "application/json") {
    return request("POST", target, body, content_type);
  }
  void set_token(std::string token) { token_ = std::move(token); }

 private:
  bool connect(std::string& error);

  unsigned short port_;
  std::string token_;
  boost::asio::io_context ioc_;
  std::unique_ptr<boost::beast::tcp_stream> stream_;
  boost::beast::flat_buffer buffer_;
};

// A connected loopback socket (close it yourself), or -1.
int connect_loopback(unsigned short port);

// Writes `bytes` to a fresh connection, half-closes unless `keep_open_for_write`, and reads
// until the server closes or `timeout` passes. Returns everything read (the raw response).
std::string raw_exchange(unsigned short port, const std::string& bytes,
                         std::chrono::milliseconds timeout = std::chrono::seconds(10));
// Parses a raw HTTP/1.1 response's status line; 0 if there is none.
int raw_status(const std::string& raw);

// ---- Server-Sent Events ---------------------------------------------------------------------

struct SseEvent {
  std::string event;  // "message" if the event had no "event:" line
  std::string data;
  json json_data() const { return json::parse(data, nullptr, false); }
};

class SseReader {
 public:
  SseReader() = default;
  SseReader(const SseReader&) = delete;
  SseReader& operator=(const SseReader&) = delete;
  ~SseReader();

  // Connects, sends the GET and reads the response head. Returns the HTTP status (0 on error).
  int open(unsigned short port, const std::string& target, const std::string& token = "",
           std::chrono::milliseconds timeout = std::chrono::seconds(10));
  const std::string& head() const { return head_; }
  // The next event, or nullopt on timeout or end of stream (see `ended()`).
  std::optional<SseEvent> next(std::chrono::milliseconds timeout);
  // Reads events until one named `name` arrives; everything read on the way is kept in seen().
  std::optional<SseEvent> until(const std::string& name, std::chrono::milliseconds timeout);
  // Reads until the server closes the stream; true if it did within `timeout`.
  bool wait_end(std::chrono::milliseconds timeout);
  bool ended() const { return eof_; }
  const std::vector<SseEvent>& seen() const { return seen_; }

 private:
  bool fill(Clock::time_point deadline);  // one read; false on timeout or EOF
  std::optional<SseEvent> parse_one();

  int fd_ = -1;
  std::string head_, buf_;
  bool eof_ = false;
  std::vector<SseEvent> seen_;
};

// ---- Files and the CLI ----------------------------------------------------------------------

// A fresh temporary directory, removed (recursively) at destruction.
class TempDir {
 public:
  TempDir();
  ~TempDir();
  const std::string& path() const { return path_; }
  std::string file(const std::string& name) const { return path_ + "/" + name; }

 private:
  std::string path_;
};

std::string read_file(const std::string& path);
void write_file(const std::string& path, const std::string& text);
// Runs a shell command; returns its exit status (0..255), or -1 if it did not exit normally.
int shell(const std::string& command);
std::string shell_quote(const std::string& s);

// `tubeguard run DOC --samples` in `dir`: fills the result JSON and the samples CSV.
struct CliRun {
  int exit_code = -1;
  json result;
  std::string samples_csv;
};
CliRun run_cli(const json& doc, const TempDir& dir, const std::string& stem);

}  // namespace tubeguard::test
