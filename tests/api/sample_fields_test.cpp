// The one table of a sample's fields (engine::sample_fields) against every form of a sample:
// each value set to its own number through the table must come back from the store, the CSV
// (read back through a trace) and the JSON, so that a field one form forgets fails here.
#include <gtest/gtest.h>

#include <charconv>
#include <cstdint>
#include <cstring>
#include <iterator>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "api/csv.hpp"
#include "api/live.hpp"
#include "api/trace.hpp"
#include "engine/controller.hpp"
#include "engine/sample.hpp"

namespace tubeguard::api {
namespace {

namespace eng = tubeguard::engine;
using nlohmann::json;

// The members of an aggregate: the most initializers it takes.
struct Any {
  template <typename T>
  operator T() const;
};
template <typename T, typename... A>
constexpr std::size_t Members() {
  if constexpr (requires { T{A{}..., Any{}}; })
    return Members<T, A..., Any>();
  else
    return sizeof...(A);
}
// The watching detectors' readings are the one member outside the table (their columns are
// named after the detectors; tests/api/csv_test.cpp and live_test.cpp cover them).
static_assert(Members<eng::Sample>() == std::size(eng::sample_fields) + 1,
              "every member of engine::Sample needs its row in engine::sample_fields");

// Several inputs, so that input columns are numbered (u1, u2) as well as states and outputs, and
// fewer outputs than states, so that a field of one kind sized as the other shows.
constexpr eng::Dims kDims{4, 3, 2};

// Value i of field number f: its own number for each, exact in every form; flags all `flag`.
double Value(std::size_t f, int i, bool flag) {
  const eng::SampleField& field = eng::sample_fields[f];
  const double n = 100.0 * static_cast<double>(f) + i + 1;
  switch (field.kind()) {
    case eng::Kind::flag:
      return flag ? 1.0 : 0.0;
    case eng::Kind::status:
      return -n;  // a code of no status: the store keeps it all the same
    case eng::Kind::integer:
      return n;
    case eng::Kind::real:
      break;
  }
  return n + 1.0 / 3.0;
}

eng::Sample Distinct(bool flag) {
  eng::Sample s;
  for (std::size_t f = 0; f < std::size(eng::sample_fields); ++f) {
    const eng::SampleField& field = eng::sample_fields[f];
    field.resize(s, kDims);
    for (int i = 0; i < field.width(kDims); ++i) field.set(s, i, Value(f, i, flag));
  }
  return s;
}

std::uint64_t Bits(double v) {
  std::uint64_t b;
  std::memcpy(&b, &v, sizeof b);
  return b;
}

std::string Name(const eng::SampleField& f, int i) { return f.column(i, f.width(kDims)); }

std::vector<std::string> Cells(const std::string& line) {
  std::vector<std::string> out;
  std::stringstream in(line);
  for (std::string cell; std::getline(in, cell, ',');) out.push_back(cell);
  return out;
}

TEST(SampleFields, EachMemberAndNameHasOneRow) {
  std::set<std::string_view> names;
  for (std::size_t a = 0; a < std::size(eng::sample_fields); ++a) {
    EXPECT_TRUE(names.insert(eng::sample_fields[a].name).second)
        << "name " << eng::sample_fields[a].name << " twice";
    for (std::size_t b = a + 1; b < std::size(eng::sample_fields); ++b)
      EXPECT_FALSE(eng::sample_fields[a].member == eng::sample_fields[b].member)
          << eng::sample_fields[a].name << " and " << eng::sample_fields[b].name
          << " are the same member";
  }
}

TEST(SampleFields, SettingEveryValueThroughTheTableReadsItBack) {
  const eng::Sample s = Distinct(true);
  for (std::size_t f = 0; f < std::size(eng::sample_fields); ++f) {
    const eng::SampleField& field = eng::sample_fields[f];
    ASSERT_EQ(field.size(s), field.width(kDims)) << field.name;
    for (int i = 0; i < field.size(s); ++i)
      EXPECT_EQ(Bits(field.get(s, i)), Bits(Value(f, i, true))) << Name(field, i);
  }
}

TEST(SampleFields, StoreGivesBackEveryValue) {
  for (bool flag : {false, true}) {
    SampleStore store(kDims, 4);
    store.push(Distinct(flag));
    ASSERT_EQ(store.size(), 1u);
    const eng::Sample got = store.at(0);
    for (std::size_t f = 0; f < std::size(eng::sample_fields); ++f) {
      const eng::SampleField& field = eng::sample_fields[f];
      ASSERT_EQ(field.size(got), field.width(kDims)) << field.name;
      for (int i = 0; i < field.size(got); ++i)
        EXPECT_EQ(Bits(field.get(got, i)), Bits(Value(f, i, flag)))
            << Name(field, i) << " (flags " << flag << ")";
    }
  }
}

TEST(SampleFields, CsvRowWritesEveryCsvValueUnderItsColumn) {
  const eng::Sample s = Distinct(true);
  std::string row;
  csv_row(s, row);
  std::string header = csv_header(kDims);
  ASSERT_EQ(header.back(), '\n');
  ASSERT_EQ(row.back(), '\n');
  header.pop_back();
  row.pop_back();
  const std::vector<std::string> names = Cells(header), cells = Cells(row);
  ASSERT_EQ(names.size(), cells.size());
  std::size_t c = 0;
  for (std::size_t f = 0; f < std::size(eng::sample_fields); ++f) {
    const eng::SampleField& field = eng::sample_fields[f];
    if (!field.in_csv()) continue;
    for (int i = 0; i < field.width(kDims); ++i, ++c) {
      ASSERT_LT(c, names.size()) << "no column for " << Name(field, i);
      EXPECT_EQ(names[c], Name(field, i));
      const double v = Value(f, i, true);
      if (field.kind() == eng::Kind::status) {
        EXPECT_EQ(cells[c], eng::Nmpc::status_name(static_cast<int>(v))) << names[c];
        continue;
      }
      double got = 0;
      const auto r = std::from_chars(cells[c].data(), cells[c].data() + cells[c].size(), got);
      EXPECT_TRUE(r.ec == std::errc() && r.ptr == cells[c].data() + cells[c].size())
          << names[c] << ": '" << cells[c] << "'";
      EXPECT_EQ(Bits(got), Bits(v)) << names[c] << ": '" << cells[c] << "'";
    }
  }
  EXPECT_EQ(c, names.size()) << "columns of no field";
}

// The CSV columns that no plot reads.
const std::set<std::string_view> kNotInATrace = {"solver_status", "iterations", "missed", "y_age",
                                                 "y_lost",        "u_age",      "u_lost"};

TEST(SampleFields, CsvReadBackAsATraceGivesEveryKeptValue) {
  for (bool flag : {false, true}) {
    const eng::Sample s = Distinct(flag);
    std::string csv = csv_header(kDims);
    csv_row(s, csv);
    const Trace parsed = parse_samples_csv(csv);
    Trace added;
    added.add(s);
    for (const Trace* tr : {&parsed, static_cast<const Trace*>(&added)}) {
      const char* how = tr == &parsed ? "parsed" : "added";
      EXPECT_EQ(tr->nx, kDims.nx) << how;
      EXPECT_EQ(tr->ny, kDims.ny) << how;
      EXPECT_EQ(tr->nu, kDims.nu) << how;
      ASSERT_EQ(tr->size(), 1u) << how;
      for (std::size_t f = 0; f < std::size(eng::sample_fields); ++f) {
        const eng::SampleField& field = eng::sample_fields[f];
        if (!field.in_csv()) continue;
        if (kNotInATrace.count(field.name)) {
          EXPECT_EQ(tr->column(field.name), nullptr) << field.name;
          continue;
        }
        for (int i = 0; i < field.width(kDims); ++i) {
          const Trace::Column* col = tr->column(field.name, i);
          ASSERT_NE(col, nullptr) << how << ": no trace column for " << Name(field, i)
                                  << " (bind it in api/trace.cpp, or list it in kNotInATrace)";
          ASSERT_EQ(col->size(), 1u) << how << ": " << Name(field, i);
          EXPECT_EQ(Bits((*col)[0]), Bits(Value(f, i, flag))) << how << ": " << Name(field, i);
        }
        EXPECT_EQ(tr->column(field.name, field.width(kDims)), nullptr) << field.name;
      }
    }
  }
}

TEST(SampleFields, JsonHasEveryJsonFieldAndNoOther) {
  for (bool flag : {false, true}) {
    const json j = sample_json(Distinct(flag));
    std::size_t fields = 0;
    for (std::size_t f = 0; f < std::size(eng::sample_fields); ++f) {
      const eng::SampleField& field = eng::sample_fields[f];
      const std::string key(field.name);
      if (!field.in_json()) {
        EXPECT_FALSE(j.contains(key)) << key;
        continue;
      }
      ++fields;
      ASSERT_TRUE(j.contains(key)) << key;
      const json& v = j[key];
      if (field.vector()) {
        ASSERT_TRUE(v.is_array()) << key;
        ASSERT_EQ(v.size(), static_cast<std::size_t>(field.width(kDims))) << key;
        for (int i = 0; i < field.width(kDims); ++i)
          EXPECT_EQ(Bits(v[i].get<double>()), Bits(Value(f, i, flag))) << Name(field, i);
        continue;
      }
      const double want = Value(f, 0, flag);
      switch (field.kind()) {
        case eng::Kind::real:
          EXPECT_TRUE(v.is_number_float()) << key;
          EXPECT_EQ(Bits(v.get<double>()), Bits(want)) << key;
          break;
        case eng::Kind::integer:
          EXPECT_TRUE(v.is_number_integer()) << key;
          EXPECT_EQ(v.get<long>(), static_cast<long>(want)) << key;
          break;
        case eng::Kind::flag:
          EXPECT_EQ(v, json(flag)) << key;
          break;
        case eng::Kind::status:
          EXPECT_EQ(v, json(eng::Nmpc::status_name(static_cast<int>(want)))) << key;
          break;
      }
    }
    EXPECT_EQ(j.size(), fields) << j.dump();
  }
}

}  // namespace
}  // namespace tubeguard::api
