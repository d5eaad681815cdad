// The registry of plants and built-in laws (plants/registry.hpp), and the parts of the configuration's
// validation that need it (core/config.hpp).
#include "flexarm/plants/registry.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "flexarm/control/linear_law.hpp"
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
       [](const Config& c, int nc) { return two_link::record_widths(two_link::cells1(c), two_link::cells2(c), nc); },
       &two_link::validate, "rbf",
       [] {
         Config c(std::make_unique<two_link::Sections>());
         c.law = "rbf";
         return c;
       },
       {{"comparison", &two_link::comparison}}},
      {"single_link", "a single flexible link on a hub, with a tip payload: one Euler-Bernoulli link, hub torque and tip force",
       &single_link::schema,
       [](const Config& c, int nc) { return std::unique_ptr<Plant>(new single_link::Plant(c, nc)); }, &single_link::laws,
       [](const Config& c, int nc) { return single_link::record_widths(c, nc); }, &single_link::validate, "classical",
       [] {  // a smooth move: a step of the hub's target bends this light link by a third of its length
         Config c(std::make_unique<single_link::Sections>());
         c.law = "classical";
         c.target.profile = "quintic";
         c.target.ramp_time = 1.5;
         return c;
       },
       {}},
  };
  return plants;
}

namespace {
/// The registry entry of plant.kind = `kind` (a ConfigError listing the registry's plants if none).
const PlantInfo& plant_named(const std::string& kind) {
  if (const PlantInfo* p = find_plant(kind)) return *p;
  throw ConfigError("plant.kind = '" + kind + "' is not valid: expected one of " + plant_names_quoted());
}
}  // namespace

// The Config's constructors that name a plant: the registry's (core/config.hpp declares them).
Config::Config() : Config(plant_registry().front().defaults()) {}

Config Config::of(const std::string& kind) { return plant_named(kind).defaults(); }

Config plant_case(const std::string& plant, const std::string& name) {
  const PlantInfo* p = &plant_named(plant);
  if (name == "defaults") return p->defaults();
  std::string names = "'defaults'";
  for (const auto& [n, make] : p->cases) {
    if (n == name) return make();
    names += ", '" + n + "'";
  }
  throw ConfigError("case '" + name + "' is not a configuration of plant.kind = '" + plant + "': expected one of " + names);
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

const PlantInfo& plant_of(const Config& cfg) { return plant_named(cfg.kind()); }

std::unique_ptr<Plant> make_plant(const Config& cfg, int nc) { return plant_of(cfg).make(cfg, nc); }

namespace {
/// The index in the plant's Signals of each name of linear.measurements (validated).
std::vector<int> linear_signals(const Config& cfg) {
  const PlantSchema& s = plant_of(cfg).schema();
  std::vector<int> idx;
  for (const std::string& name : cfg.linear.measurements)
    for (int i = 0; i < static_cast<int>(s.signals.size()); ++i)
      if (name == s.signals[i].name) idx.push_back(i);
  return idx;
}

LawInfo linear_law() {
  return {"linear", "a linear controller on named measurements: xc' = A xc + B (m - m_op), u = u_op + C xc + D (m - m_op) "
          "(the [linear] section)", {}, [](const Config& c) {
            return std::unique_ptr<Controller>(new LinearLaw(c.linear, linear_signals(c),
                                                             static_cast<int>(plant_of(c).schema().inputs.size())));
          }, /*oracle_free=*/true};
}

/// The most states a linear law may have (as for a law from outside the core).
constexpr size_t kMaxLinearStates = 1000;

std::string shape(size_t rows, size_t cols) { return std::to_string(rows) + " x " + std::to_string(cols); }

/// A matrix field of [linear]: rows x cols of finite numbers, or empty when it may be (zero).
void check_matrix(const std::string& field, const std::vector<std::vector<double>>& m, size_t rows, size_t cols,
                  bool may_be_empty, const std::string& why) {
  if (m.empty() && (may_be_empty || rows == 0 || cols == 0)) return;
  if (m.size() != rows)
    throw ConfigError(field + " has " + std::to_string(m.size()) + " rows: expected " + shape(rows, cols) + " (" + why +
                      ")");
  for (size_t i = 0; i < m.size(); ++i) {
    if (m[i].size() != cols)
      throw ConfigError(field + "[" + std::to_string(i) + "] has " + std::to_string(m[i].size()) +
                        " entries: expected " + std::to_string(cols) + " (" + why + ")");
    for (size_t j = 0; j < cols; ++j) check::finite(field + "[" + std::to_string(i) + "][" + std::to_string(j) + "]", m[i][j]);
  }
}
void check_vector(const std::string& field, const std::vector<double>& v, size_t n, const std::string& why) {
  if (v.empty()) return;
  if (v.size() != n)
    throw ConfigError(field + " has " + std::to_string(v.size()) + " entries: expected " + std::to_string(n) + " (" +
                      why + ") or [] (zeros)");
  for (size_t i = 0; i < n; ++i) check::finite(field + "[" + std::to_string(i) + "]", v[i]);
}

/// The [linear] section against the plant: names it publishes (no oracle), shapes that fit.
void check_linear(const Config& cfg) {
  const LinearParams& p = cfg.linear;
  const PlantSchema& s = plant_of(cfg).schema();
  std::string names;
  for (const SignalInfo& i : s.signals)
    if (!i.oracle) names += (names.empty() ? "" : ", ") + std::string(i.name);
  if (p.measurements.empty())
    check::fail("linear.measurements", "a list of 1 or more of the plant's measurements (" + names + ")", "[]");
  for (size_t j = 0; j < p.measurements.size(); ++j) {
    const std::string& m = p.measurements[j];
    bool known = false;
    for (const SignalInfo& i : s.signals) known = known || (m == i.name && !i.oracle);
    if (!known)
      check::fail("linear.measurements[" + std::to_string(j) + "]",
                  "one of the measurements of plant.kind = '" + std::string(cfg.kind()) + "' (" + names + ")", "'" + m + "'");
    for (size_t k = 0; k < j; ++k)
      if (p.measurements[k] == m)
        check::fail("linear.measurements[" + std::to_string(j) + "]", "names that appear once", "'" + m + "' again");
  }
  const size_t nx = p.A.size(), nm = p.measurements.size(), nu = s.inputs.size();
  if (nx > kMaxLinearStates)
    throw ConfigError("linear.A has " + std::to_string(nx) + " rows: expected at most " +
                      std::to_string(kMaxLinearStates) + " states (reduce the controller first)");
  std::string inputs;
  for (const InputInfo& i : s.inputs) inputs += (inputs.empty() ? "" : ", ") + std::string(i.name);
  if (nx > 0) check_matrix("linear.A", p.A, nx, nx, false, "square: nx = " + std::to_string(nx) + " states");
  check_matrix("linear.B", p.B, nx, nm, false, "nx = " + std::to_string(nx) + " states by nm = " + std::to_string(nm) + " measurements");
  check_matrix("linear.C", p.C, nu, nx, false, std::to_string(nu) + " inputs (" + inputs + ") by nx = " + std::to_string(nx) + " states");
  check_matrix("linear.D", p.D, nu, nm, true, std::to_string(nu) + " inputs (" + inputs + ") by nm = " + std::to_string(nm) + " measurements");
  check_vector("linear.x0", p.x0, nx, "the law's nx = " + std::to_string(nx) + " states");
  check_vector("linear.m_op", p.m_op, nm, "one per measurement");
  check_vector("linear.u_op", p.u_op, nu, "one per input: " + inputs);
  if (nx == 0 && p.D.empty())
    check::fail("linear.D", shape(nu, nm) + " (a static law needs D; a dynamic one A, B, C)", "[]");
  if (p.dt > 0 && !(std::abs(p.dt - cfg.control.period) <= 1e-9 * p.dt))
    check::fail("linear.dt", "control.period = " + check::fmt(cfg.control.period) +
                " s (a discrete law runs at the control period; 0 for a continuous law)", check::fmt(p.dt));
}
}  // namespace

const std::vector<LawInfo>& law_registry() {
  static const std::vector<LawInfo> laws = [] {
    std::vector<LawInfo> all;
    for (const PlantInfo& p : plant_registry())
      for (LawInfo& law : p.laws()) all.push_back(std::move(law));
    for (LawInfo& law : generic_laws()) all.push_back(std::move(law));
    all.push_back(linear_law());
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
  return find_law(cfg.law, cfg.kind())->make(cfg);
}

int law_state_size(const Config& cfg) { return make_controller(cfg)->state_size(); }

bool law_reads_oracle(const std::string& name, const std::string& plant) {
  if (const LawInfo* law = find_law(name, plant); law && law->oracle_free) return false;  // nothing to build
  Config cfg = Config::of(plant);
  cfg.law = name;
  return make_controller(cfg)->reads_oracle();
}

// ------------------------------------------------------------------------ validation (config.hpp)
void check_plant_kind(const Config& cfg) { plant_of(cfg).validate(cfg); }

void check_law(const Config& cfg) {
  const std::string& kind = cfg.law;
  const PlantInfo& plant = plant_of(cfg);
  if (find_law(kind, plant.name)) {
    if (kind == "linear") check_linear(cfg);
    return;
  }
  bool elsewhere = false;
  for (const LawInfo& law : law_registry()) elsewhere = elsewhere || law.name == kind;
  if (!elsewhere)
    throw ConfigError("controller.kind = '" + kind + "' is not valid: expected one of " + law_names_quoted(plant.name));
  throw ConfigError("controller.kind = '" + kind + "' is not valid for plant.kind = '" + plant.name +
                    "': expected one of " + law_names_quoted(plant.name) + " (a law of your own may read the plant's "
                    "signals " + signal_names(plant.schema()) + ")");
}

std::vector<bool> recorded_fields(const Config& cfg) {
  const PlantSchema& s = plant_of(cfg).schema();
  const std::vector<RecordFieldInfo>& fields = s.records;
  const std::vector<std::string>& names = cfg.time.record;
  std::vector<bool> out(fields.size(), false);
  if (names.empty())
    throw ConfigError("time.record = [] is not valid: expected 'all' or at least one record field (t is always kept)");
  out[0] = true;  // t
  auto index = [&](const std::string& name) {
    for (size_t k = 0; k < fields.size(); ++k)
      if (fields[k].name == name) return static_cast<int>(k);
    return -1;
  };
  for (size_t j = 0; j < names.size(); ++j) {
    const std::string& name = names[j];
    if (std::find(names.begin(), names.begin() + j, name) != names.begin() + j)
      throw ConfigError("time.record[" + std::to_string(j) + "] = '" + name + "' appears twice: expected each name once");
    if (name == "all") {
      if (names.size() > 1)
        throw ConfigError("time.record[" + std::to_string(j) + "] = 'all' is not valid beside other names: 'all' "
                          "keeps every field; give it alone, or name the fields");
      std::fill(out.begin(), out.end(), true);
      continue;
    }
    const int k = index(name);
    if (k >= 0) {
      out[k] = true;
      continue;
    }
    bool group = false;
    for (const auto& [g, members] : s.record_groups)
      if (g == name) {
        group = true;
        for (const std::string& m : members) {
          const int k = index(m);
          if (k < 0) throw std::logic_error("record group '" + g + "' names no record field '" + m + "'");
          out[k] = true;
        }
      }
    if (group) continue;
    std::string list = "'all'";
    for (const auto& [g, members] : s.record_groups) list += ", '" + g + "'";
    for (const RecordFieldInfo& f : fields) list += ", '" + std::string(f.name) + "'";
    throw ConfigError("time.record[" + std::to_string(j) + "] = '" + name + "' is not valid for plant.kind = '" +
                      std::string(cfg.kind()) + "': expected one of " + list);
  }
  return out;
}

double record_row_bytes(const Config& cfg) {
  const std::vector<int> widths = plant_of(cfg).record_widths(cfg, law_state_size(cfg));
  const std::vector<bool> kept = recorded_fields(cfg);
  double bytes = 0.0;
  for (size_t k = 0; k < widths.size(); ++k) bytes += kept[k] ? 8.0 * widths[k] : 0.0;
  return bytes;
}

}  // namespace flexarm
