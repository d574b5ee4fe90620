// The paths of the HTTP API (api/openapi.yaml's), as templates in which {id} stands for a
// session's or a campaign's id and {name} for a built-in model's name. The server's route table is
// made of them and every link an answer carries is built from them, so that a link always names a
// route.
#pragma once

#include <string>
#include <string_view>

namespace tubeguard::api::paths {

inline constexpr const char* health = "/v1/health";
inline constexpr const char* metrics = "/metrics";
inline constexpr const char* openapi = "/v1/openapi.yaml";
inline constexpr const char* runs = "/v1/runs";
inline constexpr const char* sessions = "/v1/sessions";
inline constexpr const char* session = "/v1/sessions/{id}";
inline constexpr const char* session_commands = "/v1/sessions/{id}/commands";
inline constexpr const char* session_samples = "/v1/sessions/{id}/samples";
inline constexpr const char* session_result = "/v1/sessions/{id}/result";
inline constexpr const char* session_alarms = "/v1/sessions/{id}/alarms";
inline constexpr const char* session_stream = "/v1/sessions/{id}/stream";
inline constexpr const char* session_ws =
    "/v1/sessions/{id}/ws";  // an external session's WebSocket
inline constexpr const char* session_plot = "/v1/sessions/{id}/plot.png";
inline constexpr const char* campaigns = "/v1/campaigns";
inline constexpr const char* campaign = "/v1/campaigns/{id}";
inline constexpr const char* campaign_runs_csv = "/v1/campaigns/{id}/runs.csv";
inline constexpr const char* campaign_summary_csv = "/v1/campaigns/{id}/summary.csv";
inline constexpr const char* campaign_summary_json = "/v1/campaigns/{id}/summary.json";
inline constexpr const char* campaign_figure = "/v1/campaigns/{id}/figure.png";
inline constexpr const char* models = "/v1/models";
inline constexpr const char* model = "/v1/models/{name}";  // a built-in model's name
inline constexpr const char* model_check = "/v1/models/check";

// The path a template names for one session or campaign: its {id} replaced by `id`.
inline std::string of(std::string_view path_template, std::string_view id) {
  std::string out(path_template);
  const auto at = out.find("{id}");
  if (at != std::string::npos) out.replace(at, 4, id);
  return out;
}

}  // namespace tubeguard::api::paths
