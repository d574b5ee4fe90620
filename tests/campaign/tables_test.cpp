// The tables of a campaign's records and summaries: every row of record_fields reaches the record
// file and back and its runs.csv cells, every row of setting_fields its place in summary.json and
// its summary.csv cell, and so every row of point_fields, so that a field added to a struct without
// its row (or the other way round) fails here.
#include <gtest/gtest.h>

#include <algorithm>
#include <string>

#include "campaign/record.hpp"
#include "campaign/runs_csv.hpp"
#include "campaign/summary.hpp"

namespace tubeguard::campaign {
namespace {

using nlohmann::json;

// A record with every field away from its default.
RunRecord full_record() {
  RunRecord r;
  r.index = 3;
  r.seed = (1ULL << 53) - 1;
  r.steps = 120;
  r.detections = {{9.2, 3.2, 1}, {std::nullopt, std::nullopt, 4}};
  r.attack_free_s = 7200.0;
  r.attacked = true;
  r.overflow_t = 10.2;
  r.max_level = {1.0832479906096046, 0.25};
  r.iae = 0.9446946084242425;
  r.ise = 0.16371218503859428;
  r.solver_failures = 2;
  r.mean_iterations = 7.491666666666666;
  r.failure = "non-finite state";
  r.median_solve_ms = 0.25;
  return r;
}

Campaign two_settings() {
  Campaign c;
  c.name = "tables";
  c.seeds = {1, 2, 3, 4};
  c.nx = 2;
  c.settings.resize(2);
  c.settings[0].label = c.settings[0].detector = "primary";
  c.settings[1].label = "primary#1";
  c.settings[1].detector = "primary";
  return c;
}

std::size_t commas(const std::string& line) {
  return static_cast<std::size_t>(std::count(line.begin(), line.end(), ','));
}

TEST(RecordTable, EveryFieldIsAKeyOfTheRecordFileAndReadsBackExactly) {
  const RunRecord r = full_record();
  const json j = record_json(r);
  EXPECT_EQ(j.size(), std::size(record_fields)) << j.dump();
  for (const RecordField& f : record_fields) EXPECT_TRUE(j.contains(std::string(f.name))) << f.name;
  const RunRecord back = record_from_json(json::parse(j.dump()));
  EXPECT_EQ(record_json(back), j);
  for (const RecordField& f : record_fields)
    std::visit([&](auto m) { EXPECT_EQ(back.*m, r.*m) << f.name; }, f.member);
}

TEST(RecordTable, RunsCsvHasACellUnderEveryColumn) {
  const Campaign c = two_settings();
  const RunRecord r = full_record();
  const std::string header = runs_csv_header(c), row = runs_csv_row(c, r);
  EXPECT_EQ(commas(header), commas(row)) << header << row;
  EXPECT_EQ(header,
            "index,seed,primary_first_alarm,primary_delay,primary_false_alarms,"
            "primary#1_first_alarm,primary#1_delay,primary#1_false_alarms,attack_free_hours,"
            "overflow_t,max_level1,max_level2,iae,ise,solver_failures,mean_iterations,failed\n");
  EXPECT_EQ(row,
            "3,9007199254740991,9.2,3.2,1,,,4,2,10.2,1.0832479906096046,0.25,0.9446946084242425,"
            "0.16371218503859428,2,7.491666666666666,1\n");
}

SettingSummary full_setting() {
  SettingSummary x;
  x.label = "primary#2";
  x.detector = "primary";
  x.params = {{"delta", 0.01}, {"threshold", 0.2}};
  x.runs = 4;
  x.attacked = 3;
  x.detected = 2;
  x.detection_probability = 2.0 / 3.0;
  x.delay_mean = 1.5;
  x.delay_median = 1.5;
  x.delay_p90 = 1.9;
  x.delay_max = 2.0;
  x.delays = {1.0, 2.0};
  x.false_alarms = 1;
  x.attack_free_hours = 0.5;
  x.false_alarms_per_hour = 2.0;
  x.fa_rate_lo = 0.05;
  x.fa_rate_hi = 11.1;
  x.arl0_s = 1800.0;
  return x;
}

TEST(SettingTable, EveryFieldHasItsPlaceInSummaryJsonAndItsCellInSummaryCsv) {
  CampaignSummary s;
  s.name = "tables";
  s.runs = 4;
  PointSummary p;
  p.runs = 4;
  p.settings = {full_setting()};
  s.points = {p};
  const json setting = summary_json(s)["points"][0]["settings"][0];
  for (const SettingField& f : setting_fields) {
    const json::json_pointer at{std::string(f.json)};
    ASSERT_TRUE(setting.contains(at)) << f.json;
    EXPECT_FALSE(setting[at].is_null()) << f.json;
  }
  EXPECT_EQ(setting["false_alarms_per_hour_95"], json({0.05, 11.1}));
  EXPECT_EQ(setting["delay"], json({{"mean", 1.5}, {"median", 1.5}, {"p90", 1.9}, {"max", 2.0}}));
  const std::string csv = summary_csv(s);
  const std::string header = csv.substr(0, csv.find('\n') + 1), row = csv.substr(header.size());
  EXPECT_EQ(commas(header), commas(row)) << csv;
  for (const SettingField& f : setting_fields) {
    if (!f.column.empty()) {
      EXPECT_NE(header.find("," + std::string(f.column) + ","), std::string::npos) << f.column;
    }
  }
  EXPECT_EQ(row,
            "0,primary,primary#2,delta=0.01;threshold=0.2,4,3,2,0.6666666666666666,1.5,1.5,1.9,2,1,"
            "0.5,2,0.05,11.1,1800,0,0,0,0,0\n");
}

TEST(PointTable, EveryFieldIsAKeyOfThePointInSummaryJsonAndItsCellInSummaryCsv) {
  CampaignSummary s;
  s.name = "tables";
  s.axes = {"controller.horizon"};
  s.runs = 4;
  PointSummary p;
  p.point = 2;
  p.values = {json(8)};
  p.runs = 4;
  p.overflows = 1;
  p.overflow_rate = 0.25;
  p.iae_mean = 0.5;
  p.ise_mean = 0.125;
  p.solver_failures = 3;
  p.failed_runs = 1;
  p.settings = {full_setting()};
  s.points = {p};
  const json point = summary_json(s)["points"][0];
  // The table's keys and the point's shape (its index, values and settings), and no other.
  EXPECT_EQ(point.size(), std::size(point_fields) + 3) << point.dump();
  for (const PointField& f : point_fields) {
    ASSERT_TRUE(point.contains(std::string(f.json))) << f.json;
    std::visit([&](auto m) { EXPECT_EQ(point[std::string(f.json)], json(p.*m)) << f.json; },
               f.member);
  }
  EXPECT_EQ(point["point"], 2);
  EXPECT_EQ(point["values"], json({8}));
  const std::string csv = summary_csv(s);
  const std::string header = csv.substr(0, csv.find('\n') + 1), row = csv.substr(header.size());
  EXPECT_EQ(commas(header), commas(row)) << csv;
  for (const PointField& f : point_fields) {
    if (!f.column.empty()) {
      EXPECT_NE(header.find("," + std::string(f.column)), std::string::npos) << f.column;
    }
  }
  EXPECT_EQ(header.substr(header.find(",arl0_s")),
            ",arl0_s,overflow_rate,iae_mean,ise_mean,solver_failures,failed_runs\n");
  EXPECT_EQ(row.substr(0, 2), "2,");
  EXPECT_EQ(row.substr(row.find(",1800,")), ",1800,0.25,0.5,0.125,3,1\n");
}

}  // namespace
}  // namespace tubeguard::campaign
