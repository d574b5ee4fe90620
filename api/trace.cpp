#include "api/trace.hpp"

#include <array>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <iterator>
#include <map>
#include <variant>

#include "api/json_text.hpp"

namespace tubeguard::api {
namespace {

using engine::sample_fields;
using engine::SampleField;
using Column = Trace::Column;

struct Binding {
  std::string_view field;  // its name in engine::sample_fields
  std::variant<Column Trace::*, std::vector<Column> Trace::*> member;
};

// The sample fields a trace keeps (what plots read).
constexpr Binding kept[] = {
    {"t", &Trace::t},
    {"x", &Trace::x},
    {"y", &Trace::y},
    {"u", &Trace::u},
    {"u_applied", &Trace::u_applied},
    {"ref", &Trace::ref},
    {"residual", &Trace::residual},
    {"cusum", &Trace::cusum},
    {"alarm", &Trace::alarm},
    {"slack", &Trace::slack},
    {"ya", &Trace::ya},
    {"ua", &Trace::ua},
    {"attacks", &Trace::attacks},
    {"tube", &Trace::tube},
    {"radius", &Trace::radius},
    {"delta", &Trace::delta},
    {"threshold", &Trace::threshold},
    {"setpoint", &Trace::setpoint},
    {"response", &Trace::response},
};

constexpr const SampleField* sample_field(std::string_view name) {
  for (const SampleField& f : sample_fields)
    if (f.name == name) return &f;
  return nullptr;
}

constexpr bool all_kept_are_csv_fields() {
  for (const Binding& b : kept)
    if (!sample_field(b.field) || !sample_field(b.field)->in_csv()) return false;
  return true;
}
static_assert(all_kept_are_csv_fields(), "a trace keeps only fields of the samples CSV");

// The binding of each of engine::sample_fields, or null.
constexpr auto bindings = [] {
  std::array<const Binding*, std::size(sample_fields)> out{};
  for (std::size_t f = 0; f < out.size(); ++f)
    for (const Binding& b : kept)
      if (b.field == sample_fields[f].name) out[f] = &b;
  return out;
}();

// The n columns of a kept field (a scalar has one).
Column* columns(Trace& tr, const Binding& b, int n) {
  if (const auto* m = std::get_if<Column Trace::*>(&b.member)) return &(tr.**m);
  std::vector<Column>& family = tr.*std::get<std::vector<Column> Trace::*>(b.member);
  family.resize(static_cast<std::size_t>(n));
  return family.data();
}

// Lines of a text, numbered from 1, without their \n or \r\n.
class Lines {
 public:
  explicit Lines(std::string_view text) : text_(text) {}
  bool next(std::string_view& out) {
    if (pos_ >= text_.size()) return false;
    std::size_t end = text_.find('\n', pos_);
    if (end == std::string_view::npos) end = text_.size();
    out = text_.substr(pos_, end - pos_);
    if (!out.empty() && out.back() == '\r') out.remove_suffix(1);
    pos_ = end + 1;
    ++line_;
    return true;
  }
  // "line N: ", to begin a message about the last line read.
  std::string at() const { return "line " + std::to_string(line_) + ": "; }

 private:
  std::string_view text_;
  std::size_t pos_ = 0;
  long line_ = 0;
};

template <typename F>
void for_each_cell(std::string_view row, F&& f) {
  for (std::size_t b = 0;;) {
    const std::size_t e = row.find(',', b);
    f(row.substr(b, e == std::string_view::npos ? std::string_view::npos : e - b));
    if (e == std::string_view::npos) return;
    b = e + 1;
  }
}

// A decimal of at most 15 digits without exponent ("0", "-12.5", "0.01"), about half the cells
// of a samples file, read exactly and more cheaply than std::from_chars: its digits as an
// integer are a double exactly, and so is the power of ten, so one division rounds correctly.
// False for anything else, which from_chars then reads (or refuses).
bool short_decimal(std::string_view cell, double& out) {
  static constexpr double kPow10[] = {1e0, 1e1, 1e2,  1e3,  1e4,  1e5,  1e6,  1e7,
                                      1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15};
  if (cell.size() > 17) return false;  // a sign, 15 digits and a point at most
  std::size_t i = 0;
  const bool negative = !cell.empty() && cell[0] == '-';
  i += negative;
  std::uint64_t digits = 0;
  int count = 0, fraction = -1;  // fraction: digits after the point, -1 before it
  for (; i < cell.size(); ++i) {
    const char c = cell[i];
    if (c >= '0' && c <= '9') {
      digits = digits * 10 + static_cast<unsigned>(c - '0');
      if (++count > 15) return false;
      if (fraction >= 0) ++fraction;
    } else if (c == '.' && fraction < 0 && count > 0) {
      fraction = 0;
    } else {
      return false;
    }
  }
  if (count == 0 || fraction == 0) return false;
  const double v = static_cast<double>(digits) / kPow10[fraction < 0 ? 0 : fraction];
  out = negative ? -v : v;
  return true;
}

double number(std::string_view cell, const std::string& column, const Lines& lines) {
  double v = 0;
  if (short_decimal(cell, v)) return v;
  const auto r = std::from_chars(cell.data(), cell.data() + cell.size(), v);
  if (!cell.empty() && r.ec == std::errc() && r.ptr == cell.data() + cell.size()) return v;
  if (cell == "nan" || cell == "NaN") return std::nan("");
  throw CsvError(lines.at() + "column '" + column + "': not a number: '" + safe_excerpt(cell, 40) +
                 "'");
}

// Components of a field in a header: per state or output x1, x2, ...; per input u alone, or u1,
// u2, ...
int count(const SampleField& f, const std::map<std::string, std::size_t>& index) {
  const std::string stem(f.name);
  if (f.extent == engine::Extent::inputs && index.count(stem)) return 1;
  int n = 0;
  while (n < engine::kMaxDim && index.count(stem + std::to_string(n + 1))) ++n;
  return n;
}

// The reading a trace keeps of each watching detector: the plots draw statistic / threshold.
constexpr const engine::ReadingField& kKeptReading = *engine::reading_field("level");

// Whether the header has every column of a reading of a detector named stem.
bool has_reading(const std::string& stem, const std::map<std::string, std::size_t>& index) {
  for (const engine::ReadingField& f : engine::reading_fields)
    if (!index.count(stem + std::string(f.suffix))) return false;
  return true;
}

// A name with every column of a reading (engine::reading_fields, api/csv.hpp) is a watching
// detector's; at most as many as a scenario may have, so that a hostile header cannot make many
// columns of it.
void bind_detectors(const std::vector<std::string>& names,
                    std::map<std::string, std::size_t>& index, Trace& tr,
                    std::vector<Column*>& by_index) {
  const std::string_view kept = kKeptReading.suffix;
  for (std::size_t i = 0; i < names.size(); ++i) {
    const std::string& n = names[i];
    if (n.size() <= kept.size() || n.compare(n.size() - kept.size(), kept.size(), kept)) continue;
    const std::string stem = n.substr(0, n.size() - kept.size());
    if (by_index[i] || tr.detector_names.size() >= 16 || !has_reading(stem, index)) continue;
    tr.detector_names.push_back(stem);
  }
  tr.detector_level.resize(tr.detector_names.size());
  for (std::size_t d = 0; d < tr.detector_names.size(); ++d)
    by_index[index[tr.detector_names[d] + std::string(kept)]] = &tr.detector_level[d];
}

// Where each column of the header goes: a column of tr, or null (a column no trace keeps). Per
// state, output and input, the first field of the kind the header has (x; y, else ref, ...; u,
// else u_applied, ...) decides nx, ny and nu.
std::vector<Column*> bind_columns(const std::vector<std::string>& names, Trace& tr) {
  std::map<std::string, std::size_t> index;
  for (std::size_t i = 0; i < names.size(); ++i) index.emplace(names[i], i);
  if (!index.count("t")) throw CsvError("line 1: no column 't'");
  tr.nx = tr.ny = tr.nu = 0;
  for (const SampleField& f : sample_fields) {
    int* n = f.extent == engine::Extent::states    ? &tr.nx
             : f.extent == engine::Extent::outputs ? &tr.ny
             : f.extent == engine::Extent::inputs  ? &tr.nu
                                                   : nullptr;
    if (n && *n == 0) *n = count(f, index);
  }
  std::vector<Column*> by_index(names.size(), nullptr);
  for (std::size_t k = 0; k < std::size(sample_fields); ++k) {
    if (!bindings[k]) continue;
    const int n = sample_fields[k].width(tr.dims());
    Column* cols = columns(tr, *bindings[k], n);
    for (int i = 0; i < n; ++i)
      if (auto it = index.find(sample_fields[k].column(i, n)); it != index.end())
        by_index[it->second] = &cols[i];
  }
  bind_detectors(names, index, tr, by_index);
  return by_index;
}

}  // namespace

void Trace::add(const engine::Sample& s) {
  nx = static_cast<int>(s.x.size());
  ny = static_cast<int>(s.y.size());
  nu = static_cast<int>(s.u.size());
  for (std::size_t k = 0; k < std::size(sample_fields); ++k) {
    if (!bindings[k]) continue;
    const SampleField& f = sample_fields[k];
    const int n = f.size(s);
    Column* cols = columns(*this, *bindings[k], n);
    for (int i = 0; i < n; ++i) cols[i].push_back(f.get(s, i));
  }
  detector_level.resize(s.detectors.size());
  for (std::size_t i = 0; i < s.detectors.size(); ++i)
    detector_level[i].push_back(kKeptReading.get(s.detectors[i]));
}

const Trace::Column* Trace::column(std::string_view field, int i) const {
  for (const Binding& b : kept) {
    if (b.field != field) continue;
    if (const auto* m = std::get_if<Column Trace::*>(&b.member))
      return i == 0 ? &(this->**m) : nullptr;
    const auto& family = this->*std::get<std::vector<Column> Trace::*>(b.member);
    return i >= 0 && i < static_cast<int>(family.size()) ? &family[i] : nullptr;
  }
  return nullptr;
}

Trace parse_samples_csv(std::string_view text) {
  Lines lines(text);
  std::string_view header;
  if (!lines.next(header) || header.empty()) throw CsvError("line 1: no header row");
  std::vector<std::string> names;
  for_each_cell(header, [&](std::string_view name) { names.emplace_back(name); });
  Trace tr;
  const std::vector<Column*> by_index = bind_columns(names, tr);
  // Room for every row up front: columns grown by doubling would copy themselves over again.
  std::size_t rows = 0;
  const char* const end = text.data() + text.size();
  const char* p = static_cast<const char*>(std::memchr(text.data(), '\n', text.size()));
  for (; p; p = static_cast<const char*>(std::memchr(p + 1, '\n', end - p - 1))) ++rows;
  for (Column* col : by_index)
    if (col) col->reserve(rows);

  std::string_view row;
  while (lines.next(row)) {
    if (row.empty()) continue;
    std::size_t fields = 0;
    for_each_cell(row, [&](std::string_view cell) {
      if (fields >= names.size())
        throw CsvError(lines.at() + "more fields than the header's " +
                       std::to_string(names.size()));
      if (Column* col = by_index[fields]) col->push_back(number(cell, names[fields], lines));
      ++fields;
    });
    if (fields != names.size())
      throw CsvError(lines.at() + std::to_string(fields) + " fields, the header has " +
                     std::to_string(names.size()));
    const std::size_t n = tr.t.size();
    if (!std::isfinite(tr.t[n - 1]))
      throw CsvError(lines.at() + "column 't': must be a finite time");
    if (n >= 2 && !(tr.t[n - 1] > tr.t[n - 2])) throw CsvError(lines.at() + "t must increase");
  }
  return tr;
}

}  // namespace tubeguard::api
