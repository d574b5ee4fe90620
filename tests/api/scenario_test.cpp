// Tests of the scenario contract (api/CONTRACT.md) as implemented by api/scenario:
// the contract's own example, the defaults, and one table row per validation rule.
#include "api/scenario.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <utility>
#include <variant>
#include <vector>

namespace tubeguard::api {
namespace {

using nlohmann::json;
namespace eng = tubeguard::engine;

// The document of the contract, verbatim.
constexpr const char* kContractExample = R"json({
  "name": "sensor-ramp-on-tank-1",
  "description": "The paper's sensor attack: detected within seconds, yet tank 1 still overflows.",
  "plant": {
    "model": "coupled_tanks",
    "params": {"alpha1": 1.75, "alpha2": 0.1544},
    "dt": 0.1,
    "x0": [0.0, 0.0]
  },
  "controller": {
    "horizon": 20,
    "setpoint": [0.8, 0.8],
    "Q": [1.0, 1.0],
    "R": [0.1],
    "terminal_weight": 10.0,
    "u_bounds": [[0.0, 1.0]],
    "y_bounds": [[0.0, 1.0], [0.0, 1.0]],
    "y_bounds_penalty": 1e4,
    "tube": {"enabled": true, "radius": 0.01, "norm": "l2", "soft_penalty": 1e4}
  },
  "detector": {"type": "cusum", "delta": 0.01, "threshold": 0.1},
  "noise": {"sensor_std": [0.002, 0.002], "seed": 7},
  "attacks": [
    {"channel": "sensor", "index": 0, "start": 50.0, "end": null,
     "profile": {"type": "ramp", "slope": -0.02, "limit": -0.3}}
  ],
  "events": [
    {"at": 80.0, "set": {"detector.threshold": 0.2}}
  ],
  "duration": 100.0,
  "expect": {
    "no_alarm_before": 50.0,
    "alarm_between": [50.0, 60.0],
    "overflow": true
  }
})json";

json Example() { return json::parse(kContractExample); }

json Minimal() { return json{{"name", "minimal"}, {"duration", 10.0}}; }

// Parses `doc`, failing the test (with the error) if it is rejected.
Scenario ParseOk(const json& doc, const ParseOptions& options = {}) {
  try {
    return parse_scenario(doc, options);
  } catch (const ScenarioError& e) {
    ADD_FAILURE() << "expected the document to parse, got ScenarioError \"" << e.what() << "\" for "
                  << doc.dump();
    return {};
  }
}

// Applies `edit` to the contract example and parses the result.
Scenario ParseEdited(const std::function<void(json&)>& edit) {
  json doc = Example();
  edit(doc);
  return ParseOk(doc);
}

std::vector<double> ToStd(const eng::Vec& v) { return {v.data(), v.data() + v.size()}; }

// ---------------------------------------------------------------------------------------------
// Invalid documents: {mutation of the contract example, expected path, substring of message}.

using Mutation = std::function<void(json&)>;

// Sets the value at a JSON pointer to the JSON text `value` (creating the key if needed).
Mutation Set(const std::string& pointer, const std::string& value) {
  return [pointer, value](json& doc) { doc[json::json_pointer(pointer)] = json::parse(value); };
}

// Sets the value at a JSON pointer to a value that JSON text cannot spell (inf, NaN).
Mutation SetValue(const std::string& pointer, double value) {
  return [pointer, value](json& doc) { doc[json::json_pointer(pointer)] = value; };
}

// Removes the key at a JSON pointer.
Mutation Erase(const std::string& pointer) {
  return [pointer](json& doc) {
    const json::json_pointer p(pointer);
    doc[p.parent_pointer()].erase(p.back());
  };
}

Mutation Both(Mutation a, Mutation b) {
  return [a, b](json& doc) {
    a(doc);
    b(doc);
  };
}

struct InvalidCase {
  std::string name;  // a sentence in CamelCase: the test's name
  Mutation mutate;
  std::string path;
  std::string message;  // a substring of ScenarioError::message()
};

std::ostream& operator<<(std::ostream& os, const InvalidCase& c) { return os << c.name; }

class InvalidDocument : public testing::TestWithParam<InvalidCase> {};

// The contract's example controller, which is also the default one.
void ExpectPaperController(const eng::ControllerConfig& c) {
  EXPECT_EQ(c.horizon, 20);
  EXPECT_EQ(ToStd(c.setpoint), (std::vector<double>{0.8, 0.8}));
  EXPECT_EQ(ToStd(c.Q), (std::vector<double>{1.0, 1.0}));
  EXPECT_EQ(ToStd(c.R), (std::vector<double>{0.1}));
  EXPECT_DOUBLE_EQ(c.terminal_weight, 10.0);
  ASSERT_EQ(c.u_bounds.size(), 1u);
  EXPECT_EQ(c.u_bounds[0].lo, 0.0);
  EXPECT_EQ(c.u_bounds[0].hi, 1.0);
  ASSERT_EQ(c.y_bounds.size(), 2u);
  for (const auto& b : c.y_bounds) {
    EXPECT_EQ(b.lo, 0.0);
    EXPECT_EQ(b.hi, 1.0);
  }
  EXPECT_EQ(c.y_bounds_penalty, std::optional<double>(1e4));
  EXPECT_TRUE(c.tube.enabled);
  EXPECT_DOUBLE_EQ(c.tube.radius, 0.01);
  EXPECT_EQ(c.tube.norm, eng::TubeNorm::l2);
  EXPECT_EQ(c.tube.soft_penalty, std::optional<double>(1e4));
}

TEST_P(InvalidDocument, IsRejectedNamingTheFieldByPath) {
  const InvalidCase& c = GetParam();
  json doc = Example();
  c.mutate(doc);
  try {
    parse_scenario(doc);
    ADD_FAILURE() << "expected ScenarioError at \"" << c.path << "\" (\"" << c.message
                  << "\"), but the document parsed: " << doc.dump();
  } catch (const ScenarioError& e) {
    EXPECT_EQ(e.path(), c.path) << "expected the error to name \"" << c.path << "\"; got \""
                                << e.what() << "\" for " << doc.dump();
    EXPECT_NE(e.message().find(c.message), std::string::npos)
        << "expected the message at \"" << c.path << "\" to contain \"" << c.message << "\"; got \""
        << e.message() << "\"";
    const std::string what = c.path.empty() ? e.message() : c.path + ": " + e.message();
    EXPECT_EQ(std::string(e.what()), what) << "expected what() to be \"path: message\"";
  }
}

std::string CaseName(const testing::TestParamInfo<InvalidCase>& info) { return info.param.name; }

std::vector<InvalidCase> TopLevelCases() {
  return {
      {"MissingNameIsRequired", Erase("/name"), "name", "is required"},
      {"EmptyNameIsRejected", Set("/name", R"("")"), "name", "must not be empty"},
      {"NumericNameMustBeAString", Set("/name", "5"), "name", "must be a string, not a number"},
      {"OverlongNameIsRejected", Set("/name", "\"" + std::string(201, 'n') + "\""), "name",
       "at most 200 characters"},
      {"NumericDescriptionMustBeAString", Set("/description", "1"), "description",
       "must be a string"},
      {"MissingDurationIsRequired", Erase("/duration"), "duration", "is required"},
      {"NullDurationMustBeANumber", Set("/duration", "null"), "duration",
       "must be a number, not null"},
      {"StringDurationMustBeANumber", Set("/duration", R"("100")"), "duration",
       "must be a number, not a string"},
      {"ZeroDurationMustBePositive", Set("/duration", "0"), "duration", "must be > 0"},
      {"NegativeDurationMustBePositive", Set("/duration", "-5"), "duration", "must be > 0"},
      {"InfiniteDurationMustBeFinite",
       SetValue("/duration", std::numeric_limits<double>::infinity()), "duration",
       "must be finite"},
      {"NaNDurationMustBeFinite", SetValue("/duration", std::nan("")), "duration",
       "must be finite"},
      {"DurationBelowHalfAStepIsTooShort", Set("/duration", "0.04"), "duration",
       "at least one step"},
      {"DurationOfTooManyStepsIsRejected", Set("/duration", "2e6"), "duration",
       "at most 10000000 are allowed"},
      {"UnknownTopLevelKeyIsNamed", Set("/durration", "100"), "durration", "unknown key"},
      {"PlantThatIsANumberMustBeAnObject", Set("/plant", "5"), "plant",
       "must be an object, not a number"},
      {"ControllerThatIsAnArrayMustBeAnObject", Set("/controller", "[]"), "controller",
       "must be an object, not an array"},
      {"NullDetectorMustBeAnObject", Set("/detector", "null"), "detector",
       "must be an object, not null"},
      {"NoiseThatIsAStringMustBeAnObject", Set("/noise", R"("none")"), "noise",
       "must be an object, not a string"},
      {"AttacksThatIsAnObjectMustBeAnArray", Set("/attacks", "{}"), "attacks",
       "must be an array, not an object"},
      {"EventsThatIsANumberMustBeAnArray", Set("/events", "1"), "events",
       "must be an array, not a number"},
      {"ExpectThatIsABooleanMustBeAnObject", Set("/expect", "true"), "expect",
       "must be an object, not a boolean"},
  };
}

std::vector<InvalidCase> PlantCases() {
  return {
      {"UnknownPlantKeyIsNamedByPath", Set("/plant/modle", R"("coupled_tanks")"), "plant.modle",
       "unknown key"},
      {"UnknownPlantParamIsNamedByPath", Set("/plant/params/alpha3", "1"), "plant.params.alpha3",
       "unknown key"},
      {"ParamsThatIsAnArrayMustBeAnObject", Set("/plant/params", "[1.75, 0.1544]"), "plant.params",
       "must be an object, not an array"},
      {"ZeroAlphaMustBePositive", Set("/plant/params/alpha1", "0"), "plant.params.alpha1",
       "must be > 0"},
      {"StringAlphaMustBeANumber", Set("/plant/params/alpha2", R"("0.15")"), "plant.params.alpha2",
       "must be a number, not a string"},
      {"UnknownModelIsRejected", Set("/plant/model", R"("three_tanks")"), "plant.model",
       "unknown model \"three_tanks\""},
      {"NumericModelMustBeAString", Set("/plant/model", "2"), "plant.model", "must be a string"},
      {"ZeroDtMustBePositive", Set("/plant/dt", "0"), "plant.dt", "must be > 0"},
      {"NegativeDtMustBePositive", Set("/plant/dt", "-0.1"), "plant.dt", "must be > 0"},
      {"StringDtMustBeANumber", Set("/plant/dt", R"("0.1")"), "plant.dt",
       "must be a number, not a string"},
      {"ObjectDtMustBeANumber", Set("/plant/dt", "{}"), "plant.dt",
       "must be a number, not an object"},
      {"DtBelowAMicrosecondIsRejected", Set("/plant/dt", "1e-7"), "plant.dt",
       "between 1e-6 and 3600"},
      {"DtAboveAnHourIsRejected", Set("/plant/dt", "3601"), "plant.dt", "between 1e-6 and 3600"},
      {"X0WithThreeComponentsIsRejected", Set("/plant/x0", "[0, 0, 0]"), "plant.x0",
       "must have 2 components, not 3"},
      {"X0WithOneComponentIsRejected", Set("/plant/x0", "[0]"), "plant.x0",
       "must have 2 components, not 1"},
      {"X0ComponentThatIsAStringIsNamedByIndex", Set("/plant/x0", R"([0, "a"])"), "plant.x0[1]",
       "must be a number, not a string"},
      {"X0ThatIsAnObjectIsRejected", Set("/plant/x0", "{}"), "plant.x0",
       "must be a number or an array of numbers, not an object"},
      {"X0Beyond1e6IsRejected", Set("/plant/x0", "[0, -1.5e6]"), "plant.x0[1]",
       "must be between -1e6 and 1e6"},
      {"PlantParamAbove1e6IsRejected", Set("/plant/params/alpha1", "1e308"), "plant.params.alpha1",
       "must be <= 1e6"},
      {"LongUnknownParamIsNamedCutShort", Set("/plant/params/" + std::string(100, 'p'), "1"),
       "plant.params." + std::string(64, 'p') + "\u2026", "unknown key"},
  };
}

std::vector<InvalidCase> ControllerCases() {
  return {
      {"UnknownControllerKeyIsNamedByPath", Set("/controller/horizn", "20"), "controller.horizn",
       "unknown key"},
      {"UnknownTubeKeyIsNamedByPath", Set("/controller/tube/radious", "0.01"),
       "controller.tube.radious", "unknown key"},
      {"UnknownSolverKeyIsNamedByPath", Set("/controller/solver", R"({"maxiter": 10})"),
       "controller.solver.maxiter", "unknown key"},
      {"NonIntegerHorizonIsRejected", Set("/controller/horizon", "20.5"), "controller.horizon",
       "must be an integer"},
      {"HorizonOfOneIsTooShort", Set("/controller/horizon", "1"), "controller.horizon",
       "must be between 2 and 500"},
      {"HorizonAbove500IsTooLong", Set("/controller/horizon", "501"), "controller.horizon",
       "must be between 2 and 500"},
      {"StringHorizonMustBeANumber", Set("/controller/horizon", R"("20")"), "controller.horizon",
       "must be a number, not a string"},
      {"SetpointWithOneComponentIsRejected", Set("/controller/setpoint", "[0.8]"),
       "controller.setpoint", "must have 2 components, not 1"},
      {"SetpointThatIsAStringIsRejected", Set("/controller/setpoint", R"("high")"),
       "controller.setpoint", "must be a number or an array of numbers, not a string"},
      {"QWithThreeComponentsIsRejected", Set("/controller/Q", "[1, 1, 1]"), "controller.Q",
       "must have 2 components, not 3"},
      {"NegativeQComponentIsNamedByIndex", Set("/controller/Q", "[1, -1]"), "controller.Q[1]",
       "must be >= 0"},
      {"RWithTwoComponentsIsRejected", Set("/controller/R", "[0.1, 0.1]"), "controller.R",
       "must have 1 components, not 2"},
      {"NegativeTerminalWeightIsRejected", Set("/controller/terminal_weight", "-1"),
       "controller.terminal_weight", "must be >= 0"},
      {"InputBoundsWithLoAboveHiAreRejected", Set("/controller/u_bounds", "[[1.0, 0.0]]"),
       "controller.u_bounds[0]", "lower bound must be < upper bound"},
      {"InputBoundsWithLoEqualToHiAreRejected", Set("/controller/u_bounds", "[[0.5, 0.5]]"),
       "controller.u_bounds[0]", "lower bound must be < upper bound"},
      {"SinglePairOutputBoundsWithLoAboveHiAreRejected", Set("/controller/y_bounds", "[0.9, 0.1]"),
       "controller.y_bounds", "lower bound must be < upper bound"},
      {"OutputBoundsWithTooFewPairsAreRejected", Set("/controller/y_bounds", "[[0, 1]]"),
       "controller.y_bounds", "must be 2 pairs [lo, hi]"},
      {"OutputBoundWithOneNumberIsNotAPair", Set("/controller/y_bounds", "[[0, 1], [0]]"),
       "controller.y_bounds[1]", "must be a pair [lo, hi]"},
      {"OutputBoundWithStringHiIsNamedByIndex",
       Set("/controller/y_bounds", R"([[0, 1], [0, "1"]])"), "controller.y_bounds[1][1]",
       "must be a number, not a string"},
      {"InputBoundsThatAreAStringAreRejected", Set("/controller/u_bounds", R"("0..1")"),
       "controller.u_bounds", "must be 1 pairs [lo, hi]"},
      {"ZeroOutputBoundsPenaltyIsRejected", Set("/controller/y_bounds_penalty", "0"),
       "controller.y_bounds_penalty", "must be > 0"},
      {"NegativeOutputBoundsPenaltyIsRejected", Set("/controller/y_bounds_penalty", "-1e4"),
       "controller.y_bounds_penalty", "must be > 0"},
      {"TubeThatIsANumberMustBeAnObject", Set("/controller/tube", "0.01"), "controller.tube",
       "must be an object, not a number"},
      {"ZeroTubeRadiusIsRejected", Set("/controller/tube/radius", "0"), "controller.tube.radius",
       "must be > 0"},
      {"TubeNormOtherThanL2OrLinfIsRejected", Set("/controller/tube/norm", R"("l1")"),
       "controller.tube.norm", "must be \"l2\" or \"linf\", not \"l1\""},
      {"NumericTubeEnabledMustBeABoolean", Set("/controller/tube/enabled", "1"),
       "controller.tube.enabled", "must be true or false, not a number"},
      {"ZeroTubeSoftPenaltyIsRejected", Set("/controller/tube/soft_penalty", "0"),
       "controller.tube.soft_penalty", "must be > 0"},
      {"NegativeTubeSoftPenaltyIsRejected", Set("/controller/tube/soft_penalty", "-1"),
       "controller.tube.soft_penalty", "must be > 0"},
      {"ZeroSolverMaxIterIsRejected", Set("/controller/solver", R"({"max_iter": 0})"),
       "controller.solver.max_iter", "must be between 1 and 10000"},
      {"ZeroSolverTolIsRejected", Set("/controller/solver", R"({"tol": 0})"),
       "controller.solver.tol", "must be > 0"},
      {"SolverCpuTimeAboveAnHourIsRejected", Set("/controller/solver", R"({"max_cpu_time": 4000})"),
       "controller.solver.max_cpu_time", "must be <= 3600"},
      {"StringSolverWarmStartMustBeABoolean", Set("/controller/solver", R"({"warm_start": "yes"})"),
       "controller.solver.warm_start", "must be true or false, not a string"},
      {"SolverTolAboveOneIsRejected", Set("/controller/solver", R"({"tol": 2})"),
       "controller.solver.tol", "must be <= 1"},
      {"SolverMuInitAbove1e3IsRejected", Set("/controller/solver", R"({"mu_init": 1e4})"),
       "controller.solver.mu_init", "must be <= 1e3"},
      {"UnknownSolverMethodIsRejected", Set("/controller/solver", R"({"method": "newton"})"),
       "controller.solver.method", "must be \"ipopt\" or \"stagewise\", not \"newton\""},
      {"NumericSolverMethodMustBeAString", Set("/controller/solver", R"({"method": 3})"),
       "controller.solver.method", "must be a string, not a number"},
      {"NullSolverMethodMustBeAString", Set("/controller/solver", R"({"method": null})"),
       "controller.solver.method", "must be a string, not null"},
      {"SetpointBeyond1e6IsRejected", Set("/controller/setpoint", "[0.8, 1e7]"),
       "controller.setpoint[1]", "must be between -1e6 and 1e6"},
      {"QAbove1e12IsRejected", Set("/controller/Q", "[1e13, 1]"), "controller.Q[0]",
       "must be <= 1e12"},
      {"RAbove1e12IsRejected", Set("/controller/R", "1e300"), "controller.R", "must be <= 1e12"},
      {"TerminalWeightAbove1e12IsRejected", Set("/controller/terminal_weight", "2e12"),
       "controller.terminal_weight", "must be <= 1e12"},
      {"InputBoundBeyond1e6IsRejected", Set("/controller/u_bounds", "[[0, 1e308]]"),
       "controller.u_bounds[0][1]", "must be between -1e6 and 1e6"},
      {"OutputBoundBeyond1e6IsRejected", Set("/controller/y_bounds", "[-1e7, 1]"),
       "controller.y_bounds[0]", "must be between -1e6 and 1e6"},
      {"OutputBoundsPenaltyAbove1e12IsRejected", Set("/controller/y_bounds_penalty", "1e13"),
       "controller.y_bounds_penalty", "must be <= 1e12"},
      {"TubeSoftPenaltyAbove1e12IsRejected", Set("/controller/tube/soft_penalty", "1e300"),
       "controller.tube.soft_penalty", "must be <= 1e12"},
      {"TubeRadiusBelow1e9IsRejected", Set("/controller/tube/radius", "1e-300"),
       "controller.tube.radius", "must be between 1e-9 and 1e6"},
      {"TubeRadiusAbove1e6IsRejected", Set("/controller/tube/radius", "1e7"),
       "controller.tube.radius", "must be between 1e-9 and 1e6"},
  };
}

std::vector<InvalidCase> DetectorAndNoiseCases() {
  return {
      {"UnknownDetectorKeyIsNamedByPath", Set("/detector/thresold", "0.1"), "detector.thresold",
       "unknown key"},
      {"DetectorTypeOtherThanCusumIsRejected", Set("/detector/type", R"("ewma")"), "detector.type",
       "must be \"cusum\", not \"ewma\""},
      {"NegativeDeltaIsRejected", Set("/detector/delta", "-0.01"), "detector.delta",
       "must be >= 0"},
      {"ZeroThresholdIsRejected", Set("/detector/threshold", "0"), "detector.threshold",
       "must be > 0"},
      {"UnknownNoiseKeyIsNamedByPath", Set("/noise/sed", "7"), "noise.sed", "unknown key"},
      {"SensorStdWithOneComponentIsRejected", Set("/noise/sensor_std", "[0.002]"),
       "noise.sensor_std", "must have 2 components, not 1"},
      {"NegativeSensorStdIsNamedByIndex", Set("/noise/sensor_std", "[-0.1, 0.002]"),
       "noise.sensor_std[0]", "must be >= 0"},
      {"NegativeSeedIsRejected", Set("/noise/seed", "-1"), "noise.seed", "must be between 0 and"},
      {"FractionalSeedIsRejected", Set("/noise/seed", "1.5"), "noise.seed", "must be an integer"},
      {"SensorStdOf1e308IsRejected", Set("/noise/sensor_std", "[0.002, 1e308]"),
       "noise.sensor_std[1]", "must be <= 1e6"},
      {"DeltaAbove1e6IsRejected", Set("/detector/delta", "1e7"), "detector.delta",
       "must be <= 1e6"},
      {"ThresholdAbove1e12IsRejected", Set("/detector/threshold", "1e300"), "detector.threshold",
       "must be <= 1e12"},
      {"LongDetectorTypeIsEchoedCutShort",
       Set("/detector/type", "\"" + std::string(300, 't') + "\""), "detector.type",
       "not \"" + std::string(64, 't') + "\u2026\""},
  };
}

std::vector<InvalidCase> AttackCases() {
  const std::string p = "/attacks/0/profile";
  return {
      {"UnknownAttackKeyIsNamedByPath", Set("/attacks/0/chanel", R"("sensor")"),
       "attacks[0].chanel", "unknown key"},
      {"UnknownProfileKeyIsNamedByPath", Set(p + "/slop", "1"), "attacks[0].profile.slop",
       "unknown key"},
      {"KeyOfAnotherProfileIsUnknown", Set(p, R"({"type": "bias", "value": 0.1, "slope": 1})"),
       "attacks[0].profile.slope", "unknown key"},
      {"AttackThatIsANumberMustBeAnObject", Set("/attacks/0", "1"), "attacks[0]",
       "must be an object, not a number"},
      {"SecondAttackIsNamedByItsIndex",
       Set("/attacks/1", R"({"channel": "sensor", "start": 1, "profile": {"type": "bias"}})"),
       "attacks[1].profile.value", "is required"},
      {"MissingChannelIsRequired", Erase("/attacks/0/channel"), "attacks[0].channel",
       "is required"},
      {"UnknownChannelIsRejected", Set("/attacks/0/channel", R"("network")"), "attacks[0].channel",
       "must be \"sensor\" or \"actuator\", not \"network\""},
      {"SensorIndexBeyondOutputsIsRejected", Set("/attacks/0/index", "2"), "attacks[0].index",
       "must be between 0 and 1"},
      {"ActuatorIndexBeyondInputsIsRejected",
       Both(Set("/attacks/0/channel", R"("actuator")"), Set("/attacks/0/index", "1")),
       "attacks[0].index", "must be between 0 and 0"},
      {"NegativeIndexIsRejected", Set("/attacks/0/index", "-1"), "attacks[0].index",
       "must be between 0 and 1"},
      {"FractionalIndexIsRejected", Set("/attacks/0/index", "0.5"), "attacks[0].index",
       "must be an integer"},
      {"MissingStartIsRequired", Erase("/attacks/0/start"), "attacks[0].start", "is required"},
      {"NegativeStartIsRejected", Set("/attacks/0/start", "-1"), "attacks[0].start",
       "must be >= 0"},
      {"StringStartMustBeANumber", Set("/attacks/0/start", R"("50")"), "attacks[0].start",
       "must be a number, not a string"},
      {"EndAtStartIsRejected", Set("/attacks/0/end", "50"), "attacks[0].end", "must be > start"},
      {"EndBeforeStartIsRejected", Set("/attacks/0/end", "40"), "attacks[0].end",
       "must be > start"},
      {"MissingProfileIsRequired", Erase(p), "attacks[0].profile", "is required"},
      {"ProfileThatIsAStringMustBeAnObject", Set(p, R"("ramp")"), "attacks[0].profile",
       "must be an object, not a string"},
      {"MissingProfileTypeIsRequired", Erase(p + "/type"), "attacks[0].profile.type",
       "is required"},
      {"UnknownProfileTypeIsRejected", Set(p + "/type", R"("step")"), "attacks[0].profile.type",
       "must be one of bias, ramp, sine, scale, replay, series, loss, gilbert_elliott, delay, dos, "
       "not "
       "\"step\""},
      {"RampWithoutSlopeIsRejected", Erase(p + "/slope"), "attacks[0].profile.slope",
       "is required"},
      {"RampLimitWithTheOppositeSignIsRejected", Set(p + "/limit", "0.3"),
       "attacks[0].profile.limit", "must have the sign of the slope"},
      {"RampLimitOfZeroIsRejected", Set(p + "/limit", "0"), "attacks[0].profile.limit",
       "must have the sign of the slope"},
      {"BiasWithoutValueIsRejected", Set(p, R"({"type": "bias"})"), "attacks[0].profile.value",
       "is required"},
      {"SineWithZeroPeriodIsRejected", Set(p, R"({"type": "sine", "amplitude": 0.1, "period": 0})"),
       "attacks[0].profile.period", "must be > 0"},
      {"SineWithNegativePeriodIsRejected",
       Set(p, R"({"type": "sine", "amplitude": 0.1, "period": -2})"), "attacks[0].profile.period",
       "must be > 0"},
      {"SineWithoutAmplitudeIsRejected", Set(p, R"({"type": "sine", "period": 2})"),
       "attacks[0].profile.amplitude", "is required"},
      {"ScaleWithStringFactorIsRejected", Set(p, R"({"type": "scale", "factor": "2"})"),
       "attacks[0].profile.factor", "must be a number, not a string"},
      {"ReplayEndingAfterTheAttackStartIsRejected",
       Set(p, R"({"type": "replay", "record_start": 10, "record_end": 60})"),
       "attacks[0].profile.record_end", "must be <= the attack's start (50)"},
      {"ReplayOfAnEmptyWindowIsRejected",
       Set(p, R"({"type": "replay", "record_start": 10, "record_end": 10})"),
       "attacks[0].profile.record_end", "must be > record_start"},
      {"ReplayEndingBeforeItsStartIsRejected",
       Set(p, R"({"type": "replay", "record_start": 20, "record_end": 10})"),
       "attacks[0].profile.record_end", "must be > record_start"},
      {"ReplayWithoutRecordStartIsRejected", Set(p, R"({"type": "replay", "record_end": 10})"),
       "attacks[0].profile.record_start", "is required"},
      {"EmptySeriesIsRejected", Set(p, R"({"type": "series", "values": []})"),
       "attacks[0].profile.values", "must be a non-empty array of numbers"},
      {"SeriesThatIsANumberIsRejected", Set(p, R"({"type": "series", "values": 0.1})"),
       "attacks[0].profile.values", "must be a non-empty array of numbers"},
      {"SeriesValueThatIsAStringIsNamedByIndex",
       Set(p, R"({"type": "series", "values": [0.1, "x"]})"), "attacks[0].profile.values[1]",
       "must be a number, not a string"},
      {"SeriesHoldThatIsAStringIsRejected",
       Set(p, R"({"type": "series", "values": [0.1], "hold": "yes"})"), "attacks[0].profile.hold",
       "must be true or false"},
      {"ScaleFactorOf1e308IsRejected", Set(p, R"({"type": "scale", "factor": 1e308})"),
       "attacks[0].profile.factor", "must be between -1e3 and 1e3"},
      {"BiasBeyond1e6IsRejected", Set(p, R"({"type": "bias", "value": -2e6})"),
       "attacks[0].profile.value", "must be between -1e6 and 1e6"},
      {"RampSlopeBeyond1e6IsRejected", Set(p + "/slope", "-1e300"), "attacks[0].profile.slope",
       "must be between -1e6 and 1e6"},
      {"RampLimitBeyond1e6IsRejected", Set(p + "/limit", "-1e300"), "attacks[0].profile.limit",
       "must be between -1e6 and 1e6"},
      {"SineAmplitudeBeyond1e6IsRejected",
       Set(p, R"({"type": "sine", "amplitude": 1e300, "period": 2})"),
       "attacks[0].profile.amplitude", "must be between -1e6 and 1e6"},
      {"SinePeriodBelowAMicrosecondIsRejected",
       Set(p, R"({"type": "sine", "amplitude": 0.1, "period": 1e-300})"),
       "attacks[0].profile.period", "must be between 1e-6 and 1e9"},
      {"SinePeriodAbove1e9IsRejected",
       Set(p, R"({"type": "sine", "amplitude": 0.1, "period": 1e10})"), "attacks[0].profile.period",
       "must be between 1e-6 and 1e9"},
      {"SinePhaseBeyond1e6IsRejected",
       Set(p, R"({"type": "sine", "amplitude": 0.1, "period": 2, "phase": 1e300})"),
       "attacks[0].profile.phase", "must be between -1e6 and 1e6"},
      {"SeriesValueBeyond1e6IsNamedByIndex",
       Set(p, R"({"type": "series", "values": [0.1, 1e308]})"), "attacks[0].profile.values[1]",
       "must be between -1e6 and 1e6"},
      {"StartAfter1e9IsRejected", Set("/attacks/0/start", "1e300"), "attacks[0].start",
       "must be <= 1e9"},
      {"EndAfter1e9IsRejected", Set("/attacks/0/end", "2e9"), "attacks[0].end", "must be <= 1e9"},
      {"ReplayStartAfter1e9IsRejected",
       Set(p, R"({"type": "replay", "record_start": 1e300, "record_end": 1e301})"),
       "attacks[0].profile.record_start", "must be <= 1e9"},
      {"LongProfileTypeIsEchoedCutShort", Set(p + "/type", "\"" + std::string(100, 'x') + "\""),
       "attacks[0].profile.type", "not \"" + std::string(64, 'x') + "\u2026\""},
      // Channel effects.
      {"LossWithoutProbabilityIsRejected", Set(p, R"({"type": "loss"})"),
       "attacks[0].profile.probability", "is required"},
      {"LossProbabilityAboveOneIsRejected", Set(p, R"({"type": "loss", "probability": 1.5})"),
       "attacks[0].profile.probability", "must be in [0, 1]"},
      {"NegativeLossProbabilityIsRejected", Set(p, R"({"type": "loss", "probability": -0.1})"),
       "attacks[0].profile.probability", "must be in [0, 1]"},
      {"LossProbabilityThatIsAStringIsRejected",
       Set(p, R"({"type": "loss", "probability": "0.1"})"), "attacks[0].profile.probability",
       "must be a number, not a string"},
      {"UnknownLossKeyIsNamedByPath", Set(p, R"({"type": "loss", "probability": 0.1, "p": 1})"),
       "attacks[0].profile.p", "unknown key"},
      {"GilbertElliottWithoutPGoodBadIsRejected",
       Set(p, R"({"type": "gilbert_elliott", "p_bad_good": 0.5})"), "attacks[0].profile.p_good_bad",
       "is required"},
      {"GilbertElliottWithoutPBadGoodIsRejected",
       Set(p, R"({"type": "gilbert_elliott", "p_good_bad": 0.5})"), "attacks[0].profile.p_bad_good",
       "is required"},
      {"GilbertElliottPGoodBadAboveOneIsRejected",
       Set(p, R"({"type": "gilbert_elliott", "p_good_bad": 2, "p_bad_good": 0.5})"),
       "attacks[0].profile.p_good_bad", "must be in [0, 1]"},
      {"NegativeGilbertElliottPBadGoodIsRejected",
       Set(p, R"({"type": "gilbert_elliott", "p_good_bad": 0.1, "p_bad_good": -1})"),
       "attacks[0].profile.p_bad_good", "must be in [0, 1]"},
      {"GilbertElliottLossGoodAboveOneIsRejected",
       Set(p, R"({"type": "gilbert_elliott", "p_good_bad": 0.1, "p_bad_good": 0.5,
                  "loss_good": 1.01})"),
       "attacks[0].profile.loss_good", "must be in [0, 1]"},
      {"GilbertElliottLossBadThatIsNullIsRejected",
       Set(p, R"({"type": "gilbert_elliott", "p_good_bad": 0.1, "p_bad_good": 0.5,
                  "loss_bad": null})"),
       "attacks[0].profile.loss_bad", "must be a number, not null"},
      {"UnknownGilbertElliottKeyIsNamedByPath",
       Set(p, R"({"type": "gilbert_elliott", "p_good_bad": 0.1, "p_bad_good": 0.5,
                  "probability": 0.1})"),
       "attacks[0].profile.probability", "unknown key"},
      {"DelayWithoutStepsIsRejected", Set(p, R"({"type": "delay", "max_steps": 3})"),
       "attacks[0].profile.steps", "is required"},
      {"NegativeDelayIsRejected", Set(p, R"({"type": "delay", "steps": -1})"),
       "attacks[0].profile.steps", "must be between 0 and 100"},
      {"DelayAbove100StepsIsRejected", Set(p, R"({"type": "delay", "steps": 101})"),
       "attacks[0].profile.steps", "must be between 0 and 100"},
      {"FractionalDelayIsRejected", Set(p, R"({"type": "delay", "steps": 2.5})"),
       "attacks[0].profile.steps", "must be an integer"},
      {"DelayInSecondsAsAStringIsRejected", Set(p, R"({"type": "delay", "steps": "5"})"),
       "attacks[0].profile.steps", "must be a number, not a string"},
      {"DelayMaxStepsBelowStepsIsRejected",
       Set(p, R"({"type": "delay", "steps": 5, "max_steps": 4})"), "attacks[0].profile.max_steps",
       "must be >= steps (5)"},
      {"DelayMaxStepsAbove100IsRejected",
       Set(p, R"({"type": "delay", "steps": 5, "max_steps": 1000})"),
       "attacks[0].profile.max_steps", "must be between 0 and 100"},
      {"FractionalDelayMaxStepsIsRejected",
       Set(p, R"({"type": "delay", "steps": 1, "max_steps": 2.5})"), "attacks[0].profile.max_steps",
       "must be an integer"},
      {"UnknownDelayKeyIsNamedByPath", Set(p, R"({"type": "delay", "steps": 1, "seconds": 1})"),
       "attacks[0].profile.seconds", "unknown key"},
      {"DosWithAnyOtherKeyIsRejected", Set(p, R"({"type": "dos", "probability": 1})"),
       "attacks[0].profile.probability", "unknown key"},
      {"ChannelEffectOnASecondAttackIsNamedByItsIndex",
       Set("/attacks/1", R"({"channel": "actuator", "start": 1,
                             "profile": {"type": "loss", "probability": 7}})"),
       "attacks[1].profile.probability", "must be in [0, 1]"},
      {"ChannelEffectIndexIsStillBounded",
       Set("/attacks/0", R"({"channel": "sensor", "index": 2, "start": 1,
                             "profile": {"type": "dos"}})"),
       "attacks[0].index", "must be between 0 and 1"},
  };
}

std::vector<InvalidCase> EventCases() {
  return {
      {"UnknownEventKeyIsNamedByPath", Set("/events/0/when", "80"), "events[0].when",
       "unknown key"},
      {"EventThatIsAnArrayMustBeAnObject", Set("/events/0", "[80]"), "events[0]",
       "must be an object, not an array"},
      {"MissingEventTimeIsRequired", Erase("/events/0/at"), "events[0].at", "is required"},
      {"NegativeEventTimeIsRejected", Set("/events/0/at", "-1"), "events[0].at", "must be >= 0"},
      {"MissingEventSetIsRequired", Erase("/events/0/set"), "events[0].set", "is required"},
      {"EmptyEventSetIsRejected", Set("/events/0/set", "{}"), "events[0].set",
       "must be a non-empty object of parameter: value"},
      {"EventSetThatIsAnArrayIsRejected", Set("/events/0/set", R"(["detector.threshold"])"),
       "events[0].set", "must be a non-empty object"},
      {"UnknownEventParameterIsNamedByPath", Set("/events/0/set", R"({"detector.thresh": 0.2})"),
       "events[0].set.detector.thresh", "unknown parameter (settable: "},
      {"EventThresholdThatIsAStringIsRejected",
       Set("/events/0/set", R"({"detector.threshold": "high"})"),
       "events[0].set.detector.threshold", "must be a number, not a string"},
      {"EventThresholdOfZeroIsRejected", Set("/events/0/set", R"({"detector.threshold": 0})"),
       "events[0].set.detector.threshold", "must be > 0"},
      {"EventTubeEnabledThatIsANumberIsRejected",
       Set("/events/0/set", R"({"controller.tube.enabled": 1})"),
       "events[0].set.controller.tube.enabled", "must be true or false, not a number"},
      {"EventTubeRadiusOfZeroIsRejected", Set("/events/0/set", R"({"controller.tube.radius": 0})"),
       "events[0].set.controller.tube.radius", "must be > 0"},
      {"EventSetpointWithOneComponentIsRejected",
       Set("/events/0/set", R"({"controller.setpoint": [0.5]})"),
       "events[0].set.controller.setpoint", "must have 2 components, not 1"},
      {"EventNegativeDeltaIsRejected", Set("/events/0/set", R"({"detector.delta": -1})"),
       "events[0].set.detector.delta", "must be >= 0"},
      {"EventNegativeSensorStdIsNamedByIndex",
       Set("/events/0/set", R"({"noise.sensor_std": [0, -1]})"),
       "events[0].set.noise.sensor_std[1]", "must be >= 0"},
      {"EventSensorStdOf1e308IsRejected", Set("/events/0/set", R"({"noise.sensor_std": 1e308})"),
       "events[0].set.noise.sensor_std", "must be <= 1e6"},
      {"EventTubeRadiusBelow1e9IsRejected",
       Set("/events/0/set", R"({"controller.tube.radius": 1e-12})"),
       "events[0].set.controller.tube.radius", "must be between 1e-9 and 1e6"},
      {"EventSetpointBeyond1e6IsRejected", Set("/events/0/set", R"({"controller.setpoint": 1e9})"),
       "events[0].set.controller.setpoint", "must be between -1e6 and 1e6"},
      {"EventThresholdAbove1e12IsRejected",
       Set("/events/0/set", R"({"detector.threshold": 1e300})"), "events[0].set.detector.threshold",
       "must be <= 1e12"},
      {"EventTimeAfter1e9IsRejected", Set("/events/0/at", "1e300"), "events[0].at",
       "must be <= 1e9"},
      {"LongUnknownEventParameterIsNamedCutShort",
       Set("/events/0/set", "{\"" + std::string(70, 'z') + "\": 1}"),
       "events[0].set." + std::string(64, 'z') + "\u2026", "unknown parameter"},
  };
}

std::vector<InvalidCase> ExpectCases() {
  const std::string m = "/expect/max_tracking_error";
  return {
      {"UnknownExpectKeyIsNamedByPath", Set("/expect/no_alarms", "true"), "expect.no_alarms",
       "unknown key"},
      {"UnknownTrackingErrorKeyIsNamedByPath", Set(m, R"({"after": 10, "value": 0.1, "aftr": 10})"),
       "expect.max_tracking_error.aftr", "unknown key"},
      {"UnknownMaxResidualKeyIsNamedByPath", Set("/expect/max_residual", R"({"valu": 0.1})"),
       "expect.max_residual.valu", "unknown key"},
      {"AlarmWindowWithT0AfterT1IsRejected", Set("/expect/alarm_between", "[60, 50]"),
       "expect.alarm_between", "t0 must be <= t1"},
      {"AlarmWindowOfOneNumberIsNotAPair", Set("/expect/alarm_between", "[50]"),
       "expect.alarm_between", "must be a pair [t0, t1]"},
      {"AlarmWindowWithStringEndIsNamedByIndex", Set("/expect/alarm_between", R"([50, "60"])"),
       "expect.alarm_between[1]", "must be a number, not a string"},
      {"StringNoAlarmBeforeIsRejected", Set("/expect/no_alarm_before", R"("50")"),
       "expect.no_alarm_before", "must be a number, not a string"},
      {"NumericNoAlarmMustBeABoolean", Set("/expect/no_alarm", "1"), "expect.no_alarm",
       "must be true or false, not a number"},
      {"StringOverflowMustBeABoolean", Set("/expect/overflow", R"("yes")"), "expect.overflow",
       "must be true or false, not a string"},
      {"StringMaxTrueLevelMustBeANumber", Set("/expect/max_true_level", R"("1")"),
       "expect.max_true_level", "must be a number, not a string"},
      {"TrackingErrorThatIsANumberMustBeAnObject", Set(m, "0.1"), "expect.max_tracking_error",
       "must be an object, not a number"},
      {"TrackingErrorWithoutValueIsRejected", Set(m, R"({"after": 10})"),
       "expect.max_tracking_error.value", "is required"},
      {"TrackingErrorWithoutAfterIsRejected", Set(m, R"({"value": 0.1})"),
       "expect.max_tracking_error.after", "is required"},
      {"NegativeTrackingErrorIsRejected", Set(m, R"({"after": 10, "value": -0.1})"),
       "expect.max_tracking_error.value", "must be >= 0"},
      {"TrackingErrorComponentBeyondOutputsIsRejected",
       Set(m, R"({"after": 10, "value": 0.1, "component": 2})"),
       "expect.max_tracking_error.component", "must be between 0 and 1"},
      {"MaxResidualWithoutValueIsRejected", Set("/expect/max_residual", R"({"after": 10})"),
       "expect.max_residual.value", "is required"},
      {"MaxTrueLevelBeyond1e6IsRejected", Set("/expect/max_true_level", "1e300"),
       "expect.max_true_level", "must be between -1e6 and 1e6"},
      {"AlarmWindowEndAfter1e9IsRejected", Set("/expect/alarm_between", "[50, 1e300]"),
       "expect.alarm_between[1]", "must be <= 1e9"},
      {"MaxResidualAbove1e6IsRejected", Set("/expect/max_residual", R"({"value": 1e300})"),
       "expect.max_residual.value", "must be <= 1e6"},
  };
}

// Watching detectors: each of a list of the document's detectors names its own path.
std::vector<InvalidCase> WatchingDetectorCases() {
  const std::string one =
      R"([{"name": "obs", "type": "chi2", "residual": "observer", "threshold": 30}])";
  auto with = [](const std::string& entry) { return Set("/detectors", "[" + entry + "]"); };
  return {
      {"DetectorsMustBeAnArray", Set("/detectors", "{}"), "detectors", "must be an array"},
      {"DetectorNameIsRequired", with(R"({"type": "cusum"})"), "detectors[0].name", "is required"},
      {"DetectorTypeIsRequired", with(R"({"name": "a"})"), "detectors[0].type", "is required"},
      {"DetectorNameWithCapitalsIsRejected", with(R"({"name": "Tube", "type": "cusum"})"),
       "detectors[0].name", "must be 1 to 32 of a-z"},
      {"DetectorNameOf33CharactersIsRejected",
       with(R"({"name": ")" + std::string(33, 'a') + R"(", "type": "cusum"})"), "detectors[0].name",
       "must be 1 to 32"},
      {"RepeatedDetectorNameIsRejected",
       Set("/detectors", R"([{"name": "a", "type": "cusum"}, {"name": "a", "type": "cusum"}])"),
       "detectors[1].name", "repeats the name"},
      {"UnknownDetectorTypeIsListed", with(R"({"name": "a", "type": "glr"})"), "detectors[0].type",
       "must be one of cusum, chi2, stateless, ewma, not \"glr\""},
      {"UnknownResidualIsListed", with(R"({"name": "a", "type": "cusum", "residual": "kalman"})"),
       "detectors[0].residual", "must be one of tube, one_step, observer"},
      {"UnknownDetectorKeyIsNamed", with(R"({"name": "a", "type": "cusum", "gama": 1})"),
       "detectors[0].gama", "unknown key"},
      {"ThresholdIsRequiredForChi2", with(R"({"name": "a", "type": "chi2"})"),
       "detectors[0].threshold", "is required for a chi2 detector"},
      {"DeltaDoesNotApplyToChi2",
       with(R"({"name": "a", "type": "chi2", "threshold": 9, "delta": 0.1})"), "detectors[0].delta",
       "does not apply to a chi2 detector on the tube residual"},
      {"WindowDoesNotApplyToCusum", with(R"({"name": "a", "type": "cusum", "window": 3})"),
       "detectors[0].window", "does not apply"},
      {"SigmaDoesNotApplyToTheObserver",
       with(
           R"({"name": "a", "type": "chi2", "residual": "observer", "threshold": 9, "sigma": 0.1})"),
       "detectors[0].sigma", "does not apply to a chi2 detector on the observer residual"},
      {"ProcessStdOnlyForTheObserver",
       with(R"({"name": "a", "type": "cusum", "process_std": 0.1})"), "detectors[0].process_std",
       "does not apply"},
      {"ZeroWindowIsRejected",
       with(R"({"name": "a", "type": "chi2", "threshold": 9, "window": 0})"), "detectors[0].window",
       "must be between 1 and 10000"},
      {"LambdaAboveOneIsRejected",
       with(R"({"name": "a", "type": "ewma", "threshold": 0.1, "lambda": 1.5})"),
       "detectors[0].lambda", "must be <= 1"},
      {"ZeroSigmaComponentIsNamedByIndex",
       with(R"({"name": "a", "type": "chi2", "threshold": 9, "sigma": [0.1, 0]})"),
       "detectors[0].sigma[1]", "must be > 0"},
      {"ObserverSensorStdOfThreeComponentsIsRejected",
       with(
           R"({"name": "a", "type": "chi2", "residual": "observer", "threshold": 9, "sensor_std": [1, 1, 1]})"),
       "detectors[0].sensor_std", "must have 2 components, not 3"},
      {"Chi2WithoutNoiseNeedsSigma",
       Both(Erase("/noise"), with(R"({"name": "a", "type": "chi2", "threshold": 9})")),
       "detectors[0].sigma", "is required when noise.sensor_std has a zero component"},
      {"ObserverWithoutNoiseNeedsSensorStd", Both(Erase("/noise"), Set("/detectors", one)),
       "detectors[0].sensor_std", "is required when noise.sensor_std has a zero component"},
      {"SeventeenDetectorsAreTooMany",
       [](json& d) {
         d["detectors"] = json::array();
         for (int i = 0; i < 17; ++i)
           d["detectors"].push_back({{"name", "d" + std::to_string(i)}, {"type", "cusum"}});
       },
       "detectors", "at most 16 detectors"},
      {"ExpectOfAnUnknownDetectorIsRejected",
       Set("/expect/detectors", R"({"nobody": {"no_alarm": true}})"), "expect.detectors.nobody",
       "names no detector"},
      {"ExpectOfADetectorTakesOnlyAlarmChecks",
       Both(Set("/detectors", one), Set("/expect/detectors", R"({"obs": {"overflow": true}})")),
       "expect.detectors.obs.overflow", "unknown key"},
      {"ExpectOfADetectorNamesItsWindowByPath",
       Both(Set("/detectors", one),
            Set("/expect/detectors", R"({"obs": {"alarm_between": [5, 1]}})")),
       "expect.detectors.obs.alarm_between", "t0 must be <= t1"},
  };
}

std::vector<InvalidCase> ResponseCases() {
  const Mutation watching =
      Set("/detectors",
          R"([{"name": "obs", "type": "chi2", "residual": "observer", "threshold": 30}])");
  auto trigger = [&](const std::string& names) {
    return Both(watching, Set("/response", R"({"mode": "model", "trigger": )" + names + "}"));
  };
  return {
      {"TriggerMustBeAnArray", trigger(R"("obs")"), "response.trigger",
       "must be a non-empty array of detector names, not a string"},
      {"EmptyTriggerIsRejected", trigger("[]"), "response.trigger",
       "must be a non-empty array of detector names, not an empty array"},
      {"TriggerNamesAreStrings", trigger("[1]"), "response.trigger[0]",
       "must be a string, not a number"},
      {"TriggerOfAnUnknownDetectorIsNamedByIndex", trigger(R"(["obs", "kalman"])"),
       "response.trigger[1]", "no such detector: \"kalman\""},
      {"TriggerWithoutWatchingDetectorsKnowsOnlyThePrimary",
       Set("/response", R"({"trigger": ["obs"]})"), "response.trigger[0]",
       "no such detector: \"obs\""},
      {"RepeatedTriggerIsRejected", trigger(R"(["primary", "obs", "primary"])"),
       "response.trigger[2]", "repeats \"primary\""},
      {"PrimaryTriggerIsAmbiguousBesideAWatchingDetectorOfThatName",
       Both(Set("/detectors", R"([{"name": "primary", "type": "cusum"}])"),
            Set("/response", R"({"trigger": ["primary"]})")),
       "response.trigger[0]", "names both the scenario's detector and a watching detector"},
      {"ResponseMustBeAnObject", Set("/response", "true"), "response", "must be an object"},
      {"UnknownResponseModeIsListed", Set("/response", R"({"mode": "shutdown"})"), "response.mode",
       "must be \"none\" or \"model\", not \"shutdown\""},
      {"UnknownReleaseIsListed", Set("/response", R"({"release": "never"})"), "response.release",
       "must be \"auto\" or \"manual\""},
      {"NegativeToleranceIsRejected", Set("/response", R"({"tolerance": -1})"),
       "response.tolerance", "must be >= 0"},
      {"HoldBeyond1e9IsRejected", Set("/response", R"({"hold": 1e10})"), "response.hold",
       "must be <= 1e9"},
      {"HoldWithAManualReleaseIsRejected", Set("/response", R"({"release": "manual", "hold": 5})"),
       "response.hold", "applies to the auto release only"},
      {"UnknownResponseKeyIsNamed", Set("/response", R"({"mod": "model"})"), "response.mod",
       "unknown key"},
      {"NoResponseMustBeABoolean", Set("/expect/no_response", "1"), "expect.no_response",
       "must be true or false"},
  };
}

// The contract's example turned into a valid document for the quadruple tank: four states, two
// outputs (tanks 1 and 2), two inputs.
Mutation ToQuadrupleTank() {
  return [](json& doc) {
    doc["plant"] = {{"model", "quadruple_tank"}, {"x0", {0.6, 0.6, 0.07, 0.07}}};
    json& c = doc["controller"];
    c["setpoint"] = {0.6, 0.6};
    c["R"] = {0.1, 0.1};
    c["u_bounds"] = {{0.0, 1.0}, {0.0, 1.0}};
  };
}

// A mutation of the quadruple-tank document.
Mutation Quadruple(Mutation m) { return Both(ToQuadrupleTank(), std::move(m)); }

std::vector<InvalidCase> QuadrupleTankCases() {
  return {
      {"X0PerOutputIsShortOfTheFourStates", Quadruple(Set("/plant/x0", "[0.6, 0.6]")), "plant.x0",
       "must have 4 components, not 2"},
      {"SetpointPerStateIsTooLong", Quadruple(Set("/controller/setpoint", "[0.6, 0.6, 0.1, 0.1]")),
       "controller.setpoint", "must have 2 components, not 4"},
      {"QPerStateIsTooLong", Quadruple(Set("/controller/Q", "[1, 1, 1, 1]")), "controller.Q",
       "must have 2 components, not 4"},
      {"RForOnePumpIsTooShort", Quadruple(Set("/controller/R", "[0.1]")), "controller.R",
       "must have 2 components, not 1"},
      {"UBoundsForOnePumpAreTooFew", Quadruple(Set("/controller/u_bounds", "[[0, 1]]")),
       "controller.u_bounds", "must be 2 pairs"},
      {"YBoundsPerStateAreTooMany",
       Quadruple(Set("/controller/y_bounds", "[[0, 1], [0, 1], [0, 1], [0, 1]]")),
       "controller.y_bounds", "must be 2 pairs"},
      {"SensorStdPerStateIsTooLong",
       Quadruple(Set("/noise/sensor_std", "[0.002, 0.002, 0.002, 0.002]")), "noise.sensor_std",
       "must have 2 components, not 4"},
      {"SensorAttackOnAnUnmeasuredTankIsRejected", Quadruple(Set("/attacks/0/index", "2")),
       "attacks[0].index", "must be between 0 and 1"},
      {"ActuatorAttackOnAThirdPumpIsRejected",
       Quadruple(Both(Set("/attacks/0/channel", R"("actuator")"), Set("/attacks/0/index", "2"))),
       "attacks[0].index", "must be between 0 and 1"},
      {"EventSetpointPerStateIsTooLong",
       Quadruple(Set("/events/0/set", R"({"controller.setpoint": [0.5, 0.5, 0.1, 0.1]})")),
       "events[0].set.controller.setpoint", "must have 2 components, not 4"},
      {"TrackingAnUnmeasuredTankIsRejected",
       Quadruple(Set("/expect/max_tracking_error", R"({"after": 0, "value": 1, "component": 2})")),
       "expect.max_tracking_error.component", "must be between 0 and 1"},
      {"ValveFractionAboveOneIsRejected", Quadruple(Set("/plant/params", R"({"gamma1": 1.5})")),
       "plant.params.gamma1", "must be <= 1"},
      {"ValveFractionOfZeroIsRejected", Quadruple(Set("/plant/params", R"({"gamma2": 0})")),
       "plant.params.gamma2", "must be > 0"},
      {"CoupledTanksParameterIsUnknownHere", Quadruple(Set("/plant/params", R"({"alpha1": 1.75})")),
       "plant.params.alpha1", "unknown key"},
      {"EstimatorOfAnUnknownType", Quadruple(Set("/controller/estimator", R"({"type": "ukf"})")),
       "controller.estimator.type", R"(must be "open_loop" or "ekf", not "ukf")"},
      {"EstimatorProcessStdPerOutputIsShortOfTheFourStates",
       Quadruple(Set("/controller/estimator", R"({"type": "ekf", "process_std": [0.001, 0.001]})")),
       "controller.estimator.process_std", "must have 4 components, not 2"},
      {"EstimatorSensorStdPerStateIsTooLong",
       Quadruple(Set("/controller/estimator",
                     R"({"type": "ekf", "sensor_std": [0.002, 0.002, 0.002, 0.002]})")),
       "controller.estimator.sensor_std", "must have 2 components, not 4"},
      {"EstimatorProcessStdOfZeroIsRejected",
       Quadruple(Set("/controller/estimator",
                     R"({"type": "ekf", "process_std": [0.001, 0, 0.01, 0.01]})")),
       "controller.estimator.process_std[1]", "must be > 0"},
      {"EstimatorProcessStdIsForTheEkfOnly",
       Quadruple(Set("/controller/estimator",
                     R"({"type": "open_loop", "process_std": [0.001, 0.001, 0.01, 0.01]})")),
       "controller.estimator.process_std", R"(applies to the "ekf" estimator only)"},
      {"EstimatorSensorStdWithoutATypeIsForTheEkfOnly",
       Quadruple(Set("/controller/estimator", R"({"sensor_std": [0.002, 0.002]})")),
       "controller.estimator.sensor_std", R"(applies to the "ekf" estimator only)"},
      {"EstimatorKeyIsUnknown",
       Quadruple(Set("/controller/estimator", R"({"type": "ekf", "Q": 1})")),
       "controller.estimator.Q", "unknown key"},
  };
}

INSTANTIATE_TEST_SUITE_P(TopLevel, InvalidDocument, testing::ValuesIn(TopLevelCases()), CaseName);
INSTANTIATE_TEST_SUITE_P(QuadrupleTank, InvalidDocument, testing::ValuesIn(QuadrupleTankCases()),
                         CaseName);
INSTANTIATE_TEST_SUITE_P(Plant, InvalidDocument, testing::ValuesIn(PlantCases()), CaseName);
INSTANTIATE_TEST_SUITE_P(Controller, InvalidDocument, testing::ValuesIn(ControllerCases()),
                         CaseName);
INSTANTIATE_TEST_SUITE_P(DetectorAndNoise, InvalidDocument,
                         testing::ValuesIn(DetectorAndNoiseCases()), CaseName);
INSTANTIATE_TEST_SUITE_P(Attacks, InvalidDocument, testing::ValuesIn(AttackCases()), CaseName);
INSTANTIATE_TEST_SUITE_P(Events, InvalidDocument, testing::ValuesIn(EventCases()), CaseName);
INSTANTIATE_TEST_SUITE_P(Expect, InvalidDocument, testing::ValuesIn(ExpectCases()), CaseName);
INSTANTIATE_TEST_SUITE_P(Response, InvalidDocument, testing::ValuesIn(ResponseCases()), CaseName);
INSTANTIATE_TEST_SUITE_P(WatchingDetectors, InvalidDocument,
                         testing::ValuesIn(WatchingDetectorCases()), CaseName);

// ---------------------------------------------------------------------------------------------
// Rejections that need more than a mutation of the example.

ScenarioError ErrorOf(const std::function<void()>& parse) {
  try {
    parse();
  } catch (const ScenarioError& e) {
    return e;
  }
  ADD_FAILURE() << "expected a ScenarioError, but the document parsed";
  return ScenarioError("<none>", "<none>");
}

TEST(ScenarioParse, DocumentThatIsNotAnObjectIsRejectedAtTheRoot) {
  const ScenarioError e = ErrorOf([] { parse_scenario(json::array({1, 2})); });
  EXPECT_EQ(e.path(), "") << "expected the root (empty path) to be named";
  EXPECT_NE(e.message().find("must be an object, not an array"), std::string::npos)
      << "got \"" << e.message() << "\"";
}

TEST(ScenarioParse, DurationAskingForMoreThanMaxStepsIsRejected) {
  ParseOptions options;
  options.max_steps = 999;  // the example asks for 1000
  const ScenarioError e = ErrorOf([&] { parse_scenario(Example(), options); });
  EXPECT_EQ(e.path(), "duration");
  EXPECT_NE(e.message().find("asks for 1000 steps; at most 999 are allowed"), std::string::npos)
      << "got \"" << e.message() << "\"";
}

TEST(ScenarioParse, DurationOfExactlyMaxStepsIsAccepted) {
  ParseOptions options;
  options.max_steps = 1000;
  EXPECT_EQ(ParseOk(Example(), options).steps, 1000) << "expected max_steps to be inclusive";
}

TEST(ScenarioParse, HorizonAboveMaxHorizonIsRejected) {
  ParseOptions options;
  options.max_horizon = 19;  // the example asks for 20
  const ScenarioError e = ErrorOf([&] { parse_scenario(Example(), options); });
  EXPECT_EQ(e.path(), "controller.horizon");
  EXPECT_NE(e.message().find("must be between 2 and 19"), std::string::npos) << e.message();
  options.max_horizon = 20;
  EXPECT_EQ(ParseOk(Example(), options).run.controller.horizon, 20)
      << "expected max_horizon to be inclusive";
}

TEST(ScenarioParse, WorkAboveMaxWorkIsRejectedNamingBothNumbers) {
  ParseOptions options;
  options.max_work = 19'999;  // the example asks for 20 x 1000
  const ScenarioError e = ErrorOf([&] { parse_scenario(Example(), options); });
  EXPECT_EQ(e.path(), "duration");
  EXPECT_EQ(e.message(), "asks for 20 \u00d7 1000 horizon-steps; this server allows 19999");
}

TEST(ScenarioParse, WorkOfExactlyMaxWorkIsAcceptedAndZeroMeansNoBound) {
  ParseOptions options;
  options.max_work = 20'000;
  EXPECT_EQ(ParseOk(Example(), options).steps, 1000) << "expected max_work to be inclusive";
  options.max_work = 0.0;
  json doc = Example();
  doc["controller"]["horizon"] = 500;
  doc["duration"] = 1e6;  // 500 x 1e7 horizon-steps
  EXPECT_EQ(ParseOk(doc, options).steps, 10'000'000);
}

TEST(ScenarioParse, WorkIsNotBoundedForAnOpenEndedSession) {
  ParseOptions options;
  options.require_duration = false;
  options.max_work = 1.0;
  json doc = Example();
  doc.erase("duration");
  EXPECT_EQ(ParseOk(doc, options).steps, 0) << "a paced session's work is bounded by time";
}

TEST(ScenarioParse, LongUnknownKeyIsNamedByABoundedValidPath) {
  // 40 two-byte characters: the cut at 64 bytes falls between two of them.
  std::string key = "x";
  for (int i = 0; i < 40; ++i) key += "\u00e9";
  json doc = Example();
  doc[key] = 1;
  const ScenarioError e = ErrorOf([&] { parse_scenario(doc); });
  std::string expected = "x";
  for (int i = 0; i < 31; ++i) expected += "\u00e9";
  EXPECT_EQ(e.path(), expected + "\u2026")
      << "expected 63 bytes of whole characters and an ellipsis";
  EXPECT_NO_THROW((void)json(e.what()).dump()) << "expected valid UTF-8";
}

TEST(ScenarioParse, UnknownModelIsEchoedBoundedAndValid) {
  json doc = Example();
  doc["plant"]["model"] = std::string(1000, 'm');
  const ScenarioError e = ErrorOf([&] { parse_scenario(doc); });
  EXPECT_EQ(e.path(), "plant.model");
  EXPECT_NE(e.message().find("unknown model \"" + std::string(64, 'm') + "\u2026\""),
            std::string::npos)
      << e.message();
  // The name is cut at 64 bytes; the rest is the list of the built-in models' names.
  EXPECT_LT(e.message().size(), 256u) << e.message();
}

TEST(ScenarioParseText, InvalidJsonReportsLineAndColumn) {
  const ScenarioError e = ErrorOf([] { parse_scenario_text("{\n  \"name\": x\n}"); });
  EXPECT_EQ(e.path(), "") << "expected a syntax error to have no path";
  EXPECT_NE(e.message().find("invalid JSON at line 2, column 11"), std::string::npos)
      << "expected the position of the 'x' (line 2, column 11); got \"" << e.message() << "\"";
  EXPECT_NE(e.message().find("syntax error"), std::string::npos) << "got \"" << e.message() << "\"";
}

TEST(ScenarioParseText, InvalidJsonOnALaterLineReportsThatLine) {
  const ScenarioError e =
      ErrorOf([] { parse_scenario_text("{\n  \"name\": \"a\",\n  \"duration\": 1,,\n}"); });
  EXPECT_EQ(e.path(), "");
  EXPECT_NE(e.message().find("line 3, column 17"), std::string::npos)
      << "expected the position of the second ','; got \"" << e.message() << "\"";
}

TEST(ScenarioParseText, TruncatedJsonIsASyntaxError) {
  const std::string text(kContractExample);
  const ScenarioError e = ErrorOf([&] { parse_scenario_text(text.substr(0, text.size() / 2)); });
  EXPECT_EQ(e.path(), "");
  EXPECT_NE(e.message().find("invalid JSON"), std::string::npos) << "got \"" << e.message() << "\"";
}

TEST(ScenarioParseText, NumberTooLargeForADoubleIsAParseError) {
  // 1e308 * 10 overflows a double: JSON cannot carry inf, so the text itself is invalid.
  std::string text(kContractExample);
  const std::string duration = "\"duration\": 100.0";
  text.replace(text.find(duration), duration.size(), "\"duration\": 1e309");
  const ScenarioError e = ErrorOf([&] { parse_scenario_text(text); });
  EXPECT_EQ(e.path(), "") << "expected the overflow to be reported while reading the text";
  EXPECT_NE(e.message().find("invalid JSON at line 30"), std::string::npos)
      << "got \"" << e.message() << "\"";
  EXPECT_NE(e.message().find("number out of range"), std::string::npos)
      << "got \"" << e.message() << "\"";
  EXPECT_EQ(e.message().find("1e309"), std::string::npos)
      << "expected no input quoted in the message; got \"" << e.message() << "\"";
}

TEST(ScenarioParseText, RepeatedKeyIsRejectedAtItsPath) {
  std::string text(kContractExample);
  const std::string limit = "\"limit\": -0.3";
  text.replace(text.find(limit), limit.size(), "\"limit\": -0.3, \"slope\": 5");
  const ScenarioError e = ErrorOf([&] { parse_scenario_text(text); });
  EXPECT_EQ(e.path(), "attacks[0].profile.slope") << "got \"" << e.what() << "\"";
  EXPECT_EQ(e.message(), "duplicate key");
}

TEST(ScenarioParseText, ByteOrderMarkIsRejected) {
  const ScenarioError e =
      ErrorOf([] { parse_scenario_text("\xEF\xBB\xBF" + std::string(kContractExample)); });
  EXPECT_EQ(e.path(), "");
  EXPECT_NE(e.message().find("byte order mark"), std::string::npos) << e.message();
}

TEST(ScenarioParseText, ValidTextParsesLikeTheDocument) {
  const Scenario s = parse_scenario_text(kContractExample);
  EXPECT_EQ(s.name, "sensor-ramp-on-tank-1");
  EXPECT_EQ(s.steps, 1000);
}

TEST(ScenarioParseText, TextErrorsBeyondSyntaxKeepTheirPath) {
  const ScenarioError e = ErrorOf([] { parse_scenario_text(R"({"name": "a"})"); });
  EXPECT_EQ(e.path(), "duration") << "expected validation to run after reading the text";
}

// ---------------------------------------------------------------------------------------------
// Valid documents.

TEST(ScenarioParse, ContractExampleParsesWithTheStatedValues) {
  const Scenario s = ParseOk(Example());
  EXPECT_EQ(s.name, "sensor-ramp-on-tank-1");
  EXPECT_NE(s.description.find("detected within seconds"), std::string::npos);

  const eng::PlantConfig& p = s.run.plant;
  EXPECT_EQ(p.model, "coupled_tanks");
  EXPECT_EQ(p.params, (std::vector<double>{1.75, 0.1544})) << "expected alpha1, alpha2 in order";
  EXPECT_DOUBLE_EQ(p.dt, 0.1);
  EXPECT_EQ(ToStd(p.x0), (std::vector<double>{0.0, 0.0}));

  ExpectPaperController(s.run.controller);

  EXPECT_DOUBLE_EQ(s.run.detector.delta, 0.01);
  EXPECT_DOUBLE_EQ(s.run.detector.threshold, 0.1);
  EXPECT_EQ(ToStd(s.run.noise.sensor_std), (std::vector<double>{0.002, 0.002}));
  EXPECT_EQ(s.run.noise.seed, 7u);

  ASSERT_EQ(s.run.attacks.size(), 1u) << "expected one attack";
  const eng::AttackConfig& a = s.run.attacks[0];
  EXPECT_EQ(a.channel, eng::Channel::sensor);
  EXPECT_EQ(a.index, 0);
  EXPECT_DOUBLE_EQ(a.start, 50.0);
  EXPECT_FALSE(a.end.has_value()) << "expected end: null to mean to the end of the run";
  const auto* ramp = std::get_if<eng::Ramp>(&a.profile);
  ASSERT_NE(ramp, nullptr) << "expected a ramp profile";
  EXPECT_DOUBLE_EQ(ramp->slope, -0.02);
  EXPECT_EQ(ramp->limit, std::optional<double>(-0.3));

  ASSERT_EQ(s.run.events.size(), 1u) << "expected one event";
  EXPECT_DOUBLE_EQ(s.run.events[0].at, 80.0);
  ASSERT_EQ(s.run.events[0].set.size(), 1u);
  EXPECT_EQ(s.run.events[0].set[0].param, eng::Param::detector_threshold);
  ASSERT_TRUE(std::holds_alternative<double>(s.run.events[0].set[0].value));
  EXPECT_DOUBLE_EQ(std::get<double>(s.run.events[0].set[0].value), 0.2);

  EXPECT_EQ(s.duration, std::optional<double>(100.0));
  EXPECT_EQ(s.steps, 1000) << "expected duration / dt = 100 / 0.1 steps";
  EXPECT_EQ(s.expect.no_alarm_before, std::optional<double>(50.0));
  ASSERT_TRUE(s.expect.alarm_between.has_value());
  EXPECT_EQ(s.expect.alarm_between->first, 50.0);
  EXPECT_EQ(s.expect.alarm_between->second, 60.0);
  EXPECT_EQ(s.expect.overflow, std::optional<bool>(true));
  EXPECT_FALSE(s.expect.no_alarm || s.expect.max_true_level || s.expect.max_tracking_error ||
               s.expect.max_residual)
      << "expected only the three checks the example names";
  EXPECT_TRUE(s.warnings.empty()) << "expected no warning for delta == radius (l2), got: "
                                  << (s.warnings.empty() ? "" : s.warnings[0]);
}

TEST(ScenarioParse, ShippedContractExampleFileMatchesTheContract) {
  std::ifstream in(std::string(TUBEGUARD_SCENARIO_DIR) + "/contract-example.json");
  ASSERT_TRUE(in) << "expected tests/scenarios/contract-example.json to exist";
  std::stringstream text;
  text << in.rdbuf();
  EXPECT_EQ(json::parse(text.str()), Example())
      << "expected the shipped example to be the contract's document";
}

TEST(ScenarioParse, EveryShippedScenarioParses) {
  int count = 0;
  for (const auto& entry : std::filesystem::directory_iterator(TUBEGUARD_SCENARIO_DIR)) {
    if (entry.path().extension() != ".json") continue;
    ++count;
    std::ifstream in(entry.path());
    std::stringstream text;
    text << in.rdbuf();
    try {
      const Scenario s = parse_scenario_text(text.str());
      EXPECT_GT(s.steps, 0) << entry.path();
    } catch (const ScenarioError& e) {
      ADD_FAILURE() << "expected " << entry.path() << " to parse, got \"" << e.what() << "\"";
    }
  }
  EXPECT_GT(count, 0) << "expected at least one scenario in " << TUBEGUARD_SCENARIO_DIR;
}

TEST(ScenarioParse, DefaultsApplyWhenSectionsAreOmitted) {
  const Scenario s = ParseOk(Minimal());
  EXPECT_EQ(s.name, "minimal");
  EXPECT_EQ(s.description, "");
  EXPECT_EQ(s.run.plant.model, "coupled_tanks");
  EXPECT_EQ(s.run.plant.params, (std::vector<double>{1.75, 0.1544}));
  EXPECT_DOUBLE_EQ(s.run.plant.dt, 0.1);
  EXPECT_EQ(ToStd(s.run.plant.x0), (std::vector<double>{0.0, 0.0}));

  ExpectPaperController(s.run.controller);

  EXPECT_DOUBLE_EQ(s.run.detector.delta, 0.01);
  EXPECT_DOUBLE_EQ(s.run.detector.threshold, 0.1);
  EXPECT_TRUE(s.run.noise.sensor_std.isZero()) << "expected noise absent to mean no noise";
  EXPECT_TRUE(s.run.attacks.empty()) << "expected attacks absent to mean none";
  EXPECT_TRUE(s.run.events.empty()) << "expected events absent to mean none";
  EXPECT_EQ(s.steps, 100) << "expected round(10 / 0.1) steps";
  EXPECT_FALSE(s.expect.no_alarm_before || s.expect.alarm_between || s.expect.no_alarm ||
               s.expect.max_true_level || s.expect.overflow || s.expect.max_tracking_error ||
               s.expect.max_residual)
      << "expected expect absent to mean nothing checked";
  EXPECT_TRUE(s.warnings.empty());
}

TEST(ScenarioParse, EmptySectionsMeanTheirDefaults) {
  json doc = Minimal();
  for (const char* key : {"plant", "controller", "detector", "noise", "expect"})
    doc[key] = json::object();
  doc["attacks"] = json::array();
  doc["events"] = json::array();
  const Scenario s = ParseOk(doc);
  EXPECT_EQ(s.run.controller.horizon, 20);
  EXPECT_EQ(ToStd(s.run.controller.setpoint), (std::vector<double>{0.8, 0.8}));
  EXPECT_TRUE(s.run.noise.sensor_std.isZero());
  EXPECT_EQ(s.steps, 100);
}

TEST(ScenarioParse, StepsAreDurationOverDtRoundedToNearest) {
  const auto steps = [](double duration, double dt) {
    json doc = Minimal();
    doc["duration"] = duration;
    doc["plant"] = {{"dt", dt}};
    return ParseOk(doc).steps;
  };
  EXPECT_EQ(steps(0.3, 0.1), 3) << "expected 0.3 / 0.1 = 2.9999999999999996 to round to 3";
  EXPECT_EQ(steps(10.04, 0.1), 100);
  EXPECT_EQ(steps(10.06, 0.1), 101);
  EXPECT_EQ(steps(0.05, 0.1), 1) << "expected half a step to round up to one";
  EXPECT_EQ(steps(1.0, 0.01), 100);
}

TEST(ScenarioParse, ScalarWhereAVectorIsExpectedFillsEveryComponent) {
  json doc = Minimal();
  doc["plant"] = {{"x0", 0.25}};
  doc["controller"] = {{"setpoint", 0.5}, {"Q", 2.0}, {"R", 0.3}};
  doc["noise"] = {{"sensor_std", 0.01}};
  doc["events"] = json::parse(R"([{"at": 1, "set": {"controller.setpoint": 0.6}}])");
  const Scenario s = ParseOk(doc);
  EXPECT_EQ(ToStd(s.run.plant.x0), (std::vector<double>{0.25, 0.25}));
  EXPECT_EQ(ToStd(s.run.controller.setpoint), (std::vector<double>{0.5, 0.5}));
  EXPECT_EQ(ToStd(s.run.controller.Q), (std::vector<double>{2.0, 2.0}));
  EXPECT_EQ(ToStd(s.run.controller.R), (std::vector<double>{0.3}));
  EXPECT_EQ(ToStd(s.run.noise.sensor_std), (std::vector<double>{0.01, 0.01}));
  ASSERT_EQ(s.run.events.size(), 1u);
  const auto* v = std::get_if<eng::Vec>(&s.run.events[0].set[0].value);
  ASSERT_NE(v, nullptr) << "expected an event setpoint to be a vector";
  EXPECT_EQ(ToStd(*v), (std::vector<double>{0.6, 0.6}));
}

TEST(ScenarioParse, SinglePairOfBoundsAppliesToEveryComponent) {
  json doc = Minimal();
  doc["controller"] = {{"y_bounds", {0.1, 0.9}}, {"u_bounds", {0.0, 0.5}}};
  const Scenario s = ParseOk(doc);
  ASSERT_EQ(s.run.controller.y_bounds.size(), 2u) << "expected one pair per output";
  for (const auto& b : s.run.controller.y_bounds) {
    EXPECT_EQ(b.lo, 0.1);
    EXPECT_EQ(b.hi, 0.9);
  }
  ASSERT_EQ(s.run.controller.u_bounds.size(), 1u);
  EXPECT_EQ(s.run.controller.u_bounds[0].hi, 0.5);
}

TEST(ScenarioParse, NullPenaltiesMeanHardConstraints) {
  const Scenario s = ParseEdited([](json& d) {
    d["controller"]["y_bounds_penalty"] = nullptr;
    d["controller"]["tube"]["soft_penalty"] = nullptr;
  });
  EXPECT_FALSE(s.run.controller.y_bounds_penalty.has_value()) << "expected null = hard bounds";
  EXPECT_FALSE(s.run.controller.tube.soft_penalty.has_value()) << "expected null = hard tube";
}

TEST(ScenarioParse, SolverMethodIsIpoptByDefaultAndStagewiseOnRequest) {
  EXPECT_EQ(ParseOk(Minimal()).run.controller.solver.method, eng::SolverConfig::Method::ipopt);
  for (const auto& [name, method] :
       {std::pair{"ipopt", eng::SolverConfig::Method::ipopt},
        std::pair{"stagewise", eng::SolverConfig::Method::stagewise}}) {
    const Scenario s =
        ParseEdited([name = name](json& d) { d["controller"]["solver"]["method"] = name; });
    EXPECT_EQ(s.run.controller.solver.method, method) << name;
  }
}

TEST(ScenarioParse, OnlyIpoptWithMumpsRunsProcessExclusive) {
  const auto exclusive = [](const char* method, const char* linear) {
    return ParseEdited([&](json& d) {
             d["controller"]["solver"] = {{"method", method}, {"linear_solver", linear}};
           })
        .run.controller.solver.process_exclusive();
  };
  EXPECT_TRUE(exclusive("ipopt", "mumps"));
  EXPECT_FALSE(exclusive("ipopt", "ldl"));
  EXPECT_FALSE(exclusive("stagewise", "mumps")) << "the stage-wise method never calls MUMPS";
  EXPECT_FALSE(exclusive("stagewise", "ldl"));
}

TEST(ScenarioParse, LinfNormAndDisabledTubeAreAccepted) {
  const Scenario s = ParseEdited([](json& d) {
    d["controller"]["tube"]["norm"] = "linf";
    d["controller"]["tube"]["enabled"] = false;
  });
  EXPECT_EQ(s.run.controller.tube.norm, eng::TubeNorm::linf);
  EXPECT_FALSE(s.run.controller.tube.enabled);
}

TEST(ScenarioParse, AttackIndexDefaultsToZeroAndEndIsKept) {
  const Scenario s = ParseEdited([](json& d) {
    d["attacks"][0].erase("index");
    d["attacks"][0]["end"] = 70.0;
  });
  ASSERT_EQ(s.run.attacks.size(), 1u);
  EXPECT_EQ(s.run.attacks[0].index, 0);
  EXPECT_EQ(s.run.attacks[0].end, std::optional<double>(70.0));
}

TEST(ScenarioParse, ActuatorAttackOnItsOnlyInputIsAccepted) {
  const Scenario s = ParseEdited([](json& d) {
    d["attacks"][0] = json::parse(R"({"channel": "actuator", "index": 0, "start": 5,
                                      "profile": {"type": "bias", "value": 0.2}})");
  });
  ASSERT_EQ(s.run.attacks.size(), 1u);
  EXPECT_EQ(s.run.attacks[0].channel, eng::Channel::actuator);
  const auto* bias = std::get_if<eng::Bias>(&s.run.attacks[0].profile);
  ASSERT_NE(bias, nullptr) << "expected a bias profile";
  EXPECT_EQ(bias->value, 0.2);
}

TEST(ScenarioParse, EveryProfileTypeParsesWithItsFields) {
  json doc = Minimal();
  doc["attacks"] = json::parse(R"([
    {"channel": "sensor", "start": 1, "profile": {"type": "ramp", "slope": 0.1}},
    {"channel": "sensor", "start": 1, "profile": {"type": "ramp", "slope": 0.1, "limit": null}},
    {"channel": "sensor", "start": 1, "profile": {"type": "sine", "amplitude": 0.1, "period": 4}},
    {"channel": "sensor", "start": 1,
     "profile": {"type": "sine", "amplitude": 0.1, "period": 4, "phase": 1.5}},
    {"channel": "sensor", "start": 1, "profile": {"type": "scale", "factor": 0.5}},
    {"channel": "sensor", "start": 5,
     "profile": {"type": "replay", "record_start": 1, "record_end": 5}},
    {"channel": "sensor", "start": 1, "profile": {"type": "series", "values": [0.1, 0.2]}},
    {"channel": "sensor", "start": 1,
     "profile": {"type": "series", "values": [0.3], "hold": false}}
  ])");
  const Scenario s = ParseOk(doc);
  ASSERT_EQ(s.run.attacks.size(), 8u);
  const auto& a = s.run.attacks;
  ASSERT_TRUE(std::holds_alternative<eng::Ramp>(a[0].profile));
  EXPECT_FALSE(std::get<eng::Ramp>(a[0].profile).limit) << "expected no limit when absent";
  EXPECT_FALSE(std::get<eng::Ramp>(a[1].profile).limit) << "expected no limit when null";
  ASSERT_TRUE(std::holds_alternative<eng::Sine>(a[2].profile));
  EXPECT_EQ(std::get<eng::Sine>(a[2].profile).period, 4.0);
  EXPECT_EQ(std::get<eng::Sine>(a[2].profile).phase, 0.0) << "expected phase to default to 0";
  EXPECT_EQ(std::get<eng::Sine>(a[3].profile).phase, 1.5);
  ASSERT_TRUE(std::holds_alternative<eng::Scale>(a[4].profile));
  EXPECT_EQ(std::get<eng::Scale>(a[4].profile).factor, 0.5);
  ASSERT_TRUE(std::holds_alternative<eng::Replay>(a[5].profile))
      << "expected a replay ending at the attack's start to be accepted";
  EXPECT_EQ(std::get<eng::Replay>(a[5].profile).record_start, 1.0);
  EXPECT_EQ(std::get<eng::Replay>(a[5].profile).record_end, 5.0);
  ASSERT_TRUE(std::holds_alternative<eng::Series>(a[6].profile));
  EXPECT_EQ(std::get<eng::Series>(a[6].profile).values, (std::vector<double>{0.1, 0.2}));
  EXPECT_TRUE(std::get<eng::Series>(a[6].profile).hold) << "expected hold to default to true";
  EXPECT_FALSE(std::get<eng::Series>(a[7].profile).hold);
  for (const auto& attack : a)
    EXPECT_FALSE(eng::channel_effect(attack.profile)) << "expected a value, not a channel effect";
}

TEST(ScenarioParse, EveryChannelEffectParsesWithItsFieldsAndDefaults) {
  json doc = Minimal();
  doc["attacks"] = json::parse(R"([
    {"channel": "sensor", "start": 0, "profile": {"type": "loss", "probability": 0.1}},
    {"channel": "sensor", "start": 0, "profile": {"type": "loss", "probability": 0}},
    {"channel": "actuator", "start": 0, "profile": {"type": "loss", "probability": 1}},
    {"channel": "sensor", "start": 2,
     "profile": {"type": "gilbert_elliott", "p_good_bad": 0.05, "p_bad_good": 0.4}},
    {"channel": "actuator", "start": 2, "end": 9,
     "profile": {"type": "gilbert_elliott", "p_good_bad": 1, "p_bad_good": 0,
                 "loss_good": 0.01, "loss_bad": 0.75}},
    {"channel": "sensor", "start": 0, "profile": {"type": "delay", "steps": 5}},
    {"channel": "sensor", "start": 0, "profile": {"type": "delay", "steps": 2, "max_steps": 7}},
    {"channel": "sensor", "start": 0, "profile": {"type": "delay", "steps": 0}},
    {"channel": "actuator", "start": 0,
     "profile": {"type": "delay", "steps": 100, "max_steps": 100.0}},
    {"channel": "sensor", "index": 1, "start": 50, "end": 60, "profile": {"type": "dos"}}
  ])");
  const Scenario s = ParseOk(doc);
  ASSERT_EQ(s.run.attacks.size(), 10u);
  const auto& a = s.run.attacks;
  for (const auto& attack : a)
    EXPECT_TRUE(eng::channel_effect(attack.profile)) << "expected every one to be a channel effect";
  ASSERT_TRUE(std::holds_alternative<eng::Loss>(a[0].profile));
  EXPECT_EQ(std::get<eng::Loss>(a[0].profile).probability, 0.1);
  EXPECT_EQ(std::get<eng::Loss>(a[1].profile).probability, 0.0) << "expected 0 to be allowed";
  EXPECT_EQ(std::get<eng::Loss>(a[2].profile).probability, 1.0) << "expected 1 to be allowed";
  EXPECT_EQ(a[2].channel, eng::Channel::actuator);
  ASSERT_TRUE(std::holds_alternative<eng::GilbertElliott>(a[3].profile));
  const auto& ge = std::get<eng::GilbertElliott>(a[3].profile);
  EXPECT_EQ(ge.p_good_bad, 0.05);
  EXPECT_EQ(ge.p_bad_good, 0.4);
  EXPECT_EQ(ge.loss_good, 0.0) << "expected loss_good to default to 0";
  EXPECT_EQ(ge.loss_bad, 1.0) << "expected loss_bad to default to 1";
  const auto& ge2 = std::get<eng::GilbertElliott>(a[4].profile);
  EXPECT_EQ(ge2.p_good_bad, 1.0);
  EXPECT_EQ(ge2.p_bad_good, 0.0);
  EXPECT_EQ(ge2.loss_good, 0.01);
  EXPECT_EQ(ge2.loss_bad, 0.75);
  EXPECT_EQ(a[4].end, std::optional<double>(9.0));
  ASSERT_TRUE(std::holds_alternative<eng::Delay>(a[5].profile));
  EXPECT_EQ(std::get<eng::Delay>(a[5].profile).steps, 5);
  EXPECT_EQ(std::get<eng::Delay>(a[5].profile).max_steps, 5)
      << "expected max_steps to default to steps (a constant delay)";
  EXPECT_EQ(std::get<eng::Delay>(a[6].profile).steps, 2);
  EXPECT_EQ(std::get<eng::Delay>(a[6].profile).max_steps, 7);
  EXPECT_EQ(std::get<eng::Delay>(a[7].profile).steps, 0);
  EXPECT_EQ(std::get<eng::Delay>(a[8].profile).steps, eng::kMaxChannelDelay);
  EXPECT_EQ(std::get<eng::Delay>(a[8].profile).max_steps, eng::kMaxChannelDelay)
      << "expected an integral number written as a double to be accepted";
  ASSERT_TRUE(std::holds_alternative<eng::Dos>(a[9].profile));
  EXPECT_EQ(a[9].index, 1) << "expected index to be accepted (and kept) for a channel effect";
  EXPECT_EQ(a[9].start, 50.0);
  EXPECT_EQ(a[9].end, std::optional<double>(60.0));
}

TEST(ScenarioParse, EveryContractParameterCanBeSetByAnEvent) {
  json doc = Minimal();
  doc["events"] = json::parse(R"([{"at": 2, "set": {
    "controller.tube.radius": 0.02, "controller.tube.enabled": false,
    "controller.setpoint": [0.5, 0.6], "detector.delta": 0.03,
    "detector.threshold": 0.4, "noise.sensor_std": [0.001, 0.002]}}])");
  const Scenario s = ParseOk(doc);
  ASSERT_EQ(s.run.events.size(), 1u);
  ASSERT_EQ(s.run.events[0].set.size(), 6u) << "expected one setting per key";
  std::vector<eng::Param> params;
  for (const auto& setting : s.run.events[0].set) params.push_back(setting.param);
  for (eng::Param p :
       {eng::Param::tube_radius, eng::Param::tube_enabled, eng::Param::setpoint,
        eng::Param::detector_delta, eng::Param::detector_threshold, eng::Param::noise_sensor_std}) {
    EXPECT_NE(std::find(params.begin(), params.end(), p), params.end())
        << "expected parameter " << static_cast<int>(p) << " among the settings";
  }
}

TEST(ScenarioParse, ExtensionExpectationsParse) {
  json doc = Minimal();
  doc["expect"] = json::parse(R"({
    "no_alarm": false, "max_true_level": 0.95, "overflow": false,
    "max_tracking_error": {"after": 30, "value": 0.05},
    "max_residual": {"value": 0.011}})");
  const Scenario s = ParseOk(doc);
  EXPECT_EQ(s.expect.no_alarm, std::optional<bool>(false));
  EXPECT_EQ(s.expect.max_true_level, std::optional<double>(0.95));
  EXPECT_EQ(s.expect.overflow, std::optional<bool>(false));
  ASSERT_TRUE(s.expect.max_tracking_error.has_value());
  EXPECT_EQ(s.expect.max_tracking_error->after, 30.0);
  EXPECT_EQ(s.expect.max_tracking_error->value, 0.05);
  EXPECT_EQ(s.expect.max_tracking_error->component, 1) << "expected tank 2 by default";
  ASSERT_TRUE(s.expect.max_residual.has_value());
  EXPECT_EQ(s.expect.max_residual->first, 0.0) << "expected max_residual.after to default to 0";
  EXPECT_EQ(s.expect.max_residual->second, 0.011);
}

TEST(ScenarioParse, AlarmWindowOfOneInstantIsAccepted) {
  const Scenario s = ParseEdited([](json& d) { d["expect"]["alarm_between"] = {55.0, 55.0}; });
  ASSERT_TRUE(s.expect.alarm_between.has_value());
  EXPECT_EQ(s.expect.alarm_between->first, s.expect.alarm_between->second);
}

TEST(ScenarioParse, LargeUnsignedSeedIsKeptExactly) {
  const Scenario s = ParseEdited([](json& d) { d["noise"]["seed"] = 18446744073709551615ull; });
  EXPECT_EQ(s.run.noise.seed, 18446744073709551615ull);
}

TEST(ScenarioParse, DurationIsOptionalWhenNotRequired) {
  ParseOptions options;
  options.require_duration = false;
  json doc = Minimal();
  doc.erase("duration");
  Scenario s = ParseOk(doc, options);
  EXPECT_FALSE(s.duration.has_value());
  EXPECT_EQ(s.steps, 0) << "expected an open-ended run to have 0 steps";
  doc["duration"] = nullptr;
  s = ParseOk(doc, options);
  EXPECT_FALSE(s.duration.has_value()) << "expected duration: null to mean open-ended";
}

// ---------------------------------------------------------------------------------------------
// Warnings: delta below the tube's edge makes false alarms certain, but the document is valid.

std::vector<std::string> WarningsFor(const char* norm, double radius, double delta, bool enabled) {
  json doc = Example();
  doc["controller"]["tube"]["norm"] = norm;
  doc["controller"]["tube"]["radius"] = radius;
  doc["controller"]["tube"]["enabled"] = enabled;
  doc["detector"]["delta"] = delta;
  return ParseOk(doc).warnings;
}

TEST(ScenarioWarnings, DeltaBelowRadiusWarnsForL2) {
  const auto w = WarningsFor("l2", 0.01, 0.005, true);
  ASSERT_EQ(w.size(), 1u) << "expected one warning for delta 0.005 < radius 0.01";
  EXPECT_NE(w[0].find("detector.delta"), std::string::npos) << "got \"" << w[0] << "\"";
}

TEST(ScenarioWarnings, DeltaAtRadiusDoesNotWarnForL2) {
  EXPECT_TRUE(WarningsFor("l2", 0.01, 0.01, true).empty());
  EXPECT_TRUE(WarningsFor("l2", 0.01, 0.012, true).empty());
}

TEST(ScenarioWarnings, DeltaBelowSqrt2RadiusWarnsForLinf) {
  EXPECT_EQ(WarningsFor("linf", 0.01, 0.01, true).size(), 1u)
      << "expected a warning for delta 0.01 < sqrt(2) * 0.01";
  EXPECT_EQ(WarningsFor("linf", 0.01, 0.014, true).size(), 1u)
      << "expected a warning for delta 0.014 < 0.01414";
}

TEST(ScenarioWarnings, DeltaAtSqrt2RadiusDoesNotWarnForLinf) {
  EXPECT_TRUE(WarningsFor("linf", 0.01, std::sqrt(2.0) * 0.01, true).empty());
  EXPECT_TRUE(WarningsFor("linf", 0.01, 0.015, true).empty());
}

TEST(ScenarioWarnings, DisabledTubeDoesNotWarn) {
  EXPECT_TRUE(WarningsFor("l2", 0.01, 0.0, false).empty())
      << "expected no tube edge to compare delta with when the tube is off";
}

// ---------------------------------------------------------------------------------------------
// Parameters settable by events and the live API.

TEST(SettableParameters, IncludeTheSixOfTheContract) {
  const std::vector<std::string> names = settable_parameters();
  for (const char* name :
       {"controller.tube.radius", "controller.tube.enabled", "controller.setpoint",
        "detector.delta", "detector.threshold", "noise.sensor_std"}) {
    EXPECT_NE(std::find(names.begin(), names.end(), name), names.end())
        << "expected \"" << name << "\" to be settable";
  }
}

TEST(SettableParameters, EveryListedNameIsAcceptedByParseSetting) {
  for (const std::string& name : settable_parameters()) {
    const json value =
        name == "controller.tube.enabled" ? json(true) : json(0.5);  // scalars fill vectors
    EXPECT_NO_THROW(parse_setting(name, value, name, 2)) << "expected \"" << name << "\" to parse";
  }
}

TEST(ParseSetting, ValueIsTypedByParameter) {
  const eng::Setting r = parse_setting("controller.tube.radius", json(0.02), "p", 2);
  EXPECT_EQ(r.param, eng::Param::tube_radius);
  ASSERT_TRUE(std::holds_alternative<double>(r.value));
  EXPECT_EQ(std::get<double>(r.value), 0.02);
  const eng::Setting e = parse_setting("controller.tube.enabled", json(false), "p", 2);
  ASSERT_TRUE(std::holds_alternative<bool>(e.value));
  EXPECT_FALSE(std::get<bool>(e.value));
  const eng::Setting n = parse_setting("noise.sensor_std", json({0.1, 0.2}), "p", 2);
  ASSERT_TRUE(std::holds_alternative<eng::Vec>(n.value));
  EXPECT_EQ(ToStd(std::get<eng::Vec>(n.value)), (std::vector<double>{0.1, 0.2}));
}

TEST(ParseSetting, UnknownNameIsReportedAtTheGivenPath) {
  const ScenarioError e = ErrorOf([] { parse_setting("detector.gain", json(1.0), "body.x", 2); });
  EXPECT_EQ(e.path(), "body.x") << "expected the caller's path to be used";
  EXPECT_NE(e.message().find("controller.tube.radius"), std::string::npos)
      << "expected the settable names to be listed; got \"" << e.message() << "\"";
}

TEST(ScenarioParse, QuadrupleTankDefaultsComeFromItsDescriptor) {
  json doc = Minimal();
  doc["plant"] = {{"model", "quadruple_tank"}};
  const Scenario s = ParseOk(doc);
  EXPECT_DOUBLE_EQ(s.run.plant.dt, 0.5);
  EXPECT_EQ(s.steps, 20) << "expected 10 s at the plant's 0.5 s";
  ASSERT_EQ(s.run.plant.params.size(), 15u);
  EXPECT_EQ(s.run.plant.params[0], 0.70);
  EXPECT_EQ(s.run.plant.params[1], 0.60);
  EXPECT_EQ(ToStd(s.run.plant.x0), (std::vector<double>{0.0, 0.0, 0.0, 0.0}));
  const eng::ControllerConfig& c = s.run.controller;
  EXPECT_EQ(ToStd(c.setpoint), (std::vector<double>{0.6, 0.6}));
  EXPECT_EQ(ToStd(c.Q), (std::vector<double>{1.0, 1.0}));
  EXPECT_EQ(ToStd(c.R), (std::vector<double>{0.1, 0.1}));
  EXPECT_EQ(c.u_bounds.size(), 2u);
  EXPECT_EQ(c.y_bounds.size(), 2u);
  EXPECT_EQ(ToStd(s.run.noise.sensor_std), (std::vector<double>{0.0, 0.0}));

  doc["plant"]["model"] = "quadruple_tank_nmp";
  const Scenario nmp = ParseOk(doc);
  EXPECT_EQ(nmp.run.plant.params[0], 0.43);
  EXPECT_EQ(nmp.run.plant.params[1], 0.34);
  EXPECT_EQ(ToStd(nmp.run.controller.R), (std::vector<double>{1.0, 1.0}))
      << "expected the stronger input weight that keeps the non-minimum-phase loop from drifting";
}

TEST(ScenarioParse, EstimatorIsOpenLoopByDefaultAndAnEkfTakesItsDeviations) {
  json doc = Minimal();
  doc["plant"] = {{"model", "quadruple_tank"}};
  const eng::EstimatorConfig none = ParseOk(doc).run.controller.estimator;
  EXPECT_EQ(none.type, eng::EstimatorConfig::Type::open_loop);
  EXPECT_EQ(none.process_std.size(), 0);
  doc["controller"] = {{"estimator", {{"type", "open_loop"}}}};
  EXPECT_EQ(ParseOk(doc).run.controller.estimator.type, eng::EstimatorConfig::Type::open_loop);
  doc["controller"]["estimator"] = {{"type", "ekf"}};
  const eng::EstimatorConfig defaults = ParseOk(doc).run.controller.estimator;
  EXPECT_EQ(defaults.type, eng::EstimatorConfig::Type::ekf);
  EXPECT_EQ(defaults.process_std.size(), 0) << "expected the engine's default, 1e-3 per state";
  EXPECT_EQ(defaults.sensor_std.size(), 0) << "expected the engine's default, the noise's";
  doc["controller"]["estimator"] = {
      {"type", "ekf"}, {"process_std", {0.001, 0.001, 0.01, 0.01}}, {"sensor_std", {0.002, 0.003}}};
  const eng::EstimatorConfig e = ParseOk(doc).run.controller.estimator;
  EXPECT_EQ(ToStd(e.process_std), (std::vector<double>{0.001, 0.001, 0.01, 0.01}));
  EXPECT_EQ(ToStd(e.sensor_std), (std::vector<double>{0.002, 0.003}));
}

TEST(ScenarioParse, QuadrupleTankScalarsBroadcastToTheirOwnSizes) {
  json doc = Minimal();
  doc["plant"] = {{"model", "quadruple_tank"}, {"x0", 0.25}, {"params", {{"gamma2", 0.5}}}};
  doc["controller"] = {{"setpoint", 0.5},
                       {"Q", 2.0},
                       {"R", 0.3},
                       {"u_bounds", {0.0, 0.9}},
                       {"y_bounds", {0.0, 0.95}}};
  doc["noise"] = {{"sensor_std", 0.001}};
  doc["expect"] = {{"max_tracking_error", {{"after", 5}, {"value", 0.1}}}};
  const Scenario s = ParseOk(doc);
  EXPECT_EQ(ToStd(s.run.plant.x0), (std::vector<double>(4, 0.25)));
  EXPECT_EQ(s.run.plant.params[1], 0.5);
  const eng::ControllerConfig& c = s.run.controller;
  EXPECT_EQ(ToStd(c.setpoint), (std::vector<double>(2, 0.5)));
  EXPECT_EQ(ToStd(c.Q), (std::vector<double>(2, 2.0)));
  EXPECT_EQ(ToStd(c.R), (std::vector<double>(2, 0.3)));
  ASSERT_EQ(c.u_bounds.size(), 2u);
  EXPECT_EQ(c.u_bounds[1].hi, 0.9);
  ASSERT_EQ(c.y_bounds.size(), 2u);
  EXPECT_EQ(c.y_bounds[1].hi, 0.95);
  EXPECT_EQ(ToStd(s.run.noise.sensor_std), (std::vector<double>(2, 0.001)));
  ASSERT_TRUE(s.expect.max_tracking_error);
  EXPECT_EQ(s.expect.max_tracking_error->component, 0) << "expected tank 1 tracked by default";
}

}  // namespace
}  // namespace tubeguard::api

namespace tubeguard::api {
namespace {

TEST(ScenarioParse, WatchingDetectorsTakeTheirDefaultsAndTheirOrder) {
  const Scenario s = ParseEdited([](json& d) {
    d["detectors"] = json::parse(R"([
      {"name": "tube_cusum", "type": "cusum"},
      {"name": "obs", "type": "chi2", "residual": "observer", "threshold": 30, "window": 5},
      {"name": "ewma", "type": "ewma", "threshold": 0.02, "reset": false}])");
  });
  ASSERT_EQ(s.run.detectors.size(), 3u);
  const auto& c = s.run.detectors[0];
  EXPECT_EQ(c.name, "tube_cusum");
  EXPECT_EQ(c.residual, eng::DetectorSpec::Residual::tube);
  EXPECT_EQ(c.delta, 0.01);
  EXPECT_EQ(c.threshold, 0.1);
  EXPECT_TRUE(c.reset);
  const auto& o = s.run.detectors[1];
  EXPECT_EQ(o.type, eng::DetectorSpec::Type::chi2);
  EXPECT_EQ(o.residual, eng::DetectorSpec::Residual::observer);
  EXPECT_EQ(o.window, 5);
  EXPECT_EQ(o.sensor_std.size(), 0) << "empty: the noise's, filled in by the engine";
  EXPECT_FALSE(s.run.detectors[2].reset);
  EXPECT_EQ(s.run.detectors[2].lambda, 0.2);
}

}  // namespace
}  // namespace tubeguard::api

namespace tubeguard::api {
namespace {

TEST(ScenarioParse, ResponseDefaultsToNoneWithAnAutoReleaseAfterTenSeconds) {
  const Scenario none = ParseEdited([](json&) {});
  EXPECT_EQ(none.run.response.mode, eng::ResponseConfig::Mode::none);
  const Scenario s = ParseEdited([](json& d) { d["response"] = {{"mode", "model"}}; });
  EXPECT_EQ(s.run.response.mode, eng::ResponseConfig::Mode::model);
  EXPECT_TRUE(s.run.response.auto_release);
  EXPECT_EQ(s.run.response.hold, 10.0);
  EXPECT_FALSE(s.run.response.tolerance.has_value()) << "default: the detector's delta";
  EXPECT_TRUE(s.run.response.trigger_primary) << "default trigger: the primary detector";
  EXPECT_TRUE(s.run.response.trigger_detectors.empty());
}

TEST(ScenarioParse, ResponseTriggerNamesThePrimaryAndWatchingDetectorsByName) {
  auto parse = [](const json& trigger) {
    return ParseEdited([&](json& d) {
             d["detectors"] = {
                 {{"name", "cusum_a"}, {"type", "cusum"}},
                 {{"name", "obs"}, {"type", "chi2"}, {"residual", "observer"}, {"threshold", 30}}};
             d["response"] = {{"mode", "model"}, {"trigger", trigger}};
           })
        .run.response;
  };
  const eng::ResponseConfig watching = parse({"obs"});
  EXPECT_FALSE(watching.trigger_primary) << "a trigger list replaces the default";
  EXPECT_EQ(watching.trigger_detectors, std::vector<int>{1});
  const eng::ResponseConfig both = parse({"obs", "primary", "cusum_a"});
  EXPECT_TRUE(both.trigger_primary);
  EXPECT_EQ(both.trigger_detectors, (std::vector<int>{1, 0})) << "in the order given";
  const eng::ResponseConfig primary = parse({"primary"});
  EXPECT_TRUE(primary.trigger_primary);
  EXPECT_TRUE(primary.trigger_detectors.empty());
  // Like tolerance and hold, a trigger is accepted with mode none (a live command may engage
  // the response, and a campaign may sweep the mode): it is read only by a model response.
  const Scenario none = ParseEdited([](json& d) {
    d["detectors"] = {
        {{"name", "obs"}, {"type", "chi2"}, {"residual", "observer"}, {"threshold", 30}}};
    d["response"] = {{"trigger", {"obs"}}};
  });
  EXPECT_EQ(none.run.response.mode, eng::ResponseConfig::Mode::none);
  EXPECT_EQ(none.run.response.trigger_detectors, std::vector<int>{0});
}

}  // namespace
}  // namespace tubeguard::api
