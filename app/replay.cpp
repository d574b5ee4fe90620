// `tubeguard replay RECORD`: an external plant's recorded experiment run again, its commands at
// their steps and its measurements as they came: what the controller and every detector saw.
#include <cstdio>
#include <fstream>
#include <limits>
#include <string>

#include "api/external.hpp"
#include "api/json_text.hpp"
#include "api/live.hpp"
#include "api/replay.hpp"
#include "app/cli.hpp"
#include "app/options.hpp"

namespace tubeguard::app {

namespace {

int usage(const char* message) {
  std::fprintf(stderr,
               "tubeguard replay: %s\n"
               "usage: tubeguard replay RECORD [--samples OUT.csv] [--result OUT.json]\n",
               message);
  return 2;
}

bool write(const std::string& path, const std::string& text) {
  if (path.empty()) return true;
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  f << text;
  if (f) return true;
  std::fprintf(stderr, "tubeguard: cannot write %s\n", path.c_str());
  return false;
}

// Runs the record in `text` again; its exit status (api::Error thrown for a bad record).
int replay_text(const std::string& text, const std::string& samples,
                const std::string& result_path) {
  const api::Record record = api::parse_record(api::parse_json_text(text), "record");
  api::ParseOptions po;
  po.require_duration = false;
  po.allow_pace = true;
  po.allow_external = true;
  api::Scenario scenario = api::parse_scenario(record.scenario, po);
  if (!scenario.external)
    throw api::ScenarioError("record.scenario.plant.external", "is not an external plant's");
  // Re-parsed against the plant's sizes.
  const engine::Dims d{static_cast<int>(scenario.run.plant.x0.size()),
                       static_cast<int>(scenario.measured.size()),
                       static_cast<int>(scenario.labels.inputs.size())};
  const api::Record checked =
      api::parse_record(api::parse_json_text(text), "record", d.nx, d.ny, d.nu);
  api::LiveOptions lo;
  lo.max_samples = checked.exchanges.size();
  lo.max_record_bytes = std::numeric_limits<std::size_t>::max();
  lo.max_commands = std::numeric_limits<std::size_t>::max();
  api::LiveSession live("replay", std::move(scenario), {}, lo);
  api::replay(live, api::logged_commands(checked.commands, "record.commands"),
              static_cast<long>(checked.exchanges.size()), {}, &checked.exchanges);
  // The controller answers as the recorded one did, bit for bit, unless the build differs.
  long differ = 0, first = -1;
  for (std::size_t i = 0; i < live.exchanges().size() && i < checked.exchanges.size(); ++i)
    if (live.exchanges()[i].u != checked.exchanges[i].u) {
      ++differ;
      if (first < 0) first = static_cast<long>(i);
    }
  nlohmann::json result = live.result();
  result["replay"] = {
      {"steps", live.k()},
      {"recorded_steps", checked.exchanges.size()},
      {"inputs_differ", differ},
      {"first_input_difference", first >= 0 ? nlohmann::json(first) : nlohmann::json(nullptr)}};
  const std::string out = result.dump(2) + "\n";
  std::fwrite(out.data(), 1, out.size(), stdout);
  if (!write(result_path, out)) return 2;
  if (!write(samples, live.samples_csv(0, live.k(), 1))) return 2;
  return differ == 0 && live.k() == static_cast<long>(checked.exchanges.size()) ? 0 : 1;
}

}  // namespace

int cli_replay(int argc, char** argv) {
  std::string file, samples, result_path;
  const auto path = [](std::string& to) {
    return [&to](const std::string& v) -> Problem {
      to = v;
      return std::nullopt;
    };
  };
  const CliLine line{{{{"--samples"}, "a file name", path(samples)},
                      {{"--result"}, "a file name", path(result_path)}},
                     nullptr,
                     [&file](const std::string& word) -> Problem {
                       if (!file.empty()) return "only one record file may be given";
                       file = word;
                       return std::nullopt;
                     }};
  if (Problem p = parse_cli_line(argc, argv, line)) return usage(p->c_str());
  if (file.empty()) return usage("no record file given");
  std::string error;
  const auto text = read_document(file, error);
  if (!text) {
    std::fprintf(stderr, "tubeguard: %s\n", error.c_str());
    return 2;
  }
  try {
    return replay_text(*text, samples, result_path);
  } catch (const api::Error& e) {
    std::fprintf(stderr, "tubeguard: %s: %s\n", file.c_str(), e.what());
    return 2;
  }
}

}  // namespace tubeguard::app
