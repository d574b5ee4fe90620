// The detection service: a registry of live sessions, a pool of stepper threads that run every
// engine solve, and the /v1 routes. Each session is pinned to one stepper for its life, so its
// steps and commands run in one order on one thread, as in a solo run, and it is made there too;
// the I/O threads only parse, check documents, look up and serialize.
#pragma once

#include <atomic>
#include <condition_variable>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <shared_mutex>
#include <string>
#include <thread>
#include <vector>

#include "api/live.hpp"
#include "server/campaign_queue.hpp"
#include "server/entry.hpp"
#include "server/errors.hpp"
#include "server/external.hpp"
#include "server/handlers.hpp"
#include "server/http.hpp"
#include "server/metrics.hpp"
#include "server/registry.hpp"
#include "server/render_worker.hpp"
#include "server/routes.hpp"
#include "server/service_options.hpp"
#include "server/session_store.hpp"
#include "server/state.hpp"
#include "server/stepper_pool.hpp"

namespace tubeguard::server {

// The composition of the service's collaborators: the session registry, the state store, the
// stepper pool, the metrics, the renderer, the campaigns and the handlers of the route table,
// each given references to only what it uses. Start-up recovery (recovery.cpp) is its own.
class Service {
 public:
  // With a state_dir, opens its database and brings back the sessions kept there: ended ones
  // before it returns, running ones on their steppers from then on (each restored from its
  // newest checkpoint and replayed to the step it had reached; state "recovering" until then).
  // A damaged or foreign database is moved aside with an error line; a folder that cannot be
  // used throws StoreError.
  explicit Service(ServiceOptions options);
  ~Service();

  void handle(Request req, Reply reply) { router_->handle(std::move(req), std::move(reply)); }
  // "METHOD /pattern" of every row of the route table, in its order (the contract test checks
  // api/openapi.yaml's paths against it).
  std::vector<std::string> operations() const { return router_->operations(); }
  // Creates a session from a scenario document (as POST /v1/sessions) and returns its id once
  // its stepper has made it (throws what the request would be answered with); with `run_reply`,
  // a run to completion at full speed (POST /v1/runs) answered through it. With `keep` false it
  // is not stored (the demo: every start makes its own). Not from an I/O thread, nor after
  // shutdown(): it waits for a stepper.
  std::string create(const nlohmann::json& doc, std::optional<Reply> run_reply = std::nullopt,
                     bool keep = true);
  // Finishes the current steps, closes every stream and stops the steppers.
  void shutdown();
  int steppers() const { return steppers_.size(); }

 private:
  struct Recovery;    // what recover() brought back
  struct Recovering;  // a running session still to bring back, with its stored rows

  void stop();
  // Every stored row is checked against the run's bounds before it is replayed: a session whose
  // rows do not fit, or that a damaged WAL took commands from, comes back failed, with why
  // (its description's "recovery"), and an error line.
  void recover();
  void log_wal_damage(const std::vector<StoredSession>& stored);
  std::shared_ptr<Entry> recover_ended(const StoredSession& s);
  // A running session is made (state "recovering") on the main thread, and brought back on its
  // stepper: restored from its newest checkpoint that fits, then replayed.
  std::shared_ptr<Entry> recover_running(const StoredSession& s, Recovery& r,
                                         std::shared_ptr<Recovering>& rec);
  void recover_next(const std::shared_ptr<Entry>& e, Recovering& rec);  // on its stepper
  void bring_back(Entry& e, Recovering& rec);
  void conclude(Entry& e, Recovering& rec, std::size_t from, long k0);
  // The number of commands of the checkpoint restored into e.live (0: none, from the start).
  std::size_t restore_newest(Entry& e, Recovering& rec);
  bool restore_from(Entry& e, const StoredSession& s, const StoredCheckpoint& c, std::string& why);
  void recovered(const std::shared_ptr<Entry>& e);
  void log_recovered();
  std::shared_ptr<Entry> recover_vanished(const StoredSession& s, Recovery& r);
  std::shared_ptr<Entry> settle(const std::shared_ptr<Entry>& e, Recovery& r);

  ServiceOptions options_;
  Metrics metrics_;
  ModelMemory model_memory_;  // before everything that holds a share of it
  SessionRegistry registry_;
  SessionStore store_;
  StepperPool steppers_;
  SessionFactory factory_;
  RenderWorker renderer_;
  // Open streams; shared with each stream's close callback, which may outlive the service.
  std::shared_ptr<std::atomic<std::size_t>> streams_ =
      std::make_shared<std::atomic<std::size_t>>(0);
  // Open WebSockets, likewise.
  std::shared_ptr<std::atomic<std::size_t>> websockets_ =
      std::make_shared<std::atomic<std::size_t>>(0);
  // The exchange of external sessions, for every transport (the WebSocket's among them).
  std::shared_ptr<Recovery> recovery_;       // since the start; its totals logged once all are back
  std::filesystem::path temp_campaign_dir_;  // removed at exit
  std::unique_ptr<CampaignQueue> campaigns_;
  std::unique_ptr<ServiceHandlers> service_h_;
  std::unique_ptr<SessionHandlers> sessions_;
  std::unique_ptr<StreamHandlers> streams_h_;
  std::unique_ptr<OutputHandlers> outputs_;
  std::unique_ptr<CampaignHandlers> campaigns_h_;
  std::unique_ptr<ExternalHandlers> external_h_;
  ModelHandlers models_h_;
  std::unique_ptr<Router> router_;
  std::once_flag shut_down_;
};

}  // namespace tubeguard::server
