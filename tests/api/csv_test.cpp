// Tests of the samples CSV (contract: "Result", --samples): column names, field counts, and
// numbers that read back to the very same doubles.
#include "api/csv.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <initializer_list>
#include <limits>
#include <map>
#include <set>
#include <string>
#include <vector>

#include "engine/session.hpp"

namespace tubeguard::api {
namespace {

namespace eng = tubeguard::engine;

constexpr const char* kContractColumns =
    "t,x1,x2,y1,y2,u,u_applied,ref1,ref2,residual,cusum,alarm,slack";

eng::Vec V(std::initializer_list<double> values) {
  eng::Vec v(static_cast<Eigen::Index>(values.size()));
  Eigen::Index i = 0;
  for (double x : values) v[i++] = x;
  return v;
}

std::vector<std::string> Split(std::string line) {
  if (!line.empty() && line.back() == '\n') line.pop_back();
  std::vector<std::string> out;
  std::size_t begin = 0;
  for (;;) {
    const std::size_t comma = line.find(',', begin);
    out.push_back(line.substr(begin, comma - begin));
    if (comma == std::string::npos) return out;
    begin = comma + 1;
  }
}

std::uint64_t Bits(double v) {
  std::uint64_t b;
  std::memcpy(&b, &v, sizeof b);
  return b;
}

// A coupled-tanks sample at step k of a run with step dt.
eng::Sample TanksSample(long k, double dt = 0.1) {
  eng::Sample s;
  s.k = k;
  s.t = eng::step_time(k, dt);
  s.x = V({0.8, 0.79});
  s.y = V({0.81, 0.78});
  s.u = V({0.0706});
  s.u_applied = V({0.0706});
  s.ref = V({0.8, 0.8});
  s.setpoint = V({0.8, 0.8});
  s.sensor_attack = V({0.0, 0.0});
  s.actuator_attack = V({0.0});
  s.residual = 0.0141;
  s.cusum = 0.004;
  s.slack = 0.0;
  s.solver_ok = true;
  s.iterations = 6;
  return s;
}

// One row of `s` as {column name: field}, using the coupled tanks' header.
std::map<std::string, std::string> Fields(const eng::Sample& s) {
  const std::vector<std::string> names = Split(csv_header({2, 2, 1}));
  std::string row;
  csv_row(s, row);
  const std::vector<std::string> values = Split(row);
  EXPECT_EQ(values.size(), names.size()) << "row: " << row;
  std::map<std::string, std::string> out;
  for (std::size_t i = 0; i < names.size() && i < values.size(); ++i) out[names[i]] = values[i];
  return out;
}

TEST(CsvHeader, StartsWithTheContractColumnsForCoupledTanks) {
  const std::string header = csv_header({2, 2, 1});
  ASSERT_EQ(header.rfind(kContractColumns, 0), 0u)
      << "expected the header to start with \"" << kContractColumns << "\"; got " << header;
  const char next = header[std::strlen(kContractColumns)];
  EXPECT_TRUE(next == ',' || next == '\n')
      << "expected the slack column to end at a separator; got '" << next << "'";
}

TEST(CsvHeader, IsOneLineEndingInANewline) {
  const std::string header = csv_header({2, 2, 1});
  ASSERT_FALSE(header.empty());
  EXPECT_EQ(header.back(), '\n');
  EXPECT_EQ(header.find('\n'), header.size() - 1) << "expected exactly one line";
}

TEST(CsvHeader, ColumnNamesAreUnique) {
  const std::vector<std::string> names = Split(csv_header({2, 2, 1}));
  const std::map<std::string, int> unique = [&] {
    std::map<std::string, int> m;
    for (const auto& n : names) ++m[n];
    return m;
  }();
  EXPECT_EQ(unique.size(), names.size())
      << "expected no repeated column in " << csv_header({2, 2, 1});
}

TEST(CsvHeader, SeveralInputsAreNumbered) {
  const std::string header = csv_header({4, 4, 2});
  EXPECT_EQ(header.rfind("t,x1,x2,x3,x4,y1,y2,y3,y4,u1,u2,u_applied1,u_applied2,ref1,ref2,ref3,"
                         "ref4,residual,cusum,alarm,slack",
                         0),
            0u)
      << "expected numbered columns for 4 outputs and 2 inputs; got " << header;
}

TEST(CsvHeader, StatesOutputsAndInputsEachHaveTheirOwnCount) {
  // The quadruple tank: four levels, two of them measured, two pumps.
  EXPECT_EQ(csv_header({4, 2, 2}),
            "t,x1,x2,x3,x4,y1,y2,u1,u2,u_applied1,u_applied2,ref1,ref2,residual,cusum,alarm,slack,"
            "ya1,ya2,ua1,ua2,solver_status,iterations,attacks,tube,radius,delta,threshold,"
            "setpoint1,setpoint2,response,missed,y_age,y_lost,u_age,u_lost\n");
}

std::string Trimmed(const std::string& line) {
  const std::size_t begin = line.find_first_not_of(' ');
  return begin == std::string::npos ? std::string() : line.substr(begin);
}

// Every header row the documents show (CONTRACT.md, openapi.yaml) is the code's for the coupled
// tanks or the quadruple tank, and an example row under one has as many fields.
TEST(CsvHeader, TheDocumentsShowTheHeadersOfTheCode) {
  std::string tanks = csv_header({2, 2, 1}), quadruple = csv_header({4, 2, 2});
  tanks.pop_back();
  quadruple.pop_back();
  for (const char* path : {TUBEGUARD_CONTRACT, TUBEGUARD_OPENAPI}) {
    std::ifstream in(path);
    ASSERT_TRUE(in) << "cannot read " << path;
    std::vector<std::string> lines;
    for (std::string line; std::getline(in, line);) lines.push_back(Trimmed(line));
    std::set<std::string> shown;
    for (std::size_t i = 0; i < lines.size(); ++i) {
      if (lines[i].rfind("t,x1,", 0) != 0) continue;
      shown.insert(lines[i]);
      EXPECT_TRUE(lines[i] == tanks || lines[i] == quadruple)
          << path << ":" << i + 1 << " shows " << lines[i] << "\nthe code writes " << tanks
          << "\nand for the quadruple tank " << quadruple;
      const std::string next = i + 1 < lines.size() ? lines[i + 1] : "";
      if (!next.empty() && next[0] >= '0' && next[0] <= '9') {
        EXPECT_EQ(Split(next).size(), Split(lines[i]).size())
            << path << ":" << i + 2 << ": " << next;
      }
    }
    EXPECT_TRUE(shown.count(tanks)) << path << " shows no coupled tanks' header";
  }
}

TEST(CsvRow, HasAsManyFieldsAsTheHeader) {
  std::string row;
  csv_row(TanksSample(12), row);
  EXPECT_EQ(Split(row).size(), Split(csv_header({2, 2, 1})).size()) << "row: " << row;
}

TEST(CsvRow, IsOneLineAppendedToTheOutput) {
  std::string out = "existing\n";
  csv_row(TanksSample(1), out);
  csv_row(TanksSample(2), out);
  ASSERT_EQ(out.rfind("existing\n", 0), 0u) << "expected csv_row to append, not overwrite";
  EXPECT_EQ(out.back(), '\n');
  std::size_t lines = 0;
  for (char c : out) lines += c == '\n' ? 1 : 0;
  EXPECT_EQ(lines, 3u) << "expected one line per row: " << out;
}

TEST(CsvRow, NumbersRoundTripExactly) {
  eng::Sample s = TanksSample(7);
  s.x = V({0.1 + 0.2, 1.0 / 3.0});
  s.y = V({-2.5e-17, std::nextafter(1.0, 2.0)});
  s.u = V({std::numeric_limits<double>::denorm_min()});
  s.u_applied = V({std::numeric_limits<double>::max()});
  s.ref = V({-0.0, 123456.789e10});
  s.residual = std::numeric_limits<double>::min();
  s.cusum = 0.30000000000000004;
  s.slack = 1e-300;
  s.sensor_attack = V({-0.3, std::sqrt(2.0)});
  s.actuator_attack = V({-1.0 / 7.0});

  const auto f = Fields(s);
  const std::map<std::string, double> expected = {
      {"x1", s.x[0]},
      {"x2", s.x[1]},
      {"y1", s.y[0]},
      {"y2", s.y[1]},
      {"u", s.u[0]},
      {"u_applied", s.u_applied[0]},
      {"ref1", s.ref[0]},
      {"ref2", s.ref[1]},
      {"residual", s.residual},
      {"cusum", s.cusum},
      {"slack", s.slack},
      {"ya1", s.sensor_attack[0]},
      {"ya2", s.sensor_attack[1]},
      {"ua", s.actuator_attack[0]},
  };
  for (const auto& [column, value] : expected) {
    const auto it = f.find(column);
    ASSERT_NE(it, f.end()) << "expected a column \"" << column << "\"";
    char* end = nullptr;
    const double back = std::strtod(it->second.c_str(), &end);
    EXPECT_EQ(*end, '\0') << "expected \"" << it->second << "\" in " << column << " to be a number";
    EXPECT_EQ(Bits(back), Bits(value))
        << "expected " << column << " = \"" << it->second << "\" to read back to exactly " << value;
  }
}

TEST(CsvRow, AlarmIsZeroOrOne) {
  eng::Sample s = TanksSample(3);
  s.alarm = false;
  EXPECT_EQ(Fields(s)["alarm"], "0");
  s.alarm = true;
  EXPECT_EQ(Fields(s)["alarm"], "1");
}

TEST(CsvRow, TimePrintsAsTheGridTime) {
  EXPECT_EQ(Fields(TanksSample(593))["t"], "59.3") << "expected t = 593 * 0.1 to read 59.3";
  EXPECT_EQ(Fields(TanksSample(3))["t"], "0.3");
  EXPECT_EQ(Fields(TanksSample(0))["t"], "0");
  EXPECT_EQ(Fields(TanksSample(1000))["t"], "100");
}

TEST(CsvRow, TimeRoundTripsExactlyOnTheGrid) {
  for (long k : {0L, 1L, 3L, 593L, 999L, 123457L}) {
    const eng::Sample s = TanksSample(k);
    EXPECT_EQ(Bits(std::strtod(Fields(s)["t"].c_str(), nullptr)), Bits(s.t)) << "k = " << k;
  }
}

// Bug: csv_row prints t with "%.12g", which drops digits once t needs more than 12 significant
// digits (t >= 1000 s on a nanosecond grid). csv.hpp promises every number reads back exactly.
TEST(CsvRow, TimeRoundTripsExactlyForLongRunsWithAFineStep) {
  const eng::Sample s = TanksSample(10001, 0.123456789);  // t = 1234.691346789
  const std::string t = Fields(s)["t"];
  EXPECT_EQ(Bits(std::strtod(t.c_str(), nullptr)), Bits(s.t))
      << "expected t = \"" << t << "\" to read back to exactly 1234.691346789";
}

TEST(CsvRow, TrailingColumnsCarryAttacksSolverStatusAndIterations) {
  eng::Sample s = TanksSample(4);
  s.sensor_attack = V({-0.02, 0.0});
  s.actuator_attack = V({0.5});
  s.iterations = 17;
  const auto f = Fields(s);
  EXPECT_EQ(f.at("ya1"), "-0.02");
  EXPECT_EQ(f.at("ua"), "0.5");
  EXPECT_EQ(f.at("solver_status"), "solved") << "expected status 0 to read \"solved\"";
  EXPECT_EQ(f.at("iterations"), "17");
}

}  // namespace
}  // namespace tubeguard::api

namespace tubeguard::api {
namespace {

TEST(CsvDetectorColumns, FollowTheFixedOnesThreePerDetectorInTheirOrder) {
  const std::string fixed = csv_header({2, 2, 1});
  const std::string header = csv_header({2, 2, 1}, {"obs", "one_step"});
  ASSERT_EQ(header.rfind(fixed.substr(0, fixed.size() - 1), 0), 0u)
      << "the fixed columns must come first, unchanged: " << header;
  EXPECT_EQ(header.substr(fixed.size() - 1),
            ",obs_stat,obs_level,obs_alarm,one_step_stat,one_step_level,one_step_alarm\n");
}

TEST(CsvDetectorColumns, HoldEachReadingExactly) {
  eng::Sample s = TanksSample(3);
  s.detectors = {{0.1 + 0.2, 1.0 / 3.0, true}, {0.0, 0.0, false}};
  const std::vector<std::string> names = Split(csv_header({2, 2, 1}, {"a", "b"}));
  std::string row;
  csv_row(s, row);
  const std::vector<std::string> values = Split(row);
  ASSERT_EQ(values.size(), names.size()) << row;
  std::map<std::string, std::string> f;
  for (std::size_t i = 0; i < names.size(); ++i) f[names[i]] = values[i];
  EXPECT_EQ(std::strtod(f["a_stat"].c_str(), nullptr), 0.1 + 0.2);
  EXPECT_EQ(std::strtod(f["a_level"].c_str(), nullptr), 1.0 / 3.0);
  EXPECT_EQ(f["a_alarm"], "1");
  EXPECT_EQ(f["b_stat"], "0");
  EXPECT_EQ(f["b_alarm"], "0");
}

}  // namespace
}  // namespace tubeguard::api
