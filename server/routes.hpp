// The route table and the dispatch through it: one row per operation of api/openapi.yaml, and
// from the table alone the 404s, the 405s with their Allow, the token check, the query
// parameters each operation takes and the metric labels.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "server/http.hpp"
#include "server/metrics.hpp"
#include "server/registry.hpp"
#include "server/reply.hpp"

namespace tubeguard::server {

class ServiceHandlers;
class SessionHandlers;
class StreamHandlers;
class OutputHandlers;
class CampaignHandlers;
class ModelHandlers;
class ExternalHandlers;

struct Route {
  const char* method;
  const char* pattern;  // segments; {id} is a session's (or a campaign's) id, {name} a model's
  std::function<void(Call&)> handler;
  bool open = false;                   // answered without the token (health checks)
  std::vector<std::string> keys = {};  // query parameters taken
  bool any_keys = false;               // the handler checks the query itself
  bool while_recovering = false;       // served for a session still being brought back
};

// One row per operation of api/openapi.yaml, bound to its handler.
std::vector<Route> route_table(ServiceHandlers& service, SessionHandlers& sessions,
                               StreamHandlers& streams, OutputHandlers& outputs,
                               CampaignHandlers& campaigns, ModelHandlers& models,
                               ExternalHandlers& external);

class Router {
 public:
  Router(std::vector<Route> table, std::string token, const SessionRegistry& registry,
         Metrics& metrics)
      : table_(std::move(table)),
        token_(std::move(token)),
        registry_(registry),
        metrics_(metrics) {}

  // Whatever a handler throws becomes one error reply (a 500 on a connection that is then
  // closed, for a fault of the server's), and a reply is sent exactly once: a request whose
  // reply was never sent (a task dropped at shutdown, a bug) is answered 503 when the last copy
  // of its reply goes.
  void handle(Request req, Reply reply) const;
  // "METHOD /pattern" of every row, in the table's order.
  std::vector<std::string> operations() const {
    std::vector<std::string> out;
    for (const Route& r : table_) out.push_back(std::string(r.method) + ' ' + r.pattern);
    return out;
  }

 private:
  void route(Call& c) const;
  // The row for the request's method, or null; `allow` gets the methods of every row whose
  // pattern matches (empty: no such path).
  const Route* match(Call& c, const std::string& method, std::string& allow) const;
  void check_token(Call& c, const Route* row) const;
  static void take_query(Call& c, const Route& row);

  std::vector<Route> table_;
  std::string token_;
  const SessionRegistry& registry_;
  Metrics& metrics_;
};

}  // namespace tubeguard::server
