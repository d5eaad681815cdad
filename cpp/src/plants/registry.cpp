// The registry of plants and built-in laws (plants/registry.hpp), and the parts of the configuration's
// validation that need it (core/config.hpp).
#include "flexarm/plants/registry.hpp"

#include "flexarm/core/errors.hpp"
#include "flexarm/plants/two_link/laws.hpp"
#include "flexarm/plants/two_link/plant.hpp"
#include "flexarm/plants/single_link/laws.hpp"
#include "flexarm/plants/single_link/plant.hpp"

namespace flexarm {

const std::vector<PlantInfo>& plant_registry() {
  static const std::vector<PlantInfo> plants = {
      {"two_link", "the paper's planar two-link arm: two Euler-Bernoulli links, joints, tips and payload",
       &two_link::schema,
       [](const Config& c, int nc) { return std::unique_ptr<Plant>(new two_link::Plant(c, nc)); }, &two_link::laws,
       [](const Config& c, int nc) { return two_link::record_row_bytes(c.N1(), c.N2(), nc); }, &two_link::validate, "rbf",
       [](Config& c) { c.controller.kind = "rbf"; }},
      {"single_link", "a single flexible link on a hub, with a tip payload: one Euler-Bernoulli link, hub torque and tip force",
       &single_link::schema,
       [](const Config& c, int nc) { return std::unique_ptr<Plant>(new single_link::Plant(c, nc)); }, &single_link::laws,
       [](const Config& c, int nc) { return single_link::record_row_bytes(c, nc); }, &single_link::validate, "classical",
       [](Config& c) {  // a smooth move: a step of the hub's target bends this light link by a third of its length
         c.controller.kind = "classical";
         c.target.profile = "quintic";
         c.target.ramp_time = 1.5;
       }},
  };
  return plants;
}

void apply_plant_defaults(Config& cfg) {
  if (const PlantInfo* p = find_plant(cfg.plant.kind)) p->defaults(cfg);
}

const PlantInfo* find_plant(const std::string& name) {
  for (const PlantInfo& p : plant_registry())
    if (p.name == name) return &p;
  return nullptr;
}

std::string plant_names_quoted() {
  std::string list;
  for (const PlantInfo& p : plant_registry()) list += (list.empty() ? "'" : ", '") + p.name + "'";
  return list;
}

const PlantInfo& plant_of(const Config& cfg) {
  if (const PlantInfo* p = find_plant(cfg.plant.kind)) return *p;
  throw ConfigError("plant.kind = '" + cfg.plant.kind + "' is not valid: expected one of " + plant_names_quoted());
}

std::unique_ptr<Plant> make_plant(const Config& cfg, int nc) { return plant_of(cfg).make(cfg, nc); }

const std::vector<LawInfo>& law_registry() {
  static const std::vector<LawInfo> laws = [] {
    std::vector<LawInfo> all;
    for (const PlantInfo& p : plant_registry())
      for (LawInfo& law : p.laws()) all.push_back(std::move(law));
    for (LawInfo& law : generic_laws()) all.push_back(std::move(law));
    return all;
  }();
  return laws;
}

const LawInfo* find_law(const std::string& name, const std::string& plant) {
  for (const LawInfo& law : law_registry())
    if (law.name == name && law.supports(plant)) return &law;
  return nullptr;
}

std::string law_names_quoted(const std::string& plant) {
  std::string list;
  for (const LawInfo& law : law_registry())
    if (law.supports(plant)) list += (list.empty() ? "'" : ", '") + law.name + "'";
  return list;
}

namespace {
std::string signal_names(const PlantSchema& s) {
  std::string list;
  for (const SignalInfo& i : s.signals) list += (list.empty() ? "" : ", ") + std::string(i.name);
  return list;
}
}  // namespace

std::unique_ptr<Controller> make_controller(const Config& cfg) {
  check_law(cfg);
  return find_law(cfg.controller.kind, cfg.plant.kind)->make(cfg);
}

int law_state_size(const Config& cfg) { return make_controller(cfg)->state_size(); }

bool law_reads_oracle(const std::string& name, const std::string& plant) {
  Config cfg = Config::paper();
  cfg.plant.kind = plant;
  apply_plant_defaults(cfg);
  cfg.controller.kind = name;
  return make_controller(cfg)->reads_oracle();
}

// ------------------------------------------------------------------------ validation (config.hpp)
void check_plant_kind(const Config& cfg) { plant_of(cfg).validate(cfg); }

void check_law(const Config& cfg) {
  const std::string& kind = cfg.controller.kind;
  const PlantInfo& plant = plant_of(cfg);
  if (find_law(kind, plant.name)) return;
  bool elsewhere = false;
  for (const LawInfo& law : law_registry()) elsewhere = elsewhere || law.name == kind;
  if (!elsewhere)
    throw ConfigError("controller.kind = '" + kind + "' is not valid: expected one of " + law_names_quoted(plant.name));
  throw ConfigError("controller.kind = '" + kind + "' is not valid for plant.kind = '" + plant.name +
                    "': expected one of " + law_names_quoted(plant.name) + " (a law of your own may read the plant's "
                    "signals " + signal_names(plant.schema()) + ")");
}

double record_row_bytes(const Config& cfg) { return plant_of(cfg).row_bytes(cfg, law_state_size(cfg)); }

}  // namespace flexarm
