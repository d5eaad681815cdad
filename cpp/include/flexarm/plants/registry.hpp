// The registry of plants and of the built-in laws: one entry per plant (adding a plant = its folder
// under plants/ + one line in registry.cpp), each with the laws written for it; the laws every plant
// can use come from control/ (generic_laws()).
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "flexarm/control/controller.hpp"
#include "flexarm/core/config.hpp"
#include "flexarm/core/plant.hpp"

namespace flexarm {

/// A plant of the registry: what validation, the Python layer and the docs need to know about it.
struct PlantInfo {
  std::string name;         ///< plant.kind
  std::string description;
  const PlantSchema& (*schema)();
  /// The plant of a validated configuration, with a law state of nc entries.
  std::function<std::unique_ptr<Plant>(const Config&, int nc)> make;
  /// The laws written for it.
  std::function<std::vector<LawInfo>()> laws;
  /// The width of each record field on cfg's grid with a law state of nc entries (before any plant is built).
  std::function<std::vector<int>(const Config&, int nc)> record_widths;
  /// Checks the plant's own sections of cfg (ConfigError naming the field, the range and the value).
  void (*validate)(const Config&);
  /// The law a configuration of this plant uses when it names none (controller.kind's default).
  const char* default_law;
  /// The plant's default configuration: its own sections' defaults, and its defaults of the fields it
  /// shares with every plant (its law, its target's profile). Config::of(name) returns it.
  Config (*defaults)();
  /// Named configurations of the plant beside its defaults (e.g. the paper's comparison case).
  std::vector<std::pair<std::string, Config (*)()>> cases;
};

/// The configuration `name` of the plant `plant` ("defaults" or one of its registry entry's cases; a
/// ConfigError listing them if none).
Config plant_case(const std::string& plant, const std::string& name);
/// Every plant, the paper's two-link arm first.
const std::vector<PlantInfo>& plant_registry();
/// The registry entry of `name`, or nullptr.
const PlantInfo* find_plant(const std::string& name);
/// The registry's plant names, quoted and comma-separated (for messages).
std::string plant_names_quoted();
/// The plant of cfg (plant.kind; a ConfigError listing the registry if unknown).
const PlantInfo& plant_of(const Config& cfg);
/// The plant cfg names, built on its grid (cfg is validated).
std::unique_ptr<Plant> make_plant(const Config& cfg, int nc);

/// Every built-in law: each plant's own laws, then the laws every plant can use.
const std::vector<LawInfo>& law_registry();
/// The law `name` for plant `plant`, or nullptr.
const LawInfo* find_law(const std::string& name, const std::string& plant = "two_link");
/// The names of the laws plant `plant` can use, quoted and comma-separated (for messages).
std::string law_names_quoted(const std::string& plant = "two_link");
/// The controller that cfg.controller.kind names for cfg's plant (a ConfigError if none).
std::unique_ptr<Controller> make_controller(const Config& cfg);
/// The size of that controller's state (its state_size()).
int law_state_size(const Config& cfg);
/// Whether the built-in law `name` reads the oracle (its reads_oracle(), on the plant's nominal case).
bool law_reads_oracle(const std::string& name, const std::string& plant = "two_link");

}  // namespace flexarm
