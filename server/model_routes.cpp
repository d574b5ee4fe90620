// The handlers of the built-in models (api/models.hpp): the list and each model's document; and
// the model checker on any model (api/model_check_json.hpp).
#include "api/model_check_json.hpp"
#include "api/models.hpp"
#include "server/handlers.hpp"
#include "server/reply.hpp"

namespace tubeguard::server {

using nlohmann::json;

void ModelHandlers::list_models(Call& c) {
  json out = json::array();
  for (const api::BuiltinModel* m : api::all_models()) out.push_back(api::model_listing(*m));
  c.send_json(200, {{"models", std::move(out)}});
}

void ModelHandlers::get_model(Call& c) {
  const std::string& name = c.parts[2];
  const api::BuiltinModel* m = api::find_model(name);
  if (!m) {
    std::string known;
    for (const api::BuiltinModel* k : api::all_models())
      known += (known.empty() ? "" : ", ") + k->name;
    throw HttpError{404, "not_found", "no model " + echo(name, 120) + " (known: " + known + ")",
                    "name"};
  }
  c.send_json(200, m->document);
}

// What is wrong with the body is an api::ScenarioError naming its field: 422.
void ModelHandlers::check_model(Call& c) {
  const api::ModelCheckRequest r = api::parse_model_check_request(parse_body(c.req));
  const std::size_t bytes = api::run_model_bytes(*r.model);
  const std::optional<ModelMemory::Lease> held = memory_.take(bytes);
  if (!held) throw memory_.full(bytes, "model");
  const engine::ModelReport report = api::check_model_document(r.model, r.setpoint);
  c.send_json(200, api::model_report_json(report, api::model_names(engine::spec(*r.model))));
}

}  // namespace tubeguard::server
