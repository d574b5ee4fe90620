#include "engine/plant.hpp"

#include <algorithm>
#include <deque>

namespace tubeguard::engine {
namespace {

// A deque keeps descriptor addresses stable while plants register during static init.
std::deque<PlantDescriptor>& registry() {
  static std::deque<PlantDescriptor> plants;
  return plants;
}

}  // namespace

PlantRegistrar::PlantRegistrar(PlantDescriptor descriptor) {
  registry().push_back(std::move(descriptor));
}

const PlantDescriptor* find_plant(std::string_view name) {
  for (const auto& p : registry()) {
    if (p.name == name) return &p;
  }
  return nullptr;
}

std::vector<const PlantDescriptor*> all_plants() {
  std::vector<const PlantDescriptor*> out;
  for (const auto& p : registry()) out.push_back(&p);
  std::sort(out.begin(), out.end(), [](auto* a, auto* b) { return a->name < b->name; });
  return out;
}

}  // namespace tubeguard::engine
