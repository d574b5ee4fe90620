// The composition: each collaborator made with what it uses, and the order they stop in.
#include "server/service.hpp"

#include <algorithm>
#include <future>
#include <thread>

#include "server/log.hpp"

namespace tubeguard::server {

namespace {

ServiceOptions normalized(ServiceOptions o) {
  if (o.steppers <= 0)
    o.steppers = static_cast<int>(std::max(1U, std::thread::hardware_concurrency()));
  return o;
}

}  // namespace

Service::Service(ServiceOptions options)
    : options_(normalized(std::move(options))),
      model_memory_(options_.max_model_memory),
      registry_(options_.max_sessions, model_memory_),
      store_(options_),
      steppers_(options_.steppers, registry_, store_, metrics_),
      factory_(options_, steppers_.interrupt()),
      models_h_(model_memory_) {
  if (store_) recover();  // before the steppers start, which then replay the running sessions
  std::filesystem::path campaign_dir = options_.campaign_dir;
  if (campaign_dir.empty() && !options_.state_dir.empty())
    campaign_dir = std::filesystem::path(options_.state_dir) / "campaigns";
  if (campaign_dir.empty())
    campaign_dir = temp_campaign_dir_ =
        std::filesystem::temp_directory_path() / ("tubeguard-campaigns-" + new_id());
  CampaignLimits limits = options_.campaigns;
  if (limits.jobs <= 0) limits.jobs = options_.steppers;
  const CampaignSolveBounds solve{options_.solve_time_limit, options_.solve_iteration_limit};
  api::ParseOptions po;
  po.max_horizon = options_.max_horizon;
  po.max_work = options_.max_run_work;
  // In a state folder they outlive the process, and are taken back here.
  campaigns_ = std::make_unique<CampaignQueue>(
      campaign_dir, limits, solve, po, [this] { return steppers_.busy(); }, model_memory_,
      temp_campaign_dir_.empty());
  service_h_ = std::make_unique<ServiceHandlers>(registry_, metrics_, steppers_.size(), *streams_,
                                                 *websockets_);
  sessions_ = std::make_unique<SessionHandlers>(registry_, steppers_, store_, factory_, options_);
  external_h_ = std::make_unique<ExternalHandlers>(registry_, steppers_, store_, metrics_);
  streams_h_ = std::make_unique<StreamHandlers>(options_, streams_, *external_h_, websockets_);
  outputs_ = std::make_unique<OutputHandlers>(renderer_);
  campaigns_h_ = std::make_unique<CampaignHandlers>(*campaigns_);
  sessions_->external_ = external_h_.get();
  router_ = std::make_unique<Router>(route_table(*service_h_, *sessions_, *streams_h_, *outputs_,
                                                 *campaigns_h_, models_h_, *external_h_),
                                     options_.token, registry_, metrics_);
  steppers_.start();
}

Service::~Service() { shutdown(); }

std::string Service::create(const nlohmann::json& doc, std::optional<Reply> run_reply, bool keep) {
  auto made = std::make_shared<std::promise<std::string>>();
  std::future<std::string> id = made->get_future();
  sessions_->create(
      doc, std::move(run_reply), keep,
      [made](const std::shared_ptr<Entry>& e) { made->set_value(e->id); },
      [made](const std::exception_ptr& error) { made->set_exception(error); });
  return id.get();  // before shutdown only: a task posted after it waits for ~StepperPool
}

void Service::shutdown() {
  std::call_once(shut_down_, [this] { stop(); });
}

void Service::stop() {
  for (const auto& e : registry_.entries()) stop_modbus(*e);  // their exchanges need the steppers
  if (campaigns_) campaigns_->stop();
  if (!temp_campaign_dir_.empty()) {
    std::error_code ec;
    std::filesystem::remove_all(temp_campaign_dir_, ec);
  }
  steppers_.stop();
  renderer_.stop();
  const auto all = registry_.entries();
  for (const auto& e : all) e->close_streams();
  store_.keep_progress(all, true);  // a clean stop resumes exactly where it was, from a checkpoint
}

}  // namespace tubeguard::server
