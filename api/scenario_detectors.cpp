// The watching detectors of a scenario (engine/detector.hpp): which keys apply depends on the
// type and the residual, and a key that does not apply is an error, as a typo would be.
#include <string>
#include <utility>

#include "api/scenario_sections.hpp"
#include "api/validate.hpp"

namespace tubeguard::api {

using nlohmann::json;
namespace eng = tubeguard::engine;
using namespace validate;

namespace {

// The names of detector types and residuals, one table each for the parser and the result.
constexpr std::pair<const char*, eng::DetectorSpec::Type> kDetectorTypes[] = {
    {"cusum", eng::DetectorSpec::Type::cusum},
    {"chi2", eng::DetectorSpec::Type::chi2},
    {"stateless", eng::DetectorSpec::Type::stateless},
    {"ewma", eng::DetectorSpec::Type::ewma}};
constexpr std::pair<const char*, eng::DetectorSpec::Residual> kResiduals[] = {
    {"tube", eng::DetectorSpec::Residual::tube},
    {"one_step", eng::DetectorSpec::Residual::one_step},
    {"observer", eng::DetectorSpec::Residual::observer}};

// The watching detectors (engine/detector.hpp). Which keys apply depends on the type and the
// residual; a key that does not apply is an error, as a typo would be.
using Spec = eng::DetectorSpec;

// A detector's name: it names CSV columns, so a short identifier, unique in the document.
std::string detector_name(const json& o, const std::string& path, const Scenario& s) {
  const std::string np = join(path, "name");
  std::string name = string(required(o, path, "name"), np);
  bool good = !name.empty() && name.size() <= 32 && name[0] >= 'a' && name[0] <= 'z';
  for (char c : name) good = good && ((c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_');
  if (!good)
    fail(np,
         "must be 1 to 32 of a-z, 0-9 and _, starting with a letter (it names CSV columns), "
         "not " +
             in_quotes(name));
  for (const Spec& other : s.run.detectors)
    if (other.name == name) fail(np, "repeats the name of another detector");
  return name;
}

// One name of a table of choices; `choices` lists them for the message.
template <typename T, std::size_t N>
T choice(const json& v, const std::string& path, const std::pair<const char*, T> (&table)[N],
         const char* choices) {
  const std::string name = string(v, path);
  for (const auto& [n, value] : table)
    if (name == n) return value;
  fail(path, std::string("must be one of ") + choices + ", not " + in_quotes(name));
}

// A key that does not apply to the detector's type and residual is an error, as a typo is.
void check_applicable(const json& o, const std::string& path, const Spec& d) {
  const bool chi2 = d.type == Spec::Type::chi2, observer = d.residual == Spec::Residual::observer;
  const std::pair<const char*, bool> applies[] = {{"delta", d.type == Spec::Type::cusum},
                                                  {"reset", d.type != Spec::Type::stateless},
                                                  {"window", chi2},
                                                  {"lambda", d.type == Spec::Type::ewma},
                                                  {"sigma", chi2 && !observer},
                                                  {"process_std", observer},
                                                  {"sensor_std", observer}};
  for (const auto& [key, ok] : applies)
    if (!ok && field(o, key))
      fail(join(path, key), std::string("does not apply to a ") + detector_type_name(d.type) +
                                " detector on the " + detector_residual_name(d.residual) +
                                " residual");
}

// The statistic's numbers, and the filter's and chi2's noise vectors.
void detector_params(const json& o, const std::string& path, Spec& d, int nx, int ny) {
  if (const json* x = field(o, "threshold")) {
    d.threshold = positive_weight(*x, join(path, "threshold"));
  } else if (d.type != Spec::Type::cusum) {
    fail(join(path, "threshold"),
         std::string("is required for a ") + detector_type_name(d.type) + " detector");
  }
  if (const json* x = field(o, "delta")) d.delta = nonnegative_magnitude(*x, join(path, "delta"));
  if (const json* x = field(o, "reset")) d.reset = boolean(*x, join(path, "reset"));
  if (const json* x = field(o, "window"))
    d.window = static_cast<int>(integer(*x, join(path, "window"), 1, limits::max_window));
  if (const json* x = field(o, "lambda")) {
    d.lambda = positive(*x, join(path, "lambda"));
    if (d.lambda > 1.0) fail(join(path, "lambda"), "must be <= 1");
  }
  if (const json* x = field(o, "sigma"))
    d.sigma = vec(*x, join(path, "sigma"), ny, positive_magnitude);
  if (const json* x = field(o, "process_std"))
    d.process_std = vec(*x, join(path, "process_std"), nx, positive_magnitude);
  if (const json* x = field(o, "sensor_std"))
    d.sensor_std = vec(*x, join(path, "sensor_std"), ny, positive_magnitude);
}

// The defaults from the noise must be usable: a zero variance would make Sigma singular.
void check_noise_defaults(const std::string& path, const Spec& d, const Scenario& s) {
  const bool noise_positive = (s.run.noise.sensor_std.array() > 0.0).all();
  const bool observer = d.residual == Spec::Residual::observer;
  if (d.type == Spec::Type::chi2 && !observer && d.sigma.size() == 0 && !noise_positive)
    fail(join(path, "sigma"), "is required when noise.sensor_std has a zero component");
  if (observer && d.sensor_std.size() == 0 && !noise_positive)
    fail(join(path, "sensor_std"), "is required when noise.sensor_std has a zero component");
}

}  // namespace

void parse_detectors(const json* v, Scenario& s, int nx, int ny) {
  if (!v) return;
  if (!v->is_array()) fail("detectors", std::string("must be an array, not ") + type_name(*v));
  if (v->size() > limits::max_detectors)
    fail("detectors", "at most " + std::to_string(limits::max_detectors) + " detectors");
  for (std::size_t i = 0; i < v->size(); ++i) {
    const std::string path = at("detectors", i);
    const json& o = object((*v)[i], path,
                           {"name", "type", "residual", "delta", "threshold", "reset", "window",
                            "lambda", "sigma", "process_std", "sensor_std"});
    Spec d;
    d.name = detector_name(o, path, s);
    d.type = choice(required(o, path, "type"), join(path, "type"), kDetectorTypes,
                    "cusum, chi2, stateless, ewma");
    if (const json* x = field(o, "residual"))
      d.residual = choice(*x, join(path, "residual"), kResiduals, "tube, one_step, observer");
    check_applicable(o, path, d);
    detector_params(o, path, d, nx, ny);
    check_noise_defaults(path, d, s);
    s.run.detectors.push_back(std::move(d));
  }
}

const char* detector_type_name(eng::DetectorSpec::Type t) {
  for (const auto& [name, type] : kDetectorTypes)
    if (type == t) return name;
  return "unknown";
}

const char* detector_residual_name(eng::DetectorSpec::Residual r) {
  for (const auto& [name, residual] : kResiduals)
    if (residual == r) return name;
  return "unknown";
}

}  // namespace tubeguard::api
