// The events of a live session as the stream shows them: each type's name and data.
#include "api/csv.hpp"
#include "api/live.hpp"

namespace tubeguard::api {

using nlohmann::json;

namespace {

template <class... F>
struct Overloaded : F... {
  using F::operator()...;
};
template <class... F>
Overloaded(F...) -> Overloaded<F...>;

}  // namespace

const char* event_name(const LiveEvent& event) {
  return std::visit(Overloaded{[](const SampleEvent&) { return "sample"; },
                               [](const AlarmEvent&) { return "alarm"; },
                               [](const CommandEvent&) { return "command"; },
                               [](const StateEvent&) { return "state"; }},
                    event);
}

json event_data(const LiveEvent& event) {
  return std::visit(
      Overloaded{[](const SampleEvent& e) { return sample_json(e.sample, detector_names(e.run)); },
                 [](const AlarmEvent& e) {
                   return alarm_json({e.t, e.k, e.statistic});
                 },
                 [](const CommandEvent& e) { return e.entry; },
                 [](const StateEvent& e) -> json {
                   return {{"state", state_name(e.state)}, {"k", e.k}, {"t", e.t}};
                 }},
      event);
}

}  // namespace tubeguard::api
