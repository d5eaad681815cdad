// The plant interface's shared parts (core/plant.hpp).
#include "flexarm/core/plant.hpp"

namespace flexarm {

int PlantSchema::signal(const std::string& name) const {
  for (int i = 0; i < static_cast<int>(signals.size()); ++i)
    if (name == signals[i].name) return i;
  return -1;
}

}  // namespace flexarm
