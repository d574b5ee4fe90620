// A connection upgraded to a WebSocket, after Beast's websocket_session: text messages in, one
// answer out for each, in order.
#pragma once

#include <boost/beast/http/message.hpp>
#include <boost/beast/http/string_body.hpp>
#include <boost/beast/websocket/stream.hpp>
#include <memory>
#include <optional>
#include <string>

#include "server/connection.hpp"

namespace tubeguard::server::connection {

namespace http = beast::http;
namespace websocket = beast::websocket;

// One request in flight: a message is given to the MessageSocket, and the next one only once
// its answer is written. One more message is read ahead meanwhile, so that pings and a close
// are seen while an answer is awaited; past it the client waits in TCP. A binary message is
// closed with 1008 (policy), one over max_message with 1009 (Beast), invalid UTF-8 in a text
// message with 1007 (Beast); no frame for idle_timeout_s closes it, a ping going out at half.
class WsSession : public Session, public std::enable_shared_from_this<WsSession> {
 public:
  WsSession(tcp::socket socket, http::request<http::string_body> upgrade,
            std::shared_ptr<MessageSocket> handler, const HttpLimits& limits);

  // Answers the upgrade request (101) and starts reading.
  void start();
  // At stop: closed with 1001 (going away) once the answer being written, if any, is out.
  void close() override;

 private:
  void on_accept(beast::error_code ec);
  void read();
  void on_read(beast::error_code ec);
  void next();  // gives the message read ahead on, if none is in flight
  void write(std::string text);
  void on_write(beast::error_code ec);
  void shut(const websocket::close_reason& reason);
  void end();

  websocket::stream<beast::tcp_stream> ws_;
  http::request<http::string_body> upgrade_;  // until the 101 is written
  std::shared_ptr<MessageSocket> handler_;
  const HttpLimits& limits_;
  beast::flat_buffer buffer_;
  std::optional<std::string> ahead_;             // read, not yet given on
  std::string out_;                              // the answer being written
  std::optional<websocket::close_reason> shut_;  // to send once the write is out
  bool open_ = false;                            // the upgrade is answered
  bool reading_ = false;                         // a read is under way
  bool in_flight_ = false;  // a message is given on, its answer not yet written
  bool writing_ = false;    // an answer is being written
  bool closing_ = false;    // a close is asked for or sent: nothing more is read or answered
  bool done_ = false;       // the stream failed or closed
};

}  // namespace tubeguard::server::connection
