// The attacks of a scenario: the channel, the component, the window and the profile (a value
// injected, or a channel effect on the path's packets).
#include <cmath>
#include <optional>

#include "api/scenario_sections.hpp"
#include "api/validate.hpp"

namespace tubeguard::api {

using nlohmann::json;
namespace eng = tubeguard::engine;
using namespace validate;

namespace {

// One parser per profile type; `v` is an object and `start` the attack's start.
eng::Profile parse_bias(const json& v, const std::string& path, double /*start*/) {
  object(v, path, {"type", "value"});
  return eng::Bias{magnitude(required(v, path, "value"), join(path, "value"))};
}

eng::Profile parse_ramp(const json& v, const std::string& path, double /*start*/) {
  object(v, path, {"type", "slope", "limit"});
  eng::Ramp r{magnitude(required(v, path, "slope"), join(path, "slope")), std::nullopt};
  if (const json* l = field(v, "limit"); l && !l->is_null()) {
    r.limit = magnitude(*l, join(path, "limit"));
    if (!(*r.limit * r.slope > 0.0)) fail(join(path, "limit"), "must have the sign of the slope");
  }
  return r;
}

eng::Profile parse_sine(const json& v, const std::string& path, double /*start*/) {
  object(v, path, {"type", "amplitude", "period", "phase"});
  const std::string pp = join(path, "period");
  eng::Sine s{magnitude(required(v, path, "amplitude"), join(path, "amplitude")),
              positive(required(v, path, "period"), pp), 0.0};
  if (s.period < limits::min_period || s.period > limits::max_period)
    fail(pp, "must be between 1e-6 and 1e9");
  if (const json* p = field(v, "phase")) s.phase = magnitude(*p, join(path, "phase"));
  return s;
}

eng::Profile parse_scale(const json& v, const std::string& path, double /*start*/) {
  object(v, path, {"type", "factor"});
  const std::string fp = join(path, "factor");
  const double factor = number(required(v, path, "factor"), fp);
  if (std::abs(factor) > limits::max_factor) fail(fp, "must be between -1e3 and 1e3");
  return eng::Scale{factor};
}

eng::Profile parse_replay(const json& v, const std::string& path, double start) {
  object(v, path, {"type", "record_start", "record_end"});
  eng::Replay r{time_point(required(v, path, "record_start"), join(path, "record_start")),
                time_point(required(v, path, "record_end"), join(path, "record_end"))};
  if (!(r.record_end > r.record_start)) fail(join(path, "record_end"), "must be > record_start");
  if (r.record_end > start + engine::kTimeTolerance)
    fail(join(path, "record_end"),
         "must be <= the attack's start (" + fmt(start) + "): only the past can be replayed");
  return r;
}

eng::Profile parse_series(const json& v, const std::string& path, double /*start*/) {
  object(v, path, {"type", "values", "hold"});
  const json& values = required(v, path, "values");
  const std::string vp = join(path, "values");
  if (!values.is_array() || values.empty()) fail(vp, "must be a non-empty array of numbers");
  eng::Series s;
  s.values.reserve(values.size());
  for (std::size_t i = 0; i < values.size(); ++i)
    s.values.push_back(magnitude(values[i], at(vp, i)));
  if (const json* h = field(v, "hold")) s.hold = boolean(*h, join(path, "hold"));
  return s;
}

// A probability, in [0, 1].
double probability(const json& v, const std::string& path) {
  const double p = number(v, path);
  if (!(p >= 0.0 && p <= 1.0)) fail(path, "must be in [0, 1]");
  return p;
}

// Channel effects: they act on the path's packets, not on a value (engine/channel.hpp).
eng::Profile parse_loss(const json& v, const std::string& path, double /*start*/) {
  object(v, path, {"type", "probability"});
  return eng::Loss{probability(required(v, path, "probability"), join(path, "probability"))};
}

eng::Profile parse_gilbert_elliott(const json& v, const std::string& path, double /*start*/) {
  object(v, path, {"type", "p_good_bad", "p_bad_good", "loss_good", "loss_bad"});
  eng::GilbertElliott g{probability(required(v, path, "p_good_bad"), join(path, "p_good_bad")),
                        probability(required(v, path, "p_bad_good"), join(path, "p_bad_good"))};
  if (const json* l = field(v, "loss_good")) g.loss_good = probability(*l, join(path, "loss_good"));
  if (const json* l = field(v, "loss_bad")) g.loss_bad = probability(*l, join(path, "loss_bad"));
  return g;
}

eng::Profile parse_delay(const json& v, const std::string& path, double /*start*/) {
  object(v, path, {"type", "steps", "max_steps"});
  eng::Delay d{};
  d.steps = static_cast<int>(
      integer(required(v, path, "steps"), join(path, "steps"), 0, eng::kMaxChannelDelay));
  d.max_steps = d.steps;
  if (const json* m = field(v, "max_steps")) {
    const std::string mp = join(path, "max_steps");
    d.max_steps = static_cast<int>(integer(*m, mp, 0, eng::kMaxChannelDelay));
    if (d.max_steps < d.steps) fail(mp, "must be >= steps (" + std::to_string(d.steps) + ")");
  }
  return d;
}

eng::Profile parse_dos(const json& v, const std::string& path, double /*start*/) {
  object(v, path, {"type"});
  return eng::Dos{};
}

eng::Profile parse_profile(const json& v, const std::string& path, double start) {
  if (!v.is_object()) fail(path, std::string("must be an object, not ") + type_name(v));
  const std::string type = string(required(v, path, "type"), join(path, "type"));
  using Parse = eng::Profile (*)(const json&, const std::string&, double);
  static constexpr std::pair<const char*, Parse> kTypes[] = {
      {"bias", parse_bias},     {"ramp", parse_ramp},
      {"sine", parse_sine},     {"scale", parse_scale},
      {"replay", parse_replay}, {"series", parse_series},
      {"loss", parse_loss},     {"gilbert_elliott", parse_gilbert_elliott},
      {"delay", parse_delay},   {"dos", parse_dos}};
  for (const auto& [name, parse] : kTypes)
    if (type == name) return parse(v, path, start);
  std::string names;
  for (const auto& row : kTypes) names += std::string(names.empty() ? "" : ", ") + row.first;
  fail(join(path, "type"), "must be one of " + names + ", not " + in_quotes(type));
}

}  // namespace

eng::AttackConfig parse_attack(const json& v, const std::string& path, int ny, int nu) {
  const json& o = object(v, path, {"channel", "index", "start", "end", "profile"});
  eng::AttackConfig a;
  const std::string channel = string(required(o, path, "channel"), join(path, "channel"));
  if (channel == "sensor") {
    a.channel = eng::Channel::sensor;
  } else if (channel == "actuator") {
    a.channel = eng::Channel::actuator;
  } else {
    fail(join(path, "channel"), "must be \"sensor\" or \"actuator\", not " + in_quotes(channel));
  }
  const int size = a.channel == eng::Channel::sensor ? ny : nu;
  if (const json* x = field(o, "index"))
    a.index = static_cast<int>(integer(*x, join(path, "index"), 0, size - 1));
  a.start = time_point(required(o, path, "start"), join(path, "start"));
  if (const json* e = field(o, "end"); e && !e->is_null()) {
    a.end = time_point(*e, join(path, "end"));
    if (!(*a.end > a.start)) fail(join(path, "end"), "must be > start");
  }
  a.profile = parse_profile(required(o, path, "profile"), join(path, "profile"), a.start);
  return a;
}

void parse_attacks(const json* v, Scenario& s, int ny, int nu) {
  if (!v) return;
  if (!v->is_array()) fail("attacks", std::string("must be an array, not ") + type_name(*v));
  for (std::size_t i = 0; i < v->size(); ++i)
    s.run.attacks.push_back(parse_attack((*v)[i], at("attacks", i), ny, nu));
}

}  // namespace tubeguard::api
