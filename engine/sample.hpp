// What one step records, and the one table of its fields that every form of a sample is written
// from: the packed store, the samples CSV, the JSON samples, the plot columns and the engine's
// own comparisons. A new field is one member and one row.
#pragma once

#include <cstddef>
#include <iterator>
#include <string>
#include <string_view>
#include <type_traits>
#include <variant>
#include <vector>

#include "engine/types.hpp"

namespace tubeguard::engine {

// What a watching detector (engine/detector.hpp) read at one step.
struct DetectorReading {
  double statistic = 0.0;
  double level = 0.0;  // statistic / threshold: an alarm is level > 1
  bool alarm = false;
  // What the statistic took in: |r|, or r' Sigma^-1 r for chi2. Not a column: it lets a
  // campaign run the same statistic with other parameters on the same stream.
  double input = 0.0;
};

// Everything one step k records.
struct Sample {
  long k = 0;
  double t = 0.0;
  Vec x;                  // true state x_k (nx)
  Vec y;                  // measurement y_k: the measured states of x_k + noise_k + y^a_k (ny)
  Vec u;                  // controller's input u*_{0|k} (nu)
  Vec u_applied;          // saturated u_k + u^a_k (nu)
  Vec ref;                // ref[k] (ny; y_0 at k = 0, where no reference exists yet)
  Vec setpoint;           // setpoint in force at k (ny)
  Vec sensor_attack;      // y^a_k (ny)
  Vec actuator_attack;    // u^a_k (nu)
  double residual = 0.0;  // |y_k - ref[k]|_2, 0 at k = 0
  double cusum = 0.0;     // S_{k+1} before any reset
  bool alarm = false;
  double slack = 0.0;  // sum_j max(0, |y*_{j|k} - ref[k+j]| - radius) of the applied plan
  bool tube_active = false;
  bool solver_ok = false;
  int solver_status = 0;
  int iterations = 0;
  double solve_ms = 0.0;  // 0 unless the session was given a clock
  // The parameters in force at k (events and live commands change them), so that a sample
  // stream is self-describing for plots and reports.
  int attacks_active = 0;  // attacks injecting on either channel at k
  bool tube_enabled = false;
  double radius = 0.0;     // epsilon
  double delta = 0.0;      // CUSUM drift
  double threshold = 0.0;  // gamma
  int response = 0;        // where the solve started: 0 the sensors, 1 the model (a response)
  // An external plant's step whose measurement never came (Session::miss): x and y are the
  // controller's prediction, u the input held.
  bool missed = false;
  // The channels (engine/channel.hpp): the age in steps of the measurement the controller used
  // (0 fresh; y and ref are of the step it was taken at) and whether no packet arrived at k (y is
  // then the last one received, held); the same of the input the actuator applied.
  int y_age = 0;
  bool y_lost = false;
  int u_age = 0;
  bool u_lost = false;
  // One reading per watching detector, in the order of RunConfig::detectors. Not in
  // sample_fields: their columns are named after the detectors (reading_fields, api/csv.hpp).
  std::vector<DetectorReading> detectors;
};

// How many values a field holds: one, one per state (nx), per output (ny) or per input (nu).
enum class Extent { one, states, outputs, inputs };
// Where a field appears besides the store, which keeps every field.
enum class Forms { store, json, csv_json };
// How each value of a field is written: a number, an integer, 0/1 (CSV) or true/false (JSON), or
// an Ipopt status (a name in CSV and JSON, its code in the store).
enum class Kind { real, integer, flag, status };

struct SampleField {
  using Member =
      std::variant<long Sample::*, int Sample::*, double Sample::*, bool Sample::*, Vec Sample::*>;
  std::string_view name;  // the JSON key, and the CSV column or stem of its columns
  Member member;
  Extent extent = Extent::one;
  Forms forms = Forms::csv_json;
  bool status = false;  // an int holding an Ipopt status

  constexpr bool in_csv() const { return forms == Forms::csv_json; }
  constexpr bool in_json() const { return forms != Forms::store; }
  constexpr bool vector() const { return std::holds_alternative<Vec Sample::*>(member); }
  constexpr Kind kind() const {
    if (status) return Kind::status;
    if (std::holds_alternative<bool Sample::*>(member)) return Kind::flag;
    if (std::holds_alternative<long Sample::*>(member) ||
        std::holds_alternative<int Sample::*>(member))
      return Kind::integer;
    return Kind::real;
  }
  constexpr int width(const Dims& d) const {
    switch (extent) {
      case Extent::states:
        return d.nx;
      case Extent::outputs:
        return d.ny;
      case Extent::inputs:
        return d.nu;
      case Extent::one:
        break;
    }
    return 1;
  }
  // Values the field holds in s (a vector's size, else 1).
  int size(const Sample& s) const {
    const auto* v = std::get_if<Vec Sample::*>(&member);
    return v ? static_cast<int>((s.**v).size()) : 1;
  }
  // Value i as a double: integers exactly, flags as 0 or 1.
  double get(const Sample& s, int i = 0) const {
    return std::visit(
        [&](auto m) -> double {
          if constexpr (std::is_same_v<decltype(m), Vec Sample::*>)
            return (s.*m)[i];
          else
            return static_cast<double>(s.*m);
        },
        member);
  }
  // Sets value i from a double of get(); a vector must already have its size (resize()).
  void set(Sample& s, int i, double value) const {
    std::visit(
        [&](auto m) {
          using T = std::remove_reference_t<decltype(s.*m)>;
          if constexpr (std::is_same_v<T, Vec>)
            (s.*m)[i] = value;
          else if constexpr (std::is_same_v<T, bool>)
            s.*m = value != 0.0;
          else
            s.*m = static_cast<T>(value);
        },
        member);
  }
  void resize(Sample& s, const Dims& d) const {
    if (const auto* v = std::get_if<Vec Sample::*>(&member)) (s.**v).resize(width(d));
  }
  // Per state and per output always numbered from 1 (x1, x2; y1, y2).
  constexpr bool numbered() const { return extent == Extent::states || extent == Extent::outputs; }
  // The CSV column of value i of n: per state and per output always numbered from 1 (x1, x2),
  // per input numbered only when there are several (u, or u1, u2).
  std::string column(int i, int n) const {
    std::string c(name);
    if (numbered() || n > 1) c += std::to_string(i + 1);
    return c;
  }
};

// Every field, in the order of the samples CSV's columns; the store keeps k first.
inline constexpr SampleField sample_fields[] = {
    {"k", &Sample::k, Extent::one, Forms::json},
    {"t", &Sample::t},
    {"x", &Sample::x, Extent::states},
    {"y", &Sample::y, Extent::outputs},
    {"u", &Sample::u, Extent::inputs},
    {"u_applied", &Sample::u_applied, Extent::inputs},
    {"ref", &Sample::ref, Extent::outputs},
    {"residual", &Sample::residual},
    {"cusum", &Sample::cusum},
    {"alarm", &Sample::alarm},
    {"slack", &Sample::slack},
    {"ya", &Sample::sensor_attack, Extent::outputs},
    {"ua", &Sample::actuator_attack, Extent::inputs},
    {"solver_status", &Sample::solver_status, Extent::one, Forms::csv_json, true},
    {"iterations", &Sample::iterations},
    {"attacks", &Sample::attacks_active},
    {"tube", &Sample::tube_enabled},
    {"radius", &Sample::radius},
    {"delta", &Sample::delta},
    {"threshold", &Sample::threshold},
    {"setpoint", &Sample::setpoint, Extent::outputs},
    {"response", &Sample::response},
    {"missed", &Sample::missed},
    {"y_age", &Sample::y_age},
    {"y_lost", &Sample::y_lost},
    {"u_age", &Sample::u_age},
    {"u_lost", &Sample::u_lost},
    {"tube_active", &Sample::tube_active, Extent::one, Forms::store},
    {"solver_ok", &Sample::solver_ok, Extent::one, Forms::store},
    {"solve_ms", &Sample::solve_ms, Extent::one, Forms::store},
};
static_assert(sample_fields[0].name == "k", "the store finds a row's step in its first value");

// What a watching detector's reading records, one row a value: the store keeps them after the
// sample's fields, the samples CSV names them NAME + suffix, the JSON samples by name. `input`
// is not here: it is no column, and a stored reading does not need it.
struct ReadingField {
  using Member = std::variant<double DetectorReading::*, bool DetectorReading::*>;
  std::string_view name;    // the JSON key
  std::string_view suffix;  // the CSV column is the detector's name and this
  Member member;

  constexpr Kind kind() const {
    return std::holds_alternative<bool DetectorReading::*>(member) ? Kind::flag : Kind::real;
  }
  // The value as a double, a flag as 0 or 1.
  double get(const DetectorReading& r) const {
    return std::visit([&](auto m) { return static_cast<double>(r.*m); }, member);
  }
  void set(DetectorReading& r, double value) const {
    std::visit(
        [&](auto m) {
          using T = std::remove_reference_t<decltype(r.*m)>;
          if constexpr (std::is_same_v<T, bool>)
            r.*m = value != 0.0;
          else
            r.*m = value;
        },
        member);
  }
};

// Every value of a reading, in the order of its CSV columns.
inline constexpr ReadingField reading_fields[] = {
    {"statistic", "_stat", &DetectorReading::statistic},
    {"level", "_level", &DetectorReading::level},
    {"alarm", "_alarm", &DetectorReading::alarm},
};
inline constexpr int kReadingWidth = static_cast<int>(std::size(reading_fields));

// The reading field of a name, or null.
constexpr const ReadingField* reading_field(std::string_view name) {
  for (const ReadingField& f : reading_fields)
    if (f.name == name) return &f;
  return nullptr;
}

// Values of every field of a sample of a plant of dimensions d.
inline int sample_width(const Dims& d) {
  int w = 0;
  for (const SampleField& f : sample_fields) w += f.width(d);
  return w;
}

}  // namespace tubeguard::engine
