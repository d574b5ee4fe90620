// The handlers of the route table, one class per topic, each made with references to only the
// collaborators it uses; one member function per row (routes.cpp builds the table from them).
// They answer through the Call (which counts each reply in the metrics); what they throw is
// answered by the router as one error reply.
#pragma once

#include <atomic>
#include <exception>
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "server/entry.hpp"
#include "server/external.hpp"
#include "server/registry.hpp"
#include "server/render_worker.hpp"
#include "server/reply.hpp"
#include "server/session_store.hpp"
#include "server/stepper_pool.hpp"

namespace tubeguard::server {

class CampaignQueue;
class ExternalHandlers;
struct ServiceOptions;

// GET /v1/health, /metrics and /v1/openapi.yaml (routes.cpp, metrics.cpp).
class ServiceHandlers {
 public:
  ServiceHandlers(const SessionRegistry& registry, Metrics& metrics, int steppers,
                  const std::atomic<std::size_t>& streams,
                  const std::atomic<std::size_t>& websockets)
      : registry_(registry),
        metrics_(metrics),
        steppers_(steppers),
        streams_(streams),
        websockets_(websockets) {}
  void health(Call& c);
  void metrics(Call& c);
  void openapi(Call& c);

 private:
  const SessionRegistry& registry_;
  Metrics& metrics_;
  int steppers_;
  const std::atomic<std::size_t>& streams_;
  const std::atomic<std::size_t>& websockets_;
};

// Sessions and runs: creating, listing, reading and deleting them, and their commands, which run
// on the session's stepper between two steps (session_routes.cpp).
class SessionHandlers {
 public:
  SessionHandlers(SessionRegistry& registry, StepperPool& steppers, SessionStore& store,
                  const SessionFactory& factory, const ServiceOptions& options)
      : registry_(registry),
        steppers_(steppers),
        store_(store),
        factory_(factory),
        options_(options) {}

  // Checks the document here (what is wrong with it thrown, as api::ScenarioError) and makes the
  // session on the stepper it goes to: its LiveSession (and the controller's Ipopt objects), its
  // place in the registry (429 when full) and its row, in that stepper's round. `made` gets it
  // once it is in the registry and its row committed; `failed` what went wrong after this
  // returned. With `run_reply`, a run to completion answered through it; `keep` false: not
  // stored.
  using Made = std::function<void(const std::shared_ptr<Entry>& e)>;
  using Failed = std::function<void(const std::exception_ptr& error)>;
  void create(const nlohmann::json& doc, std::optional<Reply> run_reply, bool keep, Made made,
              Failed failed);

  void create_run(Call& c);
  void list_sessions(Call& c);
  void create_session(Call& c);
  void get_session(Call& c);
  void delete_session(Call& c);
  void list_commands(Call& c);
  void command(Call& c);
  void result(Call& c);
  void alarms(Call& c);

 private:
  using Round = SessionStore::Round;
  // On the stepper: the rest of create().
  // `memory`: its share of the model memory, which the entry keeps.
  friend class Service;
  ExternalHandlers* external_ = nullptr;  // starts the Modbus clients (set by the Service)
  void make(Round& round, const std::string& id, int stepper, api::Scenario scenario,
            ModelMemory::Lease memory, const nlohmann::json& doc, std::optional<Reply> run_reply,
            bool keep, const Made& made, const Failed& failed);
  // On the stepper. `key`: its Idempotency-Key, or empty.
  void run_command(Round& round, const std::shared_ptr<Entry>& e, const nlohmann::json& cmd,
                   const std::string& key, const Responder& reply);
  void apply_command(Round& round, const std::shared_ptr<Entry>& e,
                     std::unique_lock<std::mutex>& lock, const nlohmann::json& cmd,
                     const std::string& key, const Responder& reply);
  bool keep_command(Round& round, Entry& e, std::unique_lock<std::mutex>& lock,
                    const nlohmann::json& answer, long k, const nlohmann::json& cmd,
                    const std::string& key, const Responder& reply);
  // Answers a command whose key applied one before with that one's answer, once committed;
  // false if the key is not known. Under e->m.
  static bool repeat(Round& round, const std::shared_ptr<Entry>& e, const nlohmann::json& cmd,
                     const std::string& key, const Responder& reply);
  void answer_on_commit(Round& round, const std::shared_ptr<Entry>& e, const Responder& reply,
                        const nlohmann::json& answer, bool step);

  SessionRegistry& registry_;
  StepperPool& steppers_;
  SessionStore& store_;
  const SessionFactory& factory_;
  const ServiceOptions& options_;
};

// GET /v1/sessions/{id}/stream, and /ws: an external session's exchanges over a WebSocket, each
// text message one request to `exchange`, answered {"status": N, ...its body} (streams.cpp).
class StreamHandlers {
 public:
  StreamHandlers(const ServiceOptions& options, std::shared_ptr<std::atomic<std::size_t>> open,
                 ExternalExchange& exchange,
                 std::shared_ptr<std::atomic<std::size_t>> sockets =
                     std::make_shared<std::atomic<std::size_t>>(0))
      : options_(options),
        open_(std::move(open)),
        exchange_(exchange),
        sockets_(std::move(sockets)) {}
  void stream(Call& c);
  void websocket(Call& c);

 private:
  const ServiceOptions& options_;
  // Open streams and WebSockets; shared with each one's close callback, which may run after the
  // service is gone (a connection outliving it at exit).
  std::shared_ptr<std::atomic<std::size_t>> open_;
  ExternalExchange& exchange_;
  std::shared_ptr<std::atomic<std::size_t>> sockets_;
};

// What a session has produced: its samples, as JSON or CSV, and its plot (output_routes.cpp).
class OutputHandlers {
 public:
  explicit OutputHandlers(RenderWorker& renderer) : renderer_(renderer) {}
  void samples(Call& c);
  void plot(Call& c);

 private:
  RenderWorker& renderer_;
};

// Campaigns: each a call into the CampaignQueue, which runs them (campaign_routes.cpp).
class CampaignHandlers {
 public:
  explicit CampaignHandlers(CampaignQueue& campaigns) : campaigns_(campaigns) {}
  void list_campaigns(Call& c);
  void create_campaign(Call& c);
  void get_campaign(Call& c);
  void delete_campaign(Call& c);
  void campaign_runs_csv(Call& c);
  void campaign_summary_csv(Call& c);
  void campaign_summary_json(Call& c);
  void campaign_figure(Call& c);

 private:
  CampaignQueue& campaigns_;
};

// External plants' sessions (api/external.hpp): their measurements over HTTP, and the one exchange
// every transport calls; their records (external_routes.cpp).
class ExternalHandlers : public ExternalExchange {
 public:
  ExternalHandlers(SessionRegistry& registry, StepperPool& steppers, SessionStore& store,
                   Metrics& metrics)
      : registry_(registry), steppers_(steppers), store_(store), metrics_(metrics) {}
  void measurements(Call& c);
  void record(Call& c);
  void exchange(const std::string& id, std::string body, ExchangeDone done) override;
  // The exchange of a message already parsed, for session e.
  void exchange(const std::shared_ptr<Entry>& e, nlohmann::json msg, ExchangeDone done);
  // Starts e's Modbus client (plant.external.modbus), once e is in the registry.
  void drive(const std::shared_ptr<Entry>& e);

 private:
  // On e's stepper.
  void run(SessionStore::Round& round, const std::shared_ptr<Entry>& e, const nlohmann::json& msg,
           const ExchangeDone& done);
  api::Record stored_record(Entry& e);
  void settle(SessionStore::Round& round, Entry& e, std::unique_lock<std::mutex>& lock);

  SessionRegistry& registry_;
  StepperPool& steppers_;
  SessionStore& store_;
  Metrics& metrics_;
};

// The built-in models: their list and each document (model_routes.cpp).
class ModelHandlers {
 public:
  explicit ModelHandlers(ModelMemory& memory) : memory_(memory) {}
  void list_models(Call& c);
  void get_model(Call& c);
  // The model checker (api/model_check_json.hpp) on a document or a built-in model, on the I/O
  // thread: bounded by the model document's limits (a few ms for the built-in models). The
  // model's bytes are held in the model memory while it works (429 when they do not fit).
  void check_model(Call& c);

 private:
  ModelMemory& memory_;
};

}  // namespace tubeguard::server
