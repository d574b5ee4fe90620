#include "harness.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <poll.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <boost/asio/connect.hpp>
#include <boost/beast/http.hpp>
#include <cctype>
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>

namespace tubeguard::test {

namespace beast = boost::beast;
namespace http = beast::http;
namespace net = boost::asio;
using tcp = net::ip::tcp;

namespace {

std::vector<char*> argv_of(std::vector<std::string>& args) {
  std::vector<char*> v;
  for (auto& a : args) v.push_back(a.data());
  v.push_back(nullptr);
  return v;
}

// waitpid with a deadline (the child is ours, so polling is fine).
std::optional<int> wait_deadline(pid_t pid, std::chrono::milliseconds timeout) {
  const auto deadline = Clock::now() + timeout;
  for (;;) {
    int status = 0;
    const pid_t r = waitpid(pid, &status, WNOHANG);
    if (r == pid) return status;
    if (r < 0 && errno != EINTR) return std::nullopt;
    if (Clock::now() >= deadline) return std::nullopt;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
}

int remaining_ms(Clock::time_point deadline) {
  const auto left =
      std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now()).count();
  return left < 0 ? 0 : static_cast<int>(left);
}

bool send_all(int fd, const std::string& bytes) {
  std::size_t off = 0;
  while (off < bytes.size()) {
    const ssize_t n = ::send(fd, bytes.data() + off, bytes.size() - off, MSG_NOSIGNAL);
    if (n < 0) {
      if (errno == EINTR) continue;
      return false;
    }
    off += static_cast<std::size_t>(n);
  }
  return true;
}

}  // namespace

int connect_loopback(unsigned short port) {
  const int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return -1;
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(port);
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
    ::close(fd);
    return -1;
  }
  return fd;
}

// ---- ServerProcess --------------------------------------------------------------------------

ServerProcess::~ServerProcess() { stop(); }

bool ServerProcess::start(const std::vector<std::string>& args, std::chrono::milliseconds timeout) {
  int pipefd[2];
  if (pipe2(pipefd, O_CLOEXEC) != 0) return false;
  std::vector<std::string> full = {TUBEGUARD_BIN, "serve"};
  full.insert(full.end(), args.begin(), args.end());
  auto argv = argv_of(full);
  // Without systemd's STATE_DIRECTORY, whatever the test runner's environment holds: a server
  // keeps sessions only where its test says (--state-dir), so tests cannot see each other's.
  std::vector<std::string> env_text;
  for (char** e = environ; *e; ++e)
    if (std::strncmp(*e, "STATE_DIRECTORY=", 16) != 0) env_text.emplace_back(*e);
  auto envp = argv_of(env_text);
  // fork + exec rather than posix_spawn, for PR_SET_PDEATHSIG: a server outlives no test
  // process, even one that crashes (the signal follows the forking thread: start servers from
  // the test thread). Only async-signal-safe calls between fork and exec.
  const pid_t parent = ::getpid();
  pid_ = ::fork();
  if (pid_ == 0) {
    ::prctl(PR_SET_PDEATHSIG, SIGKILL);
    if (::getppid() != parent) ::_exit(127);
    ::dup2(pipefd[1], STDERR_FILENO);
    const int devnull = ::open("/dev/null", O_WRONLY);
    if (devnull >= 0) ::dup2(devnull, STDOUT_FILENO);
    ::execve(TUBEGUARD_BIN, argv.data(), envp.data());
    ::_exit(127);
  }
  ::close(pipefd[1]);
  if (pid_ < 0) {
    ::close(pipefd[0]);
    pid_ = -1;
    err_ = std::string("fork: ") + std::strerror(errno);
    return false;
  }
  err_fd_ = pipefd[0];
  drainer_ = std::thread([this] { drain(); });

  // The "listening on URL" event, in either log format.
  static const std::string listening = "listening on http://127.0.0.1:";
  const auto deadline = Clock::now() + timeout;
  while (Clock::now() < deadline) {
    {
      std::lock_guard lock(m_);
      if (const auto at = err_.find(listening); at != std::string::npos) {
        const std::size_t digits = at + listening.size();
        std::size_t end = digits;
        while (end < err_.size() && std::isdigit(static_cast<unsigned char>(err_[end]))) ++end;
        if (end > digits && end < err_.size()) {  // the whole number has arrived
          port_ = static_cast<unsigned short>(std::stoi(err_.substr(digits, end - digits)));
          return true;
        }
      }
    }
    if (auto st = wait_deadline(pid_, std::chrono::milliseconds(0))) {
      exit_status_ = st;
      return false;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return false;
}

void ServerProcess::drain() {
  char buf[4096];
  for (;;) {
    const ssize_t n = ::read(err_fd_, buf, sizeof buf);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) break;
    std::lock_guard lock(m_);
    err_.append(buf, static_cast<std::size_t>(n));
  }
}

std::string ServerProcess::stderr_text() const {
  std::lock_guard lock(m_);
  return err_;
}

std::optional<int> ServerProcess::wait(std::chrono::milliseconds timeout) {
  if (exit_status_) return exit_status_;
  if (pid_ <= 0) return std::nullopt;
  exit_status_ = wait_deadline(pid_, timeout);
  return exit_status_;
}

std::optional<int> ServerProcess::signal_and_wait(int sig, std::chrono::milliseconds timeout) {
  if (exit_status_) return exit_status_;
  if (pid_ <= 0) return std::nullopt;
  ::kill(pid_, sig);
  return wait(timeout);
}

void ServerProcess::stop() {
  if (pid_ > 0 && !exit_status_) {
    if (!signal_and_wait(SIGTERM, std::chrono::seconds(2))) {
      ::kill(pid_, SIGKILL);
      exit_status_ = wait_deadline(pid_, std::chrono::seconds(5));
    }
  }
  if (drainer_.joinable()) drainer_.join();  // the pipe closes with the child
  if (err_fd_ >= 0) ::close(err_fd_);
  err_fd_ = -1;
}

std::optional<int> run_binary(const std::vector<std::string>& args,
                              std::chrono::milliseconds timeout, std::string* err) {
  ServerProcess p;
  // Reuse the spawning and draining; a process that never listens just times out or exits.
  const bool listening = p.start(args, timeout);
  std::optional<int> st;
  if (listening) {
    st = std::nullopt;  // it started serving: not what the caller expected; report as no exit
  } else {
    st = p.wait(std::chrono::milliseconds(0));
  }
  p.stop();
  if (err) *err = p.stderr_text();
  return st;
}

// ---- HttpResponse / HttpClient --------------------------------------------------------------

std::string HttpResponse::describe() const {
  std::string b = body.size() > 600 ? body.substr(0, 600) + "..." : body;
  return "status " + std::to_string(status) + ", body " + b;
}

HttpClient::~HttpClient() {
  if (stream_) {
    beast::error_code ec;
    stream_->socket().shutdown(tcp::socket::shutdown_both, ec);
  }
}

bool HttpClient::connect(std::string& error) {
  stream_ = std::make_unique<beast::tcp_stream>(ioc_);
  buffer_.clear();
  beast::error_code ec;
  stream_->socket().connect(tcp::endpoint(net::ip::make_address("127.0.0.1"), port_), ec);
  if (ec) {
    error = "connect: " + ec.message();
    stream_.reset();
    return false;
  }
  return true;
}

HttpResponse HttpClient::request(const std::string& method, const std::string& target,
                                 const std::string& body, const std::string& content_type,
                                 const std::vector<std::pair<std::string, std::string>>& headers,
                                 std::chrono::milliseconds timeout) {
  http::request<http::string_body> req;
  req.method_string(method);
  req.target(target);
  req.version(11);
  req.set(http::field::host, "127.0.0.1:" + std::to_string(port_));
  req.keep_alive(true);
  if (!token_.empty()) req.set(http::field::authorization, "Bearer " + token_);
  if (!content_type.empty()) req.set(http::field::content_type, content_type);
  for (auto& [k, v] : headers) req.set(k, v);
  req.body() = body;
  if (!body.empty() || method == "POST" || method == "PUT") req.prepare_payload();

  HttpResponse out;
  // One retry on a fresh connection: the server may have closed the kept-alive one.
  for (int attempt = 0; attempt < 2; ++attempt) {
    const bool fresh = !stream_;
    std::string error;
    if (!stream_ && !connect(error)) {
      out.status = 0;
      out.body = error;
      return out;
    }
    beast::error_code result_ec;
    http::response_parser<http::string_body> parser;
    parser.body_limit(256u << 20);
    parser.header_limit(64 * 1024);
    stream_->expires_after(timeout);
    http::async_write(*stream_, req, [&](beast::error_code ec, std::size_t) {
      if (ec) {
        result_ec = ec;
        return;
      }
      http::async_read(*stream_, buffer_, parser,
                       [&](beast::error_code ec2, std::size_t) { result_ec = ec2; });
    });
    ioc_.restart();
    ioc_.run();
    if (result_ec) {
      stream_.reset();
      if (!fresh && result_ec != beast::error::timeout) continue;  // stale keep-alive socket
      out.status = 0;
      out.body = "transport error: " + result_ec.message();
      return out;
    }
    auto res = parser.release();
    out.status = static_cast<int>(res.result_int());
    for (auto& f : res) {
      std::string name(f.name_string());
      for (auto& c : name) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
      out.headers[name] = std::string(f.value());
    }
    out.body = std::move(res.body());
    if (!res.keep_alive()) stream_.reset();
    return out;
  }
  return out;
}

// ---- Raw sockets ----------------------------------------------------------------------------

std::string raw_exchange(unsigned short port, const std::string& bytes,
                         std::chrono::milliseconds timeout) {
  const int fd = connect_loopback(port);
  if (fd < 0) return "";
  const auto deadline = Clock::now() + timeout;
  std::string out;
  // Write on a thread and read here, so that a server that answers before the whole request
  // is sent (413) is read while we are still writing.
  std::thread writer([fd, &bytes] {
    send_all(fd, bytes);
    ::shutdown(fd, SHUT_WR);
  });
  char buf[65536];
  for (;;) {
    pollfd p{fd, POLLIN, 0};
    const int r = ::poll(&p, 1, remaining_ms(deadline));
    if (r <= 0) break;
    const ssize_t n = ::recv(fd, buf, sizeof buf, 0);
    if (n <= 0) break;
    out.append(buf, static_cast<std::size_t>(n));
  }
  ::shutdown(fd, SHUT_RDWR);  // unblocks the writer if the server stopped reading
  writer.join();
  ::close(fd);
  return out;
}

int raw_status(const std::string& raw) {
  // "HTTP/1.x NNN ..."
  if (raw.size() < 13 || raw.compare(0, 7, "HTTP/1.") != 0 || (raw[7] != '0' && raw[7] != '1') ||
      raw[8] != ' ' || raw[12] != ' ')
    return 0;
  for (int i = 9; i < 12; ++i)
    if (!std::isdigit(static_cast<unsigned char>(raw[i]))) return 0;
  return std::stoi(raw.substr(9, 3));
}

// ---- SseReader ------------------------------------------------------------------------------

SseReader::~SseReader() {
  if (fd_ >= 0) ::close(fd_);
}

int SseReader::open(unsigned short port, const std::string& target, const std::string& token,
                    std::chrono::milliseconds timeout) {
  fd_ = connect_loopback(port);
  if (fd_ < 0) return 0;
  std::string req =
      "GET " + target + " HTTP/1.1\r\nHost: 127.0.0.1\r\nAccept: text/event-stream\r\n";
  if (!token.empty()) req += "Authorization: Bearer " + token + "\r\n";
  req += "\r\n";
  if (!send_all(fd_, req)) return 0;
  const auto deadline = Clock::now() + timeout;
  std::size_t end;
  while ((end = buf_.find("\r\n\r\n")) == std::string::npos)
    if (!fill(deadline)) return 0;
  head_ = buf_.substr(0, end + 4);
  buf_.erase(0, end + 4);
  return raw_status(head_);
}

bool SseReader::fill(Clock::time_point deadline) {
  if (eof_ || fd_ < 0) return false;
  pollfd p{fd_, POLLIN, 0};
  const int r = ::poll(&p, 1, remaining_ms(deadline));
  if (r <= 0) return false;
  char buf[65536];
  const ssize_t n = ::recv(fd_, buf, sizeof buf, 0);
  if (n <= 0) {
    eof_ = true;
    return false;
  }
  buf_.append(buf, static_cast<std::size_t>(n));
  return true;
}

std::optional<SseEvent> SseReader::parse_one() {
  for (;;) {
    const std::size_t end = buf_.find("\n\n");
    if (end == std::string::npos) return std::nullopt;
    const std::string block = buf_.substr(0, end);
    buf_.erase(0, end + 2);
    SseEvent ev;
    bool any = false;
    std::istringstream lines(block);
    std::string line;
    while (std::getline(lines, line)) {
      if (line.empty() || line[0] == ':') continue;  // comment (": ping")
      const auto colon = line.find(':');
      const std::string field = line.substr(0, colon);
      std::string value = colon == std::string::npos ? "" : line.substr(colon + 1);
      if (!value.empty() && value[0] == ' ') value.erase(0, 1);
      if (field == "event") ev.event = value, any = true;
      if (field == "data") ev.data += (ev.data.empty() ? "" : "\n") + value, any = true;
    }
    if (!any) continue;
    if (ev.event.empty()) ev.event = "message";
    seen_.push_back(ev);
    return ev;
  }
}

std::optional<SseEvent> SseReader::next(std::chrono::milliseconds timeout) {
  const auto deadline = Clock::now() + timeout;
  for (;;) {
    if (auto ev = parse_one()) return ev;
    if (!fill(deadline)) return std::nullopt;
  }
}

std::optional<SseEvent> SseReader::until(const std::string& name,
                                         std::chrono::milliseconds timeout) {
  const auto deadline = Clock::now() + timeout;
  for (;;) {
    auto ev = next(std::chrono::milliseconds(remaining_ms(deadline)));
    if (!ev) return std::nullopt;
    if (ev->event == name) return ev;
  }
}

bool SseReader::wait_end(std::chrono::milliseconds timeout) {
  const auto deadline = Clock::now() + timeout;
  while (!eof_) {
    if (!fill(deadline) && !eof_) return false;
  }
  while (parse_one()) {
  }
  return true;
}

// ---- Files ----------------------------------------------------------------------------------

TempDir::TempDir() {
  std::string tmpl = (std::filesystem::temp_directory_path() / "tubeguard-srv-XXXXXX").string();
  if (!mkdtemp(tmpl.data())) throw std::runtime_error("mkdtemp failed");
  path_ = tmpl;
}

TempDir::~TempDir() {
  std::error_code ec;
  std::filesystem::remove_all(path_, ec);
}

std::string read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

void write_file(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out << text;
}

int shell(const std::string& command) {
  const int st = std::system(command.c_str());
  if (st == -1 || !WIFEXITED(st)) return -1;
  return WEXITSTATUS(st);
}

std::string shell_quote(const std::string& s) {
  std::string out = "'";
  for (char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

CliRun run_cli(const json& doc, const TempDir& dir, const std::string& stem) {
  const std::string doc_path = dir.file(stem + ".json");
  const std::string csv_path = dir.file(stem + ".samples.csv");
  const std::string result_path = dir.file(stem + ".result.json");
  write_file(doc_path, doc.dump(2));
  CliRun r;
  r.exit_code =
      shell(shell_quote(TUBEGUARD_BIN) + " run " + shell_quote(doc_path) + " --quiet --samples " +
            shell_quote(csv_path) + " > " + shell_quote(result_path) + " 2>/dev/null");
  r.result = json::parse(read_file(result_path), nullptr, false);
  r.samples_csv = read_file(csv_path);
  return r;
}

}  // namespace tubeguard::test
