// Campaigns: the document's validation (every error names its field), the runs it expands to,
// detector sweeps against the detectors they copy, records, and the summary's statistics.
// Runs are real closed loops (Ipopt), a few seconds of plant time each.
#include "campaign/campaign.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>
#include <string>

#include "api/run.hpp"
#include "campaign/record.hpp"
#include "campaign/run.hpp"
#include "campaign/runs_csv.hpp"
#include "campaign/statistics.hpp"
#include "campaign/summary.hpp"

namespace tubeguard::campaign {
namespace {

using api::parse_scenario;
using api::run_scenario;
using api::RunHooks;
using api::ScenarioError;
using nlohmann::json;

json base_scenario() {
  return json::parse(R"({
    "name": "short",
    "plant": {"model": "coupled_tanks", "x0": [0.8, 0.8]},
    "controller": {"horizon": 10, "setpoint": [0.8, 0.8], "tube": {"radius": 0.01}},
    "detector": {"delta": 0.01, "threshold": 0.1},
    "detectors": [{"name": "chi2", "type": "chi2", "residual": "observer", "window": 5,
                   "threshold": 40},
                  {"name": "ewma", "type": "ewma", "residual": "one_step", "lambda": 0.3,
                   "threshold": 0.004}],
    "noise": {"sensor_std": [0.002, 0.002], "seed": 7},
    "attacks": [{"channel": "sensor", "index": 0, "start": 4.0,
                 "profile": {"type": "ramp", "slope": -0.05, "limit": -0.8}}],
    "duration": 8.0
  })");
}

json campaign_doc() {
  json c = {{"name", "test"},
            {"base", base_scenario()},
            {"grid",
             {{"controller.tube.radius", {0.01, 0.02}},
              {"attacks[0].profile.slope", {-0.05, -0.1, -0.2}}}},
            {"seeds", {{"from", 5}, {"count", 2}}}};
  return c;
}

// The error's path of parsing `doc`, or "(none)".
std::string error_path(const json& doc, const CampaignOptions& options = {}) {
  try {
    parse_campaign(doc, options);
  } catch (const ScenarioError& e) {
    return e.path();
  }
  return "(none)";
}

TEST(Campaign, ExpandsTheGridLastAxisFastestAndSeedsInnermost) {
  const Campaign c = parse_campaign(campaign_doc());
  // Axes in the order of their paths.
  ASSERT_EQ(c.grid.size(), 2u);
  EXPECT_EQ(c.grid[0].path, "attacks[0].profile.slope");
  EXPECT_EQ(c.points(), 6);
  EXPECT_EQ(c.runs(), 12);
  EXPECT_EQ(c.total_steps, 12 * 80);
  const json d = run_document(c, 7);  // point 3 (slope -0.1, radius 0.02), seed 6
  EXPECT_EQ(c.point_of(7), 3);
  EXPECT_EQ(d["attacks"][0]["profile"]["slope"], -0.1);
  EXPECT_EQ(d["controller"]["tube"]["radius"], 0.02);
  EXPECT_EQ(d["noise"]["seed"], 6);
  EXPECT_EQ(d["noise"]["sensor_std"], json({0.002, 0.002}));
  const json list =
      parse_campaign(json{{"name", "l"}, {"base", base_scenario()}, {"seeds", {9, 3}}})
          .document["seeds"];
  EXPECT_EQ(list, json({9, 3}));
}

TEST(Campaign, AGridFieldTheBaseLeavesOutIsAdded) {
  json doc = campaign_doc();
  doc["grid"] = {{"controller.solver.tol", {1e-7}}};
  const Campaign c = parse_campaign(doc);
  EXPECT_EQ(run_document(c, 0)["controller"]["solver"]["tol"], 1e-7);
}

// A model's parameters are grid axes like any field: each point runs its own plant.
TEST(Campaign, AGridOverAPlantParameterRunsEachValueAndAnUnknownOneIsNamed) {
  json doc = campaign_doc();
  doc["grid"] = {{"plant.params.alpha1", {1.5, 1.75, 2.0}}};
  doc["seeds"] = {3};
  const Campaign c = parse_campaign(doc);
  ASSERT_EQ(c.points(), 3);
  ASSERT_EQ(c.runs(), 3);
  std::vector<std::vector<double>> levels;
  for (long i = 0; i < 3; ++i) {
    const json d = run_document(c, i);
    EXPECT_EQ(d["plant"]["params"]["alpha1"], doc["grid"]["plant.params.alpha1"][i]);
    EXPECT_EQ(parse_scenario(d).run.plant.params[0], d["plant"]["params"]["alpha1"].get<double>());
    const RunRecord r = run_campaign_run(c, i);
    EXPECT_EQ(
        r.max_level,
        run_scenario(parse_scenario(d)).document["max_true_level"].get<std::vector<double>>());
    levels.push_back(r.max_level);
  }
  // A stronger pump (alpha1) fills tank 1 faster: its highest level differs at every point.
  EXPECT_NE(levels[0], levels[1]);
  EXPECT_NE(levels[1], levels[2]);
  EXPECT_NE(levels[0], levels[2]);

  doc["grid"] = {{"plant.params.alpha9", {1.0}}};
  try {
    parse_campaign(doc);
    ADD_FAILURE() << "expected a grid over an unknown parameter to be refused";
  } catch (const ScenarioError& e) {
    EXPECT_EQ(e.path(), "grid[\"plant.params.alpha9\"][0]");
    EXPECT_NE(std::string(e.what()).find("plant.params.alpha9: unknown key"), std::string::npos)
        << e.what();
  }
}

TEST(Campaign, EveryBadDocumentNamesItsField) {
  struct Case {
    const char* what;
    std::function<void(json&)> edit;
    std::string path;
  };
  const std::vector<Case> cases = {
      {"no name", [](json& d) { d.erase("name"); }, "name"},
      {"unknown key", [](json& d) { d["extra"] = 1; }, "extra"},
      {"no base", [](json& d) { d.erase("base"); }, "base"},
      {"base path without a loader", [](json& d) { d["base"] = "x.json"; }, "base"},
      {"bad base", [](json& d) { d["base"]["controller"]["horizon"] = 0; },
       "base.controller.horizon"},
      {"grid not an object", [](json& d) { d["grid"] = json::array(); }, "grid"},
      {"path syntax",
       [](json& d) {
         d["grid"] = {{"controller..x", {1}}};
       },
       "grid[\"controller..x\"]"},
      {"no such element",
       [](json& d) {
         d["grid"] = {{"attacks[3].start", {1.0}}};
       },
       "grid[\"attacks[3].start\"]"},
      {"empty values", [](json& d) { d["grid"]["controller.tube.radius"] = json::array(); },
       "grid[\"controller.tube.radius\"]"},
      {"bad value",
       [](json& d) {
         d["grid"]["controller.tube.radius"] = {0.01, -1.0};
       },
       "grid[\"controller.tube.radius\"][1]"},
      {"unknown field",
       [](json& d) {
         d["grid"] = {{"controller.nope", {1}}};
       },
       "grid[\"controller.nope\"][0]"},
      {"seed in grid",
       [](json& d) {
         d["grid"] = {{"noise.seed", {1}}};
       },
       "grid[\"noise.seed\"]"},
      {"seeds count", [](json& d) { d["seeds"]["count"] = 0; }, "seeds.count"},
      {"seeds from", [](json& d) { d["seeds"]["from"] = -1; }, "seeds.from"},
      {"seed in list",
       [](json& d) {
         d["seeds"] = {1, "two"};
       },
       "seeds[1]"},
      {"seeds key", [](json& d) { d["seeds"]["step"] = 2; }, "seeds.step"},
      {"sweep of nothing",
       [](json& d) {
         d["sweeps"] = {{"nope", {{"threshold", {1}}}}};
       },
       "sweeps.nope"},
      {"sweep key",
       [](json& d) {
         d["sweeps"] = {{"primary", {{"window", {2}}}}};
       },
       "sweeps.primary.window"},
      {"sweep value",
       [](json& d) {
         d["sweeps"] = {{"primary", {{"threshold", {0.1, 0}}}}};
       },
       "sweeps.primary.threshold[1]"},
      {"sweep window",
       [](json& d) {
         d["sweeps"] = {{"chi2", {{"window", {2.5}}}}};
       },
       "sweeps.chi2.window[0]"},
      {"sweep not a list",
       [](json& d) {
         d["sweeps"] = {{"ewma", {{"lambda", 0.5}}}};
       },
       "sweeps.ewma.lambda"},
      {"sweep of a responding detector",
       [](json& d) {
         d["base"]["response"] = {{"mode", "model"}};
         d["sweeps"] = {{"primary", {{"threshold", {0.2}}}}};
       },
       "sweeps.primary"},
      {"sweep of a watching detector the response follows",
       [](json& d) {
         d["base"]["response"] = {{"mode", "model"}, {"trigger", {"ewma", "chi2"}}};
         d["sweeps"] = {{"ewma", {{"lambda", {0.5}}}}, {"chi2", {{"threshold", {30}}}}};
       },
       "sweeps.chi2"},
      {"sweep of a detector a grid point's response follows",
       [](json& d) {
         d["grid"] = {{"response.trigger", {json::array({"primary"}), json::array({"ewma"})}}};
         d["base"]["response"] = {{"mode", "model"}};
         d["sweeps"] = {{"ewma", {{"lambda", {0.5}}}}};
       },
       "sweeps.ewma"},
      {"detector named primary", [](json& d) { d["base"]["detectors"][0]["name"] = "primary"; },
       "base.detectors[0].name"},
  };
  for (const Case& c : cases) {
    json doc = campaign_doc();
    c.edit(doc);
    EXPECT_EQ(error_path(doc), c.path) << c.what;
  }
  CampaignOptions small;
  small.max_runs = 11;
  EXPECT_EQ(error_path(campaign_doc(), small), "grid");
  small.max_runs = 100;
  small.max_total_steps = 100;
  EXPECT_EQ(error_path(campaign_doc(), small), "seeds");
}

// A response that follows only watching detectors leaves the primary's alarms out of the loop,
// so its parameters may be swept; with mode none no trigger feeds back.
TEST(Campaign, SweepsTheDetectorsNoResponseFollows) {
  json doc = campaign_doc();
  doc["base"]["response"] = {{"mode", "model"}, {"trigger", {"chi2"}}};
  doc["sweeps"] = {{"primary", {{"threshold", {0.2}}}}, {"ewma", {{"lambda", {0.5}}}}};
  EXPECT_EQ(error_path(doc), "(none)");
  doc["base"]["response"]["mode"] = "none";
  doc["sweeps"]["chi2"] = {{"threshold", {30}}};
  EXPECT_EQ(error_path(doc), "(none)");
}

// The contract counts the name in characters: 200 two-byte "é" are a name, 201 are not.
TEST(Campaign, NameLimitCountsCharactersNotBytes) {
  std::string name;
  for (int i = 0; i < 200; ++i) name += "\u00e9";
  json doc = {{"name", name}, {"base", base_scenario()}, {"seeds", {1}}};
  EXPECT_EQ(parse_campaign(doc).name, name);
  doc["name"] = name + "e";
  EXPECT_EQ(error_path(doc), "name");
}

// A grid point that solves with MUMPS makes the campaign process-exclusive (its runs go one at a
// time), typed from the parsed points rather than read off the document's text.
TEST(Campaign, AGridPointSolvingWithMumpsMakesTheCampaignExclusive) {
  json doc = {{"name", "m"}, {"base", base_scenario()}, {"seeds", {1}}};
  EXPECT_FALSE(parse_campaign(doc).process_exclusive);
  doc["grid"] = {{"controller.solver.linear_solver", {"ldl", "mumps"}}};
  EXPECT_TRUE(parse_campaign(doc).process_exclusive);
  doc["grid"] = {{"controller.solver.linear_solver", {"ldl"}}};
  doc["description"] = "says \"mumps\" and does not use it";
  EXPECT_FALSE(parse_campaign(doc).process_exclusive);
}

// The stage-wise method never calls MUMPS, whatever linear_solver says (that is Ipopt's).
TEST(Campaign, AStagewiseGridPointIsNotExclusiveWhateverItsLinearSolver) {
  json doc = {{"name", "m"}, {"base", base_scenario()}, {"seeds", {1}}};
  doc["base"]["controller"]["solver"] = {{"linear_solver", "mumps"}};
  doc["grid"] = {{"controller.solver.method", {"stagewise"}}};
  EXPECT_FALSE(parse_campaign(doc).process_exclusive);
  doc["grid"] = {{"controller.solver.method", {"stagewise", "ipopt"}}};
  EXPECT_TRUE(parse_campaign(doc).process_exclusive);
}

// Records with every number at its longest, so that the outputs are as large as they get.
std::vector<RunRecord> worst_records(const Campaign& c) {
  std::vector<RunRecord> out;
  for (long i = 0; i < c.runs(); ++i) {
    RunRecord r;
    r.index = i;
    r.seed = 18'446'744'073'709'551'615ULL;
    r.steps = 123456789;
    r.attacked = true;
    r.attack_free_s = 1234.5678901234567;
    r.overflow_t = 0.12345678901234567;
    r.max_level.assign(static_cast<std::size_t>(c.nx), -0.12345678901234567);
    r.iae = r.ise = -1.2345678901234567e-300;
    r.solver_failures = 1'000'000'000;
    r.mean_iterations = 0.12345678901234567;
    r.detections.resize(c.settings.size());
    for (Detection& d : r.detections) {
      d.first_alarm = d.delay = -1.2345678901234567e-300;
      d.false_alarms = 1'000'000'000'000L;
    }
    out.push_back(r);
  }
  return out;
}

json swept_doc() {
  json doc = campaign_doc();
  doc["sweeps"] = {{"primary", {{"threshold", {0.05, 0.2, 0.123456789012345}}}},
                   {"chi2", {{"threshold", {30, 120}}, {"window", {5, 10}}}}};
  return doc;
}

// summary.json is written a point at a time: the same bytes as the whole document's dump.
TEST(Campaign, SummaryTextIsTheIndentedDumpByteForByte) {
  const Campaign c = parse_campaign(swept_doc());
  SummaryBuilder b(c);
  for (const RunRecord& r : worst_records(c)) b.add(r);
  const CampaignSummary s = b.finish();
  EXPECT_EQ(summary_json_text(s), summary_json(s).dump(2) + "\n");
  json one = campaign_doc();
  one.erase("grid");
  const Campaign single = parse_campaign(one);
  SummaryBuilder b1(single);
  const CampaignSummary s1 = b1.finish();
  EXPECT_EQ(summary_json_text(s1), summary_json(s1).dump(2) + "\n");
}

// The service refuses a campaign by output_bytes() before it runs: it must bound what the
// outputs really take, and not by so much that it refuses reasonable campaigns.
TEST(Campaign, OutputBoundHoldsTheLargestOutputsWithinAFewTimes) {
  json doc = swept_doc();
  doc["grid"]["description"] = {std::string(1000, 'x'), "a, \"quoted\" one"};
  const Campaign c = parse_campaign(doc);
  SummaryBuilder b(c);
  double bytes = static_cast<double>(runs_csv_header(c).size());
  for (const RunRecord& r : worst_records(c)) {
    bytes += static_cast<double>(runs_csv_row(c, r).size() + record_json(r).dump().size() + 1);
    b.add(r);
  }
  const CampaignSummary s = b.finish();
  bytes += static_cast<double>(summary_csv(s).size() + summary_json_text(s).size());
  EXPECT_LE(bytes, output_bytes(c));
  EXPECT_GE(bytes * 5.0, output_bytes(c))
      << "the bound is too loose: " << output_bytes(c) << " for " << bytes << " bytes";
}

TEST(Campaign, WhatACampaignCostsIsBoundedBeforeItRuns) {
  CampaignOptions o;
  o.max_output_bytes = 1e6;
  json doc = swept_doc();
  EXPECT_EQ(error_path(doc, o), "(none)");
  doc["seeds"]["count"] = 400;  // 2400 runs of 8 settings
  EXPECT_EQ(error_path(doc, o), "sweeps");
  doc = campaign_doc();
  doc["grid"]["description"] = {"short", std::string(1100, 'x')};
  EXPECT_EQ(error_path(doc), "grid[\"description\"][1]");
  // Checking every point's scenario is bounded by the base's size times the points.
  o = CampaignOptions{};
  o.max_validation_bytes = 1e6;
  doc = campaign_doc();
  doc["base"]["attacks"][0]["profile"] = {{"type", "series"},
                                          {"values", std::vector<double>(20000, 0.123456789)}};
  doc["grid"] = {{"controller.tube.radius", std::vector<double>(100, 0.01)}};
  EXPECT_EQ(error_path(doc, o), "grid");
  doc["grid"] = {{"controller.tube.radius", {0.01, 0.02}}};
  EXPECT_EQ(error_path(doc, o), "(none)");
}

TEST(Campaign, SweptSettingsAreLabelledAndProductOrdered) {
  json doc = campaign_doc();
  doc["sweeps"] = {{"primary", {{"threshold", {0.05, 0.2}}, {"delta", {0.0, 0.02}}}},
                   {"chi2", {{"window", {2, 8}}}}};
  const Campaign c = parse_campaign(doc);
  std::vector<std::string> labels;
  for (const auto& s : c.settings) labels.push_back(s.label);
  EXPECT_EQ(labels, (std::vector<std::string>{"primary", "primary#1", "primary#2", "primary#3",
                                              "primary#4", "chi2", "chi2#1", "chi2#2", "ewma"}));
  // Keys in name order, the last fastest: delta, then threshold.
  EXPECT_EQ(c.settings[2].params,
            (std::vector<std::pair<std::string, double>>{{"delta", 0.0}, {"threshold", 0.2}}));
  EXPECT_EQ(c.settings[7].spec.window, 8);
}

// Runs `doc` (seed 3, no grid) with sweeps that repeat the configured parameters of the primary,
// chi2 and ewma, and checks that each raises its configured detector's alarms exactly (and that
// the primary alarms; with `every`, each of the three).
void expect_sweeps_repeat_the_configured_alarms(json doc, bool every) {
  doc.erase("grid");
  doc["seeds"] = {3};
  doc["sweeps"] = {{"primary", {{"threshold", {0.1}}, {"delta", {0.01}}}},
                   {"chi2", {{"threshold", {40}}, {"window", {5}}}},
                   {"ewma", {{"lambda", {0.3}}, {"threshold", {0.004}}}}};
  const Campaign c = parse_campaign(doc);
  const RunRecord r = run_campaign_run(c, 0);
  ASSERT_EQ(r.detections.size(), 6u);
  for (std::size_t i = 0; i < 6; i += 2) {
    SCOPED_TRACE(c.settings[i].label);
    if (every || i == 0) {
      EXPECT_TRUE(r.detections[i].first_alarm.has_value());
    }
    EXPECT_EQ(r.detections[i].first_alarm, r.detections[i + 1].first_alarm);
    EXPECT_EQ(r.detections[i].delay, r.detections[i + 1].delay);
    EXPECT_EQ(r.detections[i].false_alarms, r.detections[i + 1].false_alarms);
  }
}

// A sweep that repeats the configured parameters raises the configured detector's alarms
// exactly: the streamed statistic is the one the loop runs.
TEST(Campaign, ASweepOfTheConfiguredParametersRepeatsTheirAlarms) {
  expect_sweeps_repeat_the_configured_alarms(campaign_doc(), true);
}

// The same through a lossy, late sensor path: a sweep updates where its detector does.
TEST(Campaign, ASweepOfTheConfiguredParametersRepeatsTheirAlarmsThroughTheChannel) {
  json doc = campaign_doc();
  doc["base"]["attacks"].push_back({{"channel", "sensor"},
                                    {"start", 0.5},
                                    {"profile", {{"type", "loss"}, {"probability", 0.3}}}});
  doc["base"]["attacks"].push_back(
      {{"channel", "sensor"},
       {"start", 1.0},
       {"profile", {{"type", "delay"}, {"steps", 1}, {"max_steps", 3}}}});
  expect_sweeps_repeat_the_configured_alarms(doc, false);
}

// Each run is the scenario `tubeguard run` runs: its record agrees with the result of
// run_document's scenario, for runs picked at random.
TEST(Campaign, ARunIsTheScenarioItsDocumentDescribes) {
  const Campaign c = parse_campaign(campaign_doc());
  std::random_device device;
  std::mt19937 pick(device());
  for (int n = 0; n < 3; ++n) {
    const long i = std::uniform_int_distribution<long>(0, c.runs() - 1)(pick);
    SCOPED_TRACE("run " + std::to_string(i));
    const RunRecord r = run_campaign_run(c, i);
    const json result = run_scenario(parse_scenario(run_document(c, i))).document;
    const auto opt = [](const json& j) {
      return j.is_null() ? std::nullopt : std::optional<double>(j.get<double>());
    };
    EXPECT_EQ(r.detections[0].first_alarm, opt(result["first_alarm"]));
    EXPECT_EQ(r.detections[0].delay, opt(result["detection_delay"]));
    EXPECT_EQ(r.detections[0].false_alarms, result["false_alarms"].get<long>());
    for (std::size_t d = 0; d < 2; ++d) {
      const json& w = result["detectors"][d];
      EXPECT_EQ(r.detections[d + 1].first_alarm, opt(w["first_alarm"]));
      EXPECT_EQ(r.detections[d + 1].delay, opt(w["detection_delay"]));
      EXPECT_EQ(r.detections[d + 1].false_alarms, w["false_alarms"].get<long>());
    }
    EXPECT_EQ(r.max_level, result["max_true_level"].get<std::vector<double>>());
    EXPECT_EQ(r.overflow_t.has_value(), !result["overflow"].is_null());
    EXPECT_EQ(r.steps, result["steps"].get<long>());
    EXPECT_EQ(r.solver_failures, result["solver"]["failures"].get<long>());
    EXPECT_EQ(r.mean_iterations, result["solver"]["mean_iterations"].get<double>());
    EXPECT_DOUBLE_EQ(r.attack_free_s, 4.0);
    EXPECT_TRUE(r.attacked);
    // The tracking cost, from nothing but the scenario's samples: of the true levels (both
    // measured here), not of what the attacked sensors read, which the attack holds near the
    // setpoint.
    double iae = 0.0, iae_measured = 0.0;
    RunHooks hooks;
    hooks.sample = [&](const engine::Sample& s) {
      for (int k = 0; k < s.y.size(); ++k) {
        iae += std::abs(s.x[k] - s.setpoint[k]) * 0.1;
        iae_measured += std::abs(s.y[k] - s.setpoint[k]) * 0.1;
      }
    };
    run_scenario(parse_scenario(run_document(c, i)), hooks);
    EXPECT_EQ(r.iae, iae);
    EXPECT_NE(r.iae, iae_measured);
  }
}

TEST(Campaign, ARecordRoundTripsItsRunFileExactly) {
  RunRecord r;
  r.index = 12;
  r.seed = (1ull << 53) - 1;
  r.steps = 80;
  r.detections = {{6.1, 2.1, 0}, {std::nullopt, std::nullopt, 3}};
  r.attack_free_s = 0.1 + 0.2;
  r.attacked = true;
  r.overflow_t = 7.3;
  r.max_level = {1.0 / 3.0, 2.0 / 3.0};
  r.iae = std::nextafter(1.0, 2.0);
  r.ise = 1e-300;
  r.mean_iterations = 7.125;
  r.failure = "non-finite";
  const RunRecord b = record_from_json(json::parse(record_json(r).dump()));
  EXPECT_EQ(record_json(b).dump(), record_json(r).dump());
  EXPECT_EQ(std::memcmp(&b.iae, &r.iae, sizeof r.iae), 0);
  EXPECT_EQ(b.max_level, r.max_level);
  EXPECT_EQ(b.detections[1].false_alarms, 3);
}

TEST(Campaign, RecordWithAnIntegerPastItsTypeIsAJsonError) {
  RunRecord r;
  json j = record_json(r);
  j["steps"] = json::parse("4009223372036854775807");  // read back as a double
  EXPECT_THROW(record_from_json(j), json::exception);
  j["steps"] = 2.5;
  EXPECT_THROW(record_from_json(j), json::exception);
  j["steps"] = 400.0;
  EXPECT_EQ(record_from_json(j).steps, 400);
}

TEST(Campaign, PoissonIntervalIsGarwoods) {
  // Published exact 95% limits of a Poisson mean.
  const struct {
    long n;
    double lo, hi;
  } table[] = {{0, 0.0, 3.68888},
               {1, 0.0253178, 5.57164},
               {2, 0.242209, 7.22468},
               {10, 4.79539, 18.3904},
               {100, 81.3639, 121.627}};
  for (const auto& t : table) {
    const auto [lo, hi] = poisson_interval(t.n);
    EXPECT_NEAR(lo, t.lo, 1e-4 * std::max(1.0, t.lo)) << t.n;
    EXPECT_NEAR(hi, t.hi, 1e-4 * t.hi) << t.n;
  }
}

TEST(Campaign, SummaryCountsDelaysFalseAlarmsAndRunLength) {
  json doc = campaign_doc();
  doc.erase("grid");
  doc["seeds"] = {{"from", 1}, {"count", 4}};
  const Campaign c = parse_campaign(doc);
  SummaryBuilder b(c);
  const double delays[] = {2.0, 1.0, 4.0};
  for (long i = 0; i < 4; ++i) {
    RunRecord r;
    r.index = i;
    r.attacked = true;
    r.attack_free_s = 900.0;  // a quarter hour each: one hour in all
    r.iae = static_cast<double>(i);
    r.overflow_t = i == 0 ? std::optional<double>(5.0) : std::nullopt;
    r.detections.resize(c.settings.size());
    if (i < 3) r.detections[0].delay = delays[i];
    r.detections[0].false_alarms = i == 3 ? 2 : 0;
    b.add(r);
  }
  RunRecord late;
  late.index = 2;
  EXPECT_THROW(b.add(late), std::logic_error);
  const CampaignSummary s = b.finish();
  ASSERT_EQ(s.points.size(), 1u);
  const PointSummary& p = s.points[0];
  EXPECT_EQ(p.runs, 4);
  EXPECT_DOUBLE_EQ(p.overflow_rate, 0.25);
  EXPECT_DOUBLE_EQ(p.iae_mean, 1.5);
  const SettingSummary& x = p.settings[0];
  EXPECT_EQ(x.detected, 3);
  EXPECT_DOUBLE_EQ(x.detection_probability, 0.75);
  EXPECT_EQ(x.delays, (std::vector<double>{1.0, 2.0, 4.0}));
  EXPECT_DOUBLE_EQ(*x.delay_mean, 7.0 / 3.0);
  EXPECT_DOUBLE_EQ(*x.delay_median, 2.0);
  EXPECT_DOUBLE_EQ(*x.delay_p90, 3.6);
  EXPECT_DOUBLE_EQ(*x.delay_max, 4.0);
  EXPECT_DOUBLE_EQ(x.attack_free_hours, 1.0);
  EXPECT_DOUBLE_EQ(x.false_alarms_per_hour, 2.0);
  EXPECT_DOUBLE_EQ(*x.arl0_s, 1800.0);
  EXPECT_NEAR(x.fa_rate_lo, 0.242209, 1e-5);
  EXPECT_NEAR(x.fa_rate_hi, 7.22468, 1e-4);
  EXPECT_FALSE(p.settings[1].arl0_s.has_value());
  // The CSV and JSON say the same.
  const std::string csv = summary_csv(s);
  EXPECT_NE(csv.find("\n0,primary,primary,,4,4,3,0.75,"), std::string::npos) << csv;
  EXPECT_EQ(summary_json(s)["points"][0]["settings"][0]["arl0_s"], 1800.0);
}

}  // namespace
}  // namespace tubeguard::campaign
