// Tests of api::parse_samples_csv, what `tubeguard plot` reads: a samples CSV written by
// api::csv_header/csv_row reads back to the values Trace::add records, and a bad file is
// refused with a message naming its line and column.
#include <gtest/gtest.h>

#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <initializer_list>
#include <limits>
#include <string>
#include <vector>

#include "api/csv.hpp"
#include "api/trace.hpp"
#include "engine/session.hpp"

namespace tubeguard::api {
namespace {

namespace eng = tubeguard::engine;

eng::Vec V(std::initializer_list<double> values) {
  eng::Vec v(static_cast<Eigen::Index>(values.size()));
  Eigen::Index i = 0;
  for (double x : values) v[i++] = x;
  return v;
}

std::uint64_t Bits(double v) {
  std::uint64_t b;
  std::memcpy(&b, &v, sizeof b);
  return b;
}

// Values that would not survive a lossy number format.
eng::Sample Awkward(long k) {
  eng::Sample s;
  s.k = k;
  s.t = eng::step_time(k, 0.1);
  const double f = 1.0 + k / 7.0;
  s.x = V({0.1 + 0.2 * f, 1.0 / (3.0 * f)});
  s.y = V({-2.5e-17 * f, std::nextafter(f, 2.0 * f)});
  s.u = V({std::numeric_limits<double>::denorm_min() * (k + 1)});
  s.u_applied = V({0.0706 * f});
  s.ref = V({-0.0, 0.8});
  s.setpoint = V({0.8, 0.8 + (k >= 3 ? 0.1 : 0.0)});
  s.sensor_attack = V({0.0, k >= 2 ? -0.05 * f : 0.0});
  s.actuator_attack = V({k >= 2 ? 1.0 / 7.0 : 0.0});
  s.residual = std::sqrt(2.0) * f;
  s.cusum = 0.30000000000000004 * f;
  s.alarm = k % 2 == 1;
  s.slack = 1e-300 * f;
  s.solver_ok = true;
  s.iterations = 5 + static_cast<int>(k);
  s.attacks_active = k >= 2 ? 2 : 0;
  s.tube_enabled = k != 4;
  s.radius = 0.01 * f;
  s.delta = 0.005;
  s.threshold = 0.1 / f;
  return s;
}

std::string Csv(const std::vector<eng::Sample>& samples) {
  std::string out = csv_header({2, 2, 1});
  for (const eng::Sample& s : samples) csv_row(s, out);
  return out;
}

std::string ErrorOf(const std::string& csv) {
  try {
    parse_samples_csv(csv);
  } catch (const CsvError& e) {
    return e.what();
  }
  return "";
}

void ExpectSameColumn(const Trace::Column& got, const Trace::Column& want,
                      const std::string& name) {
  ASSERT_EQ(got.size(), want.size()) << "column " << name;
  for (std::size_t i = 0; i < want.size(); ++i)
    EXPECT_EQ(Bits(got[i]), Bits(want[i]))
        << "column " << name << ", row " << i << ": expected exactly " << want[i] << ", got "
        << got[i];
}

void ExpectSameColumns(const std::vector<Trace::Column>& got,
                       const std::vector<Trace::Column>& want, const std::string& name) {
  ASSERT_EQ(got.size(), want.size()) << "family " << name;
  for (std::size_t i = 0; i < want.size(); ++i)
    ExpectSameColumn(got[i], want[i], name + std::to_string(i + 1));
}

TEST(ParseSamplesCsv, ReadsBackExactlyWhatTraceAddRecords) {
  std::vector<eng::Sample> samples;
  Trace want;
  for (long k = 0; k < 6; ++k) {
    samples.push_back(Awkward(k));
    want.add(samples.back());
  }
  const Trace got = parse_samples_csv(Csv(samples));
  EXPECT_EQ(got.nx, 2);
  EXPECT_EQ(got.nu, 1);
  EXPECT_EQ(got.size(), 6u);
  ExpectSameColumn(got.t, want.t, "t");
  ExpectSameColumn(got.residual, want.residual, "residual");
  ExpectSameColumn(got.cusum, want.cusum, "cusum");
  ExpectSameColumn(got.alarm, want.alarm, "alarm");
  ExpectSameColumn(got.slack, want.slack, "slack");
  ExpectSameColumn(got.attacks, want.attacks, "attacks");
  ExpectSameColumn(got.tube, want.tube, "tube");
  ExpectSameColumn(got.radius, want.radius, "radius");
  ExpectSameColumn(got.delta, want.delta, "delta");
  ExpectSameColumn(got.threshold, want.threshold, "threshold");
  ExpectSameColumns(got.x, want.x, "x");
  ExpectSameColumns(got.y, want.y, "y");
  ExpectSameColumns(got.ref, want.ref, "ref");
  ExpectSameColumns(got.ya, want.ya, "ya");
  ExpectSameColumns(got.u, want.u, "u");
  ExpectSameColumns(got.u_applied, want.u_applied, "u_applied");
  ExpectSameColumns(got.ua, want.ua, "ua");
  ExpectSameColumns(got.setpoint, want.setpoint, "setpoint");
}

TEST(ParseSamplesCsv, ColumnsAreFoundByNameInAnyOrder) {
  const Trace tr = parse_samples_csv("note,residual,t,cusum\nhello,0.5,0,0.25\nworld,0.75,0.1,1\n");
  EXPECT_EQ(tr.t, (Trace::Column{0, 0.1}));
  EXPECT_EQ(tr.residual, (Trace::Column{0.5, 0.75}));
  EXPECT_EQ(tr.cusum, (Trace::Column{0.25, 1}));
  EXPECT_EQ(tr.nx, 0);
  EXPECT_EQ(tr.nu, 0);
  EXPECT_TRUE(tr.x.empty());
  EXPECT_TRUE(tr.radius.empty()) << "expected columns the file lacks to stay empty";
}

TEST(ParseSamplesCsv, FamiliesDecideTheDimensions) {
  const Trace tr =
      parse_samples_csv("t,x1,x2,x3,x4,u1,u2,u_applied1,u_applied2\n0,1,2,3,4,5,6,7,8\n");
  EXPECT_EQ(tr.nx, 4);
  EXPECT_EQ(tr.nu, 2);
  ASSERT_EQ(tr.x.size(), 4u);
  EXPECT_EQ(tr.x[3], Trace::Column{4});
  ASSERT_EQ(tr.u_applied.size(), 2u);
  EXPECT_EQ(tr.u_applied[1], Trace::Column{8});
}

TEST(ParseSamplesCsv, OutputsMayBeFewerThanStates) {
  // The quadruple tank's shape: four levels, two of them measured.
  const Trace tr = parse_samples_csv(csv_header({4, 2, 2}) +
                                     "0,1,2,3,4,5,6,0.1,0.2,0.3,0.4,7,8,0,0,0,0,0,0,0.5,0.6,"
                                     "solved,3,0,1,0.01,0.01,0.1,0.7,0.8,0,0,0,0,0,0\n");
  EXPECT_EQ(tr.nx, 4);
  EXPECT_EQ(tr.ny, 2);
  EXPECT_EQ(tr.nu, 2);
  ASSERT_EQ(tr.x.size(), 4u);
  ASSERT_EQ(tr.y.size(), 2u);
  ASSERT_EQ(tr.ref.size(), 2u);
  ASSERT_EQ(tr.setpoint.size(), 2u);
  EXPECT_EQ(tr.x[3], Trace::Column{4});
  EXPECT_EQ(tr.y[1], Trace::Column{6});
  EXPECT_EQ(tr.ref[1], Trace::Column{8});
  EXPECT_EQ(tr.setpoint[1], Trace::Column{0.8});
}

TEST(ParseSamplesCsv, OutputsWithoutYColumnsAreCountedFromTheNextFamily) {
  const Trace tr = parse_samples_csv("t,x1,x2,x3,ref1,ref2\n0,1,2,3,4,5\n");
  EXPECT_EQ(tr.nx, 3);
  EXPECT_EQ(tr.ny, 2);
  ASSERT_EQ(tr.ref.size(), 2u);
  EXPECT_EQ(tr.ref[1], Trace::Column{5});
}

TEST(ParseSamplesCsv, NanCellsAreReadAsNan) {
  const Trace tr = parse_samples_csv("t,residual\n0,nan\n1,NaN\n2,3\n");
  ASSERT_EQ(tr.residual.size(), 3u);
  EXPECT_TRUE(std::isnan(tr.residual[0]));
  EXPECT_TRUE(std::isnan(tr.residual[1]));
  EXPECT_EQ(tr.residual[2], 3.0);
}

TEST(ParseSamplesCsv, ShortAndLongDecimalsReadAsFromCharsReadsThem) {
  // Short decimals take a faster path than long ones: both must give from_chars's double, bit
  // for bit, and what from_chars refuses stays refused.
  const std::vector<std::string> cells = {"0",
                                          "-0",
                                          "1",
                                          "7",
                                          "0.1",
                                          "0.01",
                                          "-12.5",
                                          "123.456",
                                          "0.3",
                                          "1.7976931",
                                          "000012.50",
                                          "999999999999999",
                                          "0.000000000000001",
                                          "-99999999999999.9",
                                          "4503599627370497",
                                          "0.17499973339985503",
                                          "1e-3",
                                          "2.5E+2",
                                          "1234567890.12345",
                                          "0.30000000000000004",
                                          "3.141592653589793",
                                          "1.",
                                          ".5"};
  std::string csv = "t,residual\n";
  for (std::size_t i = 0; i < cells.size(); ++i) csv += std::to_string(i) + "," + cells[i] + "\n";
  const Trace tr = parse_samples_csv(csv);
  ASSERT_EQ(tr.residual.size(), cells.size());
  for (std::size_t i = 0; i < cells.size(); ++i) {
    double want = 0;
    std::from_chars(cells[i].data(), cells[i].data() + cells[i].size(), want);
    EXPECT_EQ(Bits(tr.residual[i]), Bits(want)) << "cell '" << cells[i] << "'";
  }
  for (const char* bad : {"-", "+1", "1.2.3", "--1", "1-", "-.", "1.5x"})
    EXPECT_NE(ErrorOf(std::string("t,residual\n0,") + bad + "\n").find("not a number"),
              std::string::npos)
        << "cell '" << bad << "'";
}

TEST(ParseSamplesCsv, CrlfLineEndingsBlankLinesAndNoFinalNewlineAreFine) {
  const Trace tr = parse_samples_csv("t,residual\r\n0,1\r\n\r\n0.5,2\r\n1,3");
  EXPECT_EQ(tr.t, (Trace::Column{0, 0.5, 1}));
  EXPECT_EQ(tr.residual, (Trace::Column{1, 2, 3}));
}

TEST(ParseSamplesCsv, HeaderOnlyGivesAnEmptyTrace) {
  EXPECT_EQ(parse_samples_csv(csv_header({2, 2, 1})).size(), 0u);
}

TEST(ParseSamplesCsv, NonNumberNamesTheLineAndTheColumn) {
  const std::string e = ErrorOf("t,x1,residual\n0,0.5,0.1\n0.1,0.6,abc\n");
  EXPECT_NE(e.find("line 3"), std::string::npos) << "expected line 3 named; got: " << e;
  EXPECT_NE(e.find("'residual'"), std::string::npos) << "expected the column named; got: " << e;
  EXPECT_NE(e.find("abc"), std::string::npos) << "expected the bad cell quoted; got: " << e;
}

// A long cell is quoted in part, never cut inside a character, and with no control bytes.
TEST(ParseSamplesCsv, NonNumberIsQuotedSafely) {
  const std::string cell = std::string(37, 'W') + "\xf2\x88\x88\x88\x01";
  const std::string e = ErrorOf("t,x1\n0," + cell + "\n");
  EXPECT_NE(e.find("'" + std::string(37, 'W') + "\xe2\x80\xa6'"), std::string::npos)
      << "expected the cell cut before U+88208, with an ellipsis; got: " << e;
  const std::string e2 = ErrorOf(
      "t,x1\n0,a\x01"
      "b\n");
  EXPECT_NE(e2.find("'a\xef\xbf\xbd"
                    "b'"),
            std::string::npos)
      << e2;
}

TEST(ParseSamplesCsv, EmptyCellIsNotANumber) {
  const std::string e = ErrorOf("t,residual\n0,\n");
  EXPECT_NE(e.find("line 2"), std::string::npos) << e;
  EXPECT_NE(e.find("'residual'"), std::string::npos) << e;
}

TEST(ParseSamplesCsv, BadTimeNamesColumnT) {
  const std::string e = ErrorOf("t,residual\n0,1\n0.1x,2\n");
  EXPECT_NE(e.find("line 3"), std::string::npos) << e;
  EXPECT_NE(e.find("'t'"), std::string::npos) << e;
}

TEST(ParseSamplesCsv, BlankLinesStillCountForLineNumbers) {
  const std::string e = ErrorOf("t,residual\n0,1\n\n0.1,oops\n");
  EXPECT_NE(e.find("line 4"), std::string::npos) << e;
}

TEST(ParseSamplesCsv, TooManyFieldsNamesTheLine) {
  const std::string e = ErrorOf("t,residual\n0,1\n0.1,2,3\n");
  EXPECT_NE(e.find("line 3"), std::string::npos) << e;
  EXPECT_NE(e.find("more fields"), std::string::npos) << e;
}

TEST(ParseSamplesCsv, TooFewFieldsNamesTheLine) {
  const std::string e = ErrorOf("t,x1,residual\n0,1,2\n0.1,2\n");
  EXPECT_NE(e.find("line 3"), std::string::npos) << e;
  EXPECT_NE(e.find("2 fields, the header has 3"), std::string::npos) << e;
}

TEST(ParseSamplesCsv, TimeThatDoesNotIncreaseNamesTheLine) {
  const std::string repeated = ErrorOf("t\n0\n0.1\n0.1\n");
  EXPECT_NE(repeated.find("line 4"), std::string::npos) << repeated;
  EXPECT_NE(repeated.find("t must increase"), std::string::npos) << repeated;
  const std::string backwards = ErrorOf("t\n0\n0.2\n0.1\n");
  EXPECT_NE(backwards.find("line 4"), std::string::npos) << backwards;
}

TEST(ParseSamplesCsv, MissingTimeColumnIsRefused) {
  const std::string e = ErrorOf("x1,x2,residual\n1,2,3\n");
  EXPECT_NE(e.find("line 1"), std::string::npos) << e;
  EXPECT_NE(e.find("'t'"), std::string::npos) << e;
}

TEST(ParseSamplesCsv, EmptyFileIsRefused) {
  EXPECT_NE(ErrorOf("").find("line 1"), std::string::npos);
  EXPECT_NE(ErrorOf("\n0,1\n").find("line 1"), std::string::npos) << "expected an empty header";
}

// Bug: parse_samples_csv takes "inf" (and a NaN first row) in the t column, which it says must
// increase; the plot then fails with "from: the time window must be finite", naming an option
// the user never gave instead of the line and column of the file.
TEST(ParseSamplesCsv, NonFiniteTimeNamesTheLineAndColumnT) {
  const std::string inf = ErrorOf("t,residual\n0,1\n0.1,2\ninf,3\n");
  EXPECT_NE(inf.find("line 4"), std::string::npos) << "expected line 4 named; got: " << inf;
  EXPECT_NE(inf.find("'t'"), std::string::npos) << inf;
  const std::string nan = ErrorOf("t,residual\nnan,1\n");
  EXPECT_NE(nan.find("line 2"), std::string::npos) << "expected line 2 named; got: " << nan;
}

}  // namespace
}  // namespace tubeguard::api
