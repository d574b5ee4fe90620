// The handlers of campaigns: each a call into the service's CampaignQueue, which runs them.
#include "api/paths.hpp"
#include "server/campaign_queue.hpp"
#include "server/handlers.hpp"

namespace tubeguard::server {

using nlohmann::json;

namespace {

// Bytes of summary.json that GET /v1/campaigns/{id} carries inline.
constexpr std::size_t kMaxInlineSummary = 1 << 20;

HttpError no_campaign(const std::string& id) {
  return HttpError{404, "not_found", "no campaign " + echo(id, 120), "id"};
}

}  // namespace

void CampaignHandlers::list_campaigns(Call& c) { c.send_json(200, campaigns_.list()); }

// Checked on the campaigns' intake thread: a document of every grid point may take a while.
void CampaignHandlers::create_campaign(Call& c) {
  campaigns_.submit(
      parse_body(c.req), [reply = c.responder()](const std::exception_ptr& error, const json& d) {
        if (error) {
          const HttpError e = http_error(error);
          return reply.error(e.status, e.code, echo(e.message), e.path.empty() ? "" : echo(e.path));
        }
        Response r;
        r.status = 201;
        r.body = text(d);
        r.headers.push_back(
            {"Location", api::paths::of(api::paths::campaign, d["id"].get<std::string>())});
        reply.send(std::move(r));
      });
}

void CampaignHandlers::get_campaign(Call& c) {
  const auto d = campaigns_.describe(c.parts[2]);
  if (!d) throw no_campaign(c.parts[2]);
  Response r;
  r.body = text(*d);
  // The summary as written, spliced in rather than parsed again; past kMaxInlineSummary only at
  // its own link, so that a description stays small whatever the campaign.
  bool ready = false;
  if (const auto summary = campaigns_.file(c.parts[2], "summary.json", ready, kMaxInlineSummary);
      ready && summary && !summary->empty()) {
    r.body.pop_back();  // the closing brace
    r.body += ",\"summary\":";
    r.body.append(*summary, 0, summary->find_last_not_of('\n') + 1);
    r.body += '}';
  }
  c.send(std::move(r));
}

void CampaignHandlers::delete_campaign(Call& c) {
  const auto d = campaigns_.describe(c.parts[2]);
  if (!d || !campaigns_.remove(c.parts[2])) throw no_campaign(c.parts[2]);
  json out = {{"id", c.parts[2]}, {"deleted", true}, {"state_before", (*d)["state"]}};
  c.send_json(200, out);
}

namespace {

// One output file of a finished campaign: 404 when unknown, 409 while it runs.
Response file_response(const std::string& id, const CampaignQueue& campaigns,
                       const std::string& name, const char* content_type) {
  bool ready = false;
  const auto bytes = campaigns.file(id, name, ready);
  if (!bytes && !ready) throw no_campaign(id);
  if (!ready)
    throw HttpError{409, "conflict", "the campaign has not finished: its outputs come at its end",
                    ""};
  if (!bytes) throw HttpError{404, "not_found", "the campaign has no " + echo(name, 80), "name"};
  Response r;
  r.body = *bytes;
  r.content_type = content_type;
  return r;
}

}  // namespace

void CampaignHandlers::campaign_runs_csv(Call& c) {
  Response r = file_response(c.parts[2], campaigns_, "runs.csv", "text/csv");
  c.send(std::move(r));
}

void CampaignHandlers::campaign_summary_csv(Call& c) {
  Response r = file_response(c.parts[2], campaigns_, "summary.csv", "text/csv");
  c.send(std::move(r));
}

void CampaignHandlers::campaign_summary_json(Call& c) {
  Response r = file_response(c.parts[2], campaigns_, "summary.json", "application/json");
  c.send(std::move(r));
}

void CampaignHandlers::campaign_figure(Call& c) {
  const auto it = c.query.find("name");
  const std::string name = it == c.query.end() ? "tradeoff" : it->second;
  // Names are the figures' own: nothing else of the folder can be asked for.
  if (name.empty() || name.size() > 32 ||
      name.find_first_not_of("abcdefghijklmnopqrstuvwxyz_-0123456789") != std::string::npos)
    throw HttpError{422, "invalid", "must be a figure's name (GET the campaign for its list)",
                    "name"};
  Response r = file_response(c.parts[2], campaigns_, "figures/" + name + ".png", "image/png");
  c.send(std::move(r));
}

}  // namespace tubeguard::server
