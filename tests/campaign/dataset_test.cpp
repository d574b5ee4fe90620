// A campaign as a dataset: the datasheet's column table against the sample tables, the "$" axis
// of whole-scenario patches (points over two plants), gzip's bytes and the size bound.
#include "campaign/dataset.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "api/scenario.hpp"
#include "campaign/campaign.hpp"
#include "campaign/runs_csv.hpp"

namespace tubeguard::campaign {
namespace {

using nlohmann::json;

json two_plants() {
  return json::parse(R"({
    "name": "two-plants",
    "base": {
      "name": "short",
      "plant": {"model": "coupled_tanks", "x0": [0.8, 0.8]},
      "controller": {"horizon": 10, "setpoint": [0.8, 0.8], "tube": {"radius": 0.01}},
      "detector": {"delta": 0.01, "threshold": 0.1},
      "detectors": [{"name": "chi2", "type": "chi2", "residual": "observer", "window": 5,
                     "threshold": 40}],
      "noise": {"sensor_std": [0.002, 0.002]},
      "attacks": [{"channel": "sensor", "index": 0, "start": 4.0,
                   "profile": {"type": "bias", "value": -0.05}}],
      "duration": 8.0
    },
    "grid": {
      "$": [{}, {"plant": {"model": "quadruple_tank", "dt": 0.5, "x0": [0.6, 0.6, 0.0732, 0.0724]},
                 "controller": {"setpoint": [0.6, 0.6]}}],
      "controller.tube.radius": [0.01, 0.02]
    },
    "seeds": [1, 2]
  })");
}

std::string error_path(const json& doc) {
  try {
    parse_campaign(doc);
  } catch (const api::ScenarioError& e) {
    return e.path();
  }
  return "(none)";
}

TEST(Dataset, TheColumnTableDescribesEverySampleCsvFieldAndReading) {
  std::size_t csv_fields = 0;
  for (const engine::SampleField& f : engine::sample_fields) {
    if (!f.in_csv()) continue;
    ++csv_fields;
    bool found = false;
    for (const ColumnDoc& d : sample_column_docs()) found |= d.name == f.name;
    EXPECT_TRUE(found) << "sample field " << f.name << " has no row in sample_column_docs()";
  }
  EXPECT_EQ(sample_column_docs().size(), csv_fields) << "a row describes no CSV field";
  for (const engine::ReadingField& f : engine::reading_fields) {
    bool found = false;
    for (const ColumnDoc& d : reading_column_docs()) found |= d.name == f.name;
    EXPECT_TRUE(found) << "reading field " << f.name << " has no row in reading_column_docs()";
  }
  EXPECT_EQ(reading_column_docs().size(), std::size(engine::reading_fields));
  // The labels the datasheet names as such.
  for (const char* label :
       {"ya", "ua", "attacks", "y_lost", "y_age", "u_lost", "u_age", "missed"}) {
    bool is_label = false;
    for (const ColumnDoc& d : sample_column_docs()) is_label |= d.name == label && d.label;
    EXPECT_TRUE(is_label) << label << " is not marked a label";
  }
}

TEST(Dataset, APatchAxisChangesThePlantBeforeTheOtherAxes) {
  const Campaign c = parse_campaign(two_plants());
  ASSERT_EQ(c.runs(), 8);
  ASSERT_EQ(c.grid.front().path, kPatchAxis);  // "$" sorts first: it varies slowest
  const json run5 = run_document(c, 5);        // point 2: the second patch, radius 0.01
  EXPECT_EQ(run5["plant"]["model"], "quadruple_tank");
  EXPECT_EQ(run5["controller"]["tube"]["radius"], 0.01);
  EXPECT_EQ(run5["controller"]["setpoint"], json({0.6, 0.6}));
  EXPECT_EQ(run_document(c, 1)["plant"]["model"], "coupled_tanks");
  EXPECT_EQ(c.nx, 4);  // the widest plant's states
  const std::string header = runs_csv_header(c);
  EXPECT_NE(header.find("index,$,controller.tube.radius,seed"), std::string::npos) << header;
  EXPECT_NE(header.find("max_level4"), std::string::npos) << header;
  const api::Scenario quad = api::parse_scenario(run5);
  EXPECT_EQ(quad.run.plant.model, "quadruple_tank");
}

TEST(Dataset, APatchThatIsNoObjectOrBreaksTheScenarioNamesItsValue) {
  json d = two_plants();
  d["grid"]["$"][1] = 3;
  EXPECT_EQ(error_path(d), "grid[\"$\"][1]");
  d = two_plants();
  d["grid"]["$"][1]["plant"]["model"] = "no_such_plant";
  EXPECT_EQ(error_path(d), "grid[\"$\"][1]");
  d = two_plants();
  d["grid"]["$"][0] = {{"detectors", json::array()}};
  EXPECT_EQ(error_path(d), "grid[\"$\"]");  // the sweeps are the base's detectors'
}

TEST(Dataset, GzipIsTheSameBytesEveryTimeWithoutNameOrTime) {
  const std::string text = "t,x1\n0,0.5\n0.1,0.25\n";
  const std::string a = gzip(text), b = gzip(text);
  EXPECT_EQ(a, b);
  ASSERT_GE(a.size(), 10u);
  EXPECT_EQ(a.substr(0, 8), std::string("\x1f\x8b\x08\x00\x00\x00\x00\x00", 8));
  const auto path = std::filesystem::temp_directory_path() / "tubeguard-dataset-test.csv.gz";
  std::ofstream(path, std::ios::binary) << a;
  EXPECT_EQ(read_samples(path), text);
  EXPECT_EQ(samples_text_bytes(path), static_cast<double>(text.size()));
  std::filesystem::remove(path);
}

TEST(Dataset, AnEstimateOverTheLimitIsRefusedAndALargeOneCompressed) {
  const Campaign c = parse_campaign(two_plants());
  // 4 runs of 80 steps and 4 of 16, each column 16 bytes.
  const double columns_ct = 34, columns_qt = 39;
  EXPECT_EQ(samples_estimate(c), (4 * 80 * columns_ct + 4 * 16 * columns_qt) * kBytesPerValue);
  DatasetOptions o;
  o.limit = samples_estimate(c) - 1;
  EXPECT_THROW(plan_dataset(c, o), DatasetError);
  o.limit = samples_estimate(c);
  EXPECT_EQ(plan_dataset(c, o)->form, SamplesForm::csv);
  o.gzip = true;
  EXPECT_EQ(plan_dataset(c, o)->form, SamplesForm::gzip);
}

TEST(Dataset, TheTextWrittenPastTheLimitStopsTheRunAndLeavesNoFile) {
  Dataset d;
  d.limit = 400;  // the header and a row or two
  const auto path = std::filesystem::temp_directory_path() / "tubeguard-dataset-limit.csv";
  engine::Sample s;
  s.x = engine::Vec::Zero(2);
  s.y = s.ref = s.setpoint = s.sensor_attack = engine::Vec::Zero(2);
  s.u = s.u_applied = s.actuator_attack = engine::Vec::Zero(1);
  {
    SamplesFile f(path, d, {});
    f.add(s);
    EXPECT_THROW(for (int i = 0; i < 20; ++i) f.add(s), DatasetError);
  }
  EXPECT_FALSE(std::filesystem::exists(path));
  EXPECT_FALSE(std::filesystem::exists(path.string() + ".tmp"));
  EXPECT_GT(d.written.load(), 400);
}

}  // namespace
}  // namespace tubeguard::campaign
