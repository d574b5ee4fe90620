// `tubeguard campaign FILE`: a campaign's runs on the cores here, or one shard of them, into an
// output folder; `tubeguard campaign merge DIR... --out DIR` puts shards back together.
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <mutex>
#include <optional>
#include <string>
#include <thread>

#include "api/json_text.hpp"
#include "app/cli.hpp"
#include "app/model_file.hpp"
#include "app/options.hpp"
#include "app/progress.hpp"
#include "campaign/campaign.hpp"
#include "campaign/dataset.hpp"
#include "campaign/folder.hpp"
#include "campaign/runner.hpp"
#include "render/render.hpp"
#include "report/campaign_figure.hpp"

namespace tubeguard::app {
namespace {

namespace fs = std::filesystem;

int usage(const std::string& message) {
  std::fprintf(
      stderr,
      "tubeguard campaign: %s\n"
      "usage: tubeguard campaign FILE [--out DIR] [--jobs N] [--shard I/N] [--resume]\n"
      "                              [--quiet] [--print-run K]\n"
      "                              [--samples [--samples-gzip] [--samples-limit BYTES]]\n"
      "       tubeguard campaign merge DIR... --out DIR\n",
      message.c_str());
  return 2;
}

std::optional<std::string> read_text(const fs::path& p, std::string& error) {
  return read_document(p.string(), error);
}

// The campaign in `file`, a base given as a path read relative to the file's folder.
std::optional<campaign::Campaign> load_campaign(const fs::path& file) {
  std::string error;
  const auto text = read_text(file, error);
  if (!text) {
    std::fprintf(stderr, "tubeguard: %s\n", error.c_str());
    return std::nullopt;
  }
  campaign::CampaignOptions options;
  options.load_base = [&](const std::string& path) {
    std::string e;
    const auto base = read_text(file.parent_path() / path, e);
    if (!base) throw api::ScenarioError("base", e);
    try {
      nlohmann::json doc = api::parse_json_text(*base);
      inline_model_file(doc, (file.parent_path() / path).parent_path());
      return doc;
    } catch (const api::ScenarioError& x) {
      throw api::ScenarioError("base", path + ": " + x.what());
    }
  };
  try {
    nlohmann::json doc = api::parse_json_text(*text);
    if (doc.is_object() && doc.contains("base") && doc["base"].is_object()) {
      try {
        inline_model_file(doc["base"], file.parent_path());
      } catch (const api::ScenarioError& x) {
        throw api::ScenarioError("base." + x.path(), x.message());
      }
    }
    return campaign::parse_campaign(doc, options);
  } catch (const api::ScenarioError& e) {
    std::fprintf(stderr, "tubeguard: %s: %s\n", file.string().c_str(), e.what());
    return std::nullopt;
  }
}

// The figures, drawn with one renderer made at the first of them.
campaign::FigureFiles figure_files(std::unique_ptr<render::Renderer>& renderer) {
  return [&renderer](const campaign::CampaignSummary& s) {
    return report::campaign_figure_files(s, [&renderer](const render::Figure& f) {
      if (!renderer) renderer = std::make_unique<render::Renderer>();
      return renderer->png(f);
    });
  };
}

struct Args {
  std::string file, out;
  int jobs = 0;
  std::optional<std::pair<long, long>> shard;
  bool resume = false, quiet = false, samples = false;
  campaign::DatasetOptions dataset;
  std::optional<long> print_run;
};

std::optional<long> number(const std::string& s) {
  char* end = nullptr;
  const long v = std::strtol(s.c_str(), &end, 10);
  if (s.empty() || *end != '\0' || v < 0) return std::nullopt;
  return v;
}

std::optional<std::pair<long, long>> shard_of(const std::string& v) {
  const auto slash = v.find('/');
  if (slash == std::string::npos) return std::nullopt;
  const auto i = number(v.substr(0, slash)), n = number(v.substr(slash + 1));
  if (!i || !n || *n < 1 || *i >= *n || *n > 100000) return std::nullopt;
  return std::pair{*i, *n};
}

// The command line of `tubeguard campaign FILE`.
CliLine campaign_line(Args& a) {
  const auto flag = [](bool& to) {
    return [&to](const std::string&) -> Problem {
      to = true;
      return std::nullopt;
    };
  };
  return {{{{"--out", "-o"},
            "a value",
            [&a](const std::string& v) -> Problem {
              a.out = v;
              return std::nullopt;
            }},
           {{"--jobs", "-j"},
            "a value",
            [&a](const std::string& v) -> Problem {
              const auto n = number(v);
              if (!n || *n < 1 || *n > 256) return "--jobs needs a number from 1 to 256";
              a.jobs = static_cast<int>(*n);
              return std::nullopt;
            }},
           {{"--shard"},
            "a value",
            [&a](const std::string& v) -> Problem {
              a.shard = shard_of(v);
              if (!a.shard) return "--shard needs I/N with 0 <= I < N (e.g. 0/3)";
              return std::nullopt;
            }},
           {{"--print-run"},
            "a value",
            [&a](const std::string& v) -> Problem {
              a.print_run = number(v);
              if (!a.print_run) return "--print-run needs a run index";
              return std::nullopt;
            }},
           {{"--samples-limit"},
            "a number of bytes",
            [&a](const std::string& v) -> Problem {
              const auto n = number(v);
              if (!n || *n < 1) return "--samples-limit needs a number of bytes";
              a.dataset.limit = static_cast<double>(*n);
              return std::nullopt;
            }},
           {{"--samples"}, nullptr, flag(a.samples)},
           {{"--samples-gzip"}, nullptr, flag(a.dataset.gzip)},
           {{"--resume"}, nullptr, flag(a.resume)},
           {{"--quiet", "-q"}, nullptr, flag(a.quiet)}},
          {},
          [&a](const std::string& word) -> Problem {
            if (!a.file.empty()) return "only one campaign file may be given";
            a.file = word;
            return std::nullopt;
          }};
}

int run_local(const Args& a, const campaign::Campaign& c) {
  const campaign::CampaignDir dir(a.out);
  std::unique_ptr<campaign::Dataset> dataset;
  try {
    // Refused before the folder is made: nothing is written for a dataset over its bound.
    if (a.samples) dataset = campaign::plan_dataset(c, a.dataset);
    dir.prepare(c, a.resume, a.samples);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "tubeguard: %s\n", e.what());
    return 2;
  }
  const std::vector<bool> done = dir.done(c.runs());
  std::vector<long> todo;
  for (long i = 0; i < c.runs(); ++i) {
    if (a.shard && i % a.shard->second != a.shard->first) continue;
    // A run resumed without its samples file runs again (its record comes out the same).
    const bool whole =
        done[static_cast<std::size_t>(i)] && (!dataset || dir.has_samples(i, dataset->form));
    if (!whole)
      todo.push_back(i);
    else if (dataset)
      dataset->written +=
          static_cast<long long>(campaign::samples_text_bytes(dir.samples_path(i, dataset->form)));
  }
  campaign::RunnerOptions options;
  options.jobs =
      a.jobs > 0 ? a.jobs : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  Progress progress(!a.quiet && isatty(STDERR_FILENO) && !todo.empty(),
                    {30, "runs", 0.0, 0.2, true});
  options.progress = [&](long n, long total) { progress.update(n, total); };
  options.dataset = dataset.get();
  std::unique_ptr<render::Renderer> renderer;
  try {
    campaign::run_campaign(c, todo, dir, options);
    if (a.shard) return 0;
    dir.finish(c, figure_files(renderer), dataset.get());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "tubeguard: %s\n", e.what());
    return 2;
  }
  long failed = 0;
  for (long i = 0; i < c.runs(); ++i) failed += dir.read_record(i).failure ? 1 : 0;
  if (failed > 0)
    std::fprintf(stderr, "tubeguard: %ld run(s) ended early (see runs.csv)\n", failed);
  if (!a.quiet) std::fprintf(stderr, "tubeguard: %ld runs in %s\n", c.runs(), a.out.c_str());
  return failed > 0 ? 1 : 0;
}

// The shards' campaign.json, which must be one text; false once the reason is on stderr.
bool same_campaign(const std::vector<std::string>& dirs, std::string& text) {
  std::string error;
  for (const std::string& d : dirs) {
    const auto t = read_text(fs::path(d) / "campaign.json", error);
    if (!t) {
      std::fprintf(stderr, "tubeguard: %s\n", error.c_str());
      return false;
    }
    if (!text.empty() && *t != text) {
      std::fprintf(stderr, "tubeguard: %s/campaign.json is another campaign than %s's\n", d.c_str(),
                   dirs.front().c_str());
      return false;
    }
    text = *t;
  }
  return true;
}

std::string file_bytes(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  if (!in) throw campaign::CampaignIoError("cannot read " + p.string());
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

// The shards' dataset, if they hold one (a samples/ folder with files): its form is that of the
// files, one for all of them.
std::unique_ptr<campaign::Dataset> merged_dataset(const campaign::Campaign& c,
                                                  const std::vector<std::string>& dirs) {
  std::optional<campaign::SamplesForm> form;
  for (const std::string& d : dirs) {
    std::error_code ec;
    for (const auto& e : fs::directory_iterator(fs::path(d) / "samples", ec)) {
      const std::string n = e.path().filename().string();
      const auto f = n.ends_with(".csv.gz") ? campaign::SamplesForm::gzip
                     : n.ends_with(".csv")  ? campaign::SamplesForm::csv
                                            : std::optional<campaign::SamplesForm>();
      if (!f) continue;
      if (form && *form != *f)
        throw campaign::CampaignIoError(
            "the shards' samples are .csv and .csv.gz: one form "
            "for all of them (" +
            e.path().string() + ")");
      form = f;
    }
  }
  if (!form) return nullptr;
  auto dataset = std::make_unique<campaign::Dataset>();
  dataset->form = *form;
  dataset->estimate = campaign::samples_estimate(c);
  return dataset;
}

// `campaign merge DIR... --out DIR`.
int merge(int argc, char** argv) {
  std::vector<std::string> dirs;
  std::string out;
  const CliLine line{{{{"--out", "-o"},
                       "a folder",
                       [&out](const std::string& v) -> Problem {
                         out = v;
                         return std::nullopt;
                       }}},
                     {},
                     [&dirs](const std::string& word) -> Problem {
                       dirs.push_back(word);
                       return std::nullopt;
                     }};
  if (Problem p = parse_cli_line(argc, argv, line)) return usage(*p);
  if (dirs.empty()) return usage("merge needs the shards' folders");
  if (out.empty()) return usage("merge needs --out DIR");
  std::string text;
  if (!same_campaign(dirs, text)) return 2;
  std::optional<campaign::Campaign> c;
  try {
    c = campaign::parse_campaign_text(text);
  } catch (const api::ScenarioError& e) {
    std::fprintf(stderr, "tubeguard: %s/campaign.json: %s\n", dirs.front().c_str(), e.what());
    return 2;
  }
  const campaign::CampaignDir target(out);
  std::unique_ptr<render::Renderer> renderer;
  try {
    const std::unique_ptr<campaign::Dataset> dataset = merged_dataset(*c, dirs);
    target.prepare(*c, true, dataset != nullptr);
    for (const std::string& d : dirs) {
      const campaign::CampaignDir shard(d);
      const std::vector<bool> have = shard.done(c->runs());
      for (long i = 0; i < c->runs(); ++i) {
        if (!have[static_cast<std::size_t>(i)]) continue;
        if (!target.has_record(i)) target.write_record(shard.read_record(i));
        if (dataset && shard.has_samples(i, dataset->form) &&
            !target.has_samples(i, dataset->form)) {
          const fs::path p = shard.samples_path(i, dataset->form);
          target.write_text("samples/" + p.filename().string(), file_bytes(p));
        }
      }
    }
    target.finish(*c, figure_files(renderer), dataset.get());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "tubeguard: %s\n", e.what());
    return 2;
  }
  return 0;
}

}  // namespace

int cli_campaign(int argc, char** argv) {
  if (argc >= 2 && std::string(argv[1]) == "merge") return merge(argc - 1, argv + 1);
  Args a;
  if (Problem p = parse_cli_line(argc, argv, campaign_line(a))) return usage(*p);
  if (a.file.empty()) return usage("no campaign file given");
  if (!a.samples && (a.dataset.gzip || a.dataset.limit != campaign::kDefaultSamplesLimit))
    return usage("--samples-gzip and --samples-limit need --samples");
  const std::optional<campaign::Campaign> c = load_campaign(a.file);
  if (!c) return 2;
  if (a.print_run) {
    if (*a.print_run >= c->runs())
      return usage("--print-run: the campaign has " + std::to_string(c->runs()) + " runs");
    const std::string doc = campaign::run_document(*c, *a.print_run).dump(2) + "\n";
    std::fwrite(doc.data(), 1, doc.size(), stdout);
    return 0;
  }
  if (a.out.empty()) {
    // The file's name without .json, in the current folder: tests/campaigns/small.json -> small.
    const fs::path f(a.file);
    a.out = f.extension() == ".json" ? f.stem().string() : f.filename().string() + ".out";
  }
  return run_local(a, *c);
}

}  // namespace tubeguard::app
