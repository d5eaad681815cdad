// Validation of the configuration (the benchmark runs without Python, so the core checks again).
#include "flexarm/core/config.hpp"

#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "flexarm/core/errors.hpp"

namespace flexarm {
namespace check {

std::string fmt(double x) {
  std::ostringstream s;
  s.precision(12);
  s << x;
  return s.str();
}

[[noreturn]] void fail(const std::string& field, const std::string& range, const std::string& given) {
  throw ConfigError(field + " = " + given + " is out of range: expected " + range);
}

void finite(const std::string& f, double x) {
  if (!std::isfinite(x)) fail(f, "a finite number", fmt(x));
}
void positive(const std::string& f, double x) {
  if (!std::isfinite(x) || !(x > 0)) fail(f, "a finite number > 0", fmt(x));
}
void nonnegative(const std::string& f, double x) {
  if (!std::isfinite(x) || x < 0) fail(f, "a finite number >= 0", fmt(x));
}
void one_of(const std::string& f, const std::string& x, std::initializer_list<const char*> allowed) {
  std::string list;
  for (const char* a : allowed) {
    if (x == a) return;
    list += (list.empty() ? "" : ", ") + std::string("'") + a + "'";
  }
  throw ConfigError(f + " = '" + x + "' is not valid: expected one of " + list);
}

void cells(const std::string& field, double L, double dx) {
  const int N = cells_for(L, dx);
  if (N < 4 || N > 5000)
    fail(field, "4 to 5000 cells per link, i.e. dx in [" + fmt(L / 5000.5) + ", " + fmt(L / 4.5) + "] m",
         fmt(dx) + " (" + std::to_string(N) + " cells)");
}

namespace {
// a list of [a, b] pairs: a finite in [lo, hi] and strictly increasing, b finite
void pairs(const std::string& field, const std::vector<std::vector<double>>& rows, double lo, double hi,
           const char* pair, const char* first, const char* firsts) {
  for (size_t k = 0; k < rows.size(); ++k) {
    const std::string idx = field + "[" + std::to_string(k) + "]";
    const auto& row = rows[k];
    if (row.size() != 2) fail(idx, std::string("a ") + pair + " pair", std::to_string(row.size()) + " entries");
    if (!(row[0] >= lo && row[0] <= hi))
      fail(idx + "[0]", std::string("a finite ") + first +
           (hi < std::numeric_limits<double>::max() ? " in [" + fmt(lo) + ", " + fmt(hi) + "]" : " >= " + fmt(lo)),
           fmt(row[0]));
    finite(idx + "[1]", row[1]);
    if (k > 0 && !(row[0] > rows[k - 1][0]))
      fail(idx + "[0]", std::string(firsts) + " strictly increasing, after " + fmt(rows[k - 1][0]), fmt(row[0]));
  }
}
}  // namespace

void channel(const std::string& name, const DisturbanceChannel& c, double dt) {
  const DisturbanceChannel* ch = &c;
  const std::string f = std::string("disturbance.") + name;
  one_of(f + "_kind", ch->kind, {"none", "constant", "step", "sine", "noise", "series"});
  finite(f + "_amplitude", ch->amplitude);
  finite(f + "_phase", ch->phase);
  if (!std::isfinite(ch->frequency) || ch->frequency < 0) fail(f + "_frequency", "a finite number >= 0", fmt(ch->frequency));
  if (!std::isfinite(ch->time) || ch->time < 0) fail(f + "_time", "a finite number >= 0", fmt(ch->time));
  if ((ch->kind == "sine" || ch->kind == "noise") && ch->active() && !(ch->frequency <= 0.5 / dt))
    fail(f + "_frequency", "<= 1/(2 time.dt) = " + fmt(0.5 / dt) + " Hz (the time step's Nyquist frequency)",
         fmt(ch->frequency));
  if (ch->kind == "noise" && ch->active() && !(ch->frequency > 0))
    fail(f + "_frequency", "> 0 Hz: the bandwidth of a 'noise' disturbance", fmt(ch->frequency));
  if (ch->kind == "noise" && ch->amplitude < 0)
    fail(f + "_amplitude", ">= 0: the standard deviation of a 'noise' disturbance", fmt(ch->amplitude));
  if (ch->seed < 0) fail(f + "_seed", "an integer >= 0", std::to_string(ch->seed));
  pairs(f + "_series", ch->series, 0.0, std::numeric_limits<double>::max(), "[t, value]", "time", "times");
  if (ch->kind == "series" && ch->series.size() < 2)
    fail(f + "_series", "at least 2 [t, value] pairs for kind 'series'", std::to_string(ch->series.size()) + " pairs");
  if (ch->kind == "series" && ch->amplitude == 0.0)
    fail(f + "_amplitude", "nonzero for kind 'series' (it scales the series: 1 takes it as given)", fmt(ch->amplitude));
  pairs(f + "_shape", ch->shape, 0.0, 1.0, "[x/L, factor]", "position x/L", "positions");
  if (ch->shape.size() == 1)
    fail(f + "_shape", "empty (uniform) or at least 2 [x/L, factor] pairs", "1 pair");
  if (ch->kind != "series" && !ch->series.empty())
    fail(f + "_series", "empty unless " + std::string(name) + "_kind = 'series' (it is '" + ch->kind + "')",
         std::to_string(ch->series.size()) + " pairs");
}

void schedule(const std::string& field, const std::vector<std::vector<double>>& rows, double dt) {
  for (size_t k = 0; k < rows.size(); ++k) {
    const std::string idx = field + "[" + std::to_string(k) + "]";
    const auto& row = rows[k];
    if (row.size() != 2) fail(idx, "a [t, mt] pair", std::to_string(row.size()) + " entries");
    positive(idx + "[0]", row[0]);
    positive(idx + "[1]", row[1]);
    if (k > 0 && !(row[0] > rows[k - 1][0]))
      fail(idx + "[0]", "times strictly increasing, after " + fmt(rows[k - 1][0]), fmt(row[0]));
    if (!(row[0] / dt <= kMaxSteps))
      fail(idx + "[0]", "t = n time.dt with n <= " + fmt(kMaxSteps), fmt(row[0]));
    const double n = std::round(row[0] / dt);
    if (n < 1 || std::abs(row[0] - n * dt) > 1e-9 * row[0])
      fail(idx + "[0]", "a multiple of time.dt = " + fmt(dt) + " s (a step boundary)", fmt(row[0]));
  }
}

void target(const TargetProfile& t) {
  one_of("target.profile", t.profile, {"step", "quintic"});
  positive("target.ramp_time", t.ramp_time);
}

}  // namespace check

int cells_for(double L, double dx) {
  const double n = std::floor(L / dx + 0.5);
  return n < 1e9 ? static_cast<int>(n) : 1000000000;  // (validation refuses anything above 5000)
}
long Config::record_stride() const { return std::lround(time.record_every / time.dt); }
long Config::control_stride() const { return std::lround(control.period / time.dt); }

void Config::validate() const {
  using namespace check;
  positive("grid.dx", grid.dx);
  one_of("time.integrator", time.integrator, {"trapezoidal", "explicit", "adaptive", "radau", "dop853"});
  if (!(time.dt > 0 && time.dt <= 0.1)) fail("time.dt", "0 < dt <= 0.1 s", fmt(time.dt));
  for (const auto& [name, value] : law_params) finite("controller.params." + name, value);
  check_plant_kind(*this);  // the registry owns the plants' list, and each plant checks its own sections
  check_law(*this);         // and the laws' (which plants each supports)

  finite("time.duration", time.duration);
  if (time.duration < time.dt * (1 - 1e-9)) fail("time.duration", ">= dt = " + fmt(time.dt) + " s", fmt(time.duration));
  positive("time.record_every", time.record_every);
  const double ratio = time.record_every / time.dt;
  if (!(ratio <= kMaxSteps) || ratio < 1 - 1e-9 || std::abs(ratio - std::round(ratio)) > 1e-9 * ratio)
    fail("time.record_every", "a positive integer multiple of dt = " + fmt(time.dt) + " s", fmt(time.record_every));
  if (time.record_every > time.duration * (1 + 1e-9))
    fail("time.record_every", "<= duration = " + fmt(time.duration) + " s", fmt(time.record_every));
  const double steps = time.duration / time.dt;
  if (!(steps <= kMaxSteps))
    fail("time.duration", "at most " + fmt(kMaxSteps) + " steps of time.dt = " + fmt(time.dt) + " s, i.e. duration <= " +
         fmt(kMaxSteps * time.dt) + " s", fmt(time.duration) + " (" + fmt(steps) + " steps)");
  positive("time.memory_limit", time.memory_limit);
  nonnegative("linear.dt", linear.dt);  // (its match with control.period: the linear law's own check)
  {
    const double rows = std::floor(time.duration / time.record_every + 1e-9) + 1.0;
    const double row = record_row_bytes(*this);
    if (rows * row > time.memory_limit)
      throw ConfigError("the records of this run would take " + fmt(rows * row / 1e9) + " GB (" + fmt(rows) +
                        " records of " + fmt(row) + " bytes), above time.memory_limit = " + fmt(time.memory_limit / 1e9) +
                        " GB: raise time.record_every, shorten time.duration or coarsen grid.dx, or raise "
                        "time.memory_limit");
  }
  finite("time.newton_tol", time.newton_tol);
  if (!(time.newton_tol > 0 && time.newton_tol <= 1e-3)) fail("time.newton_tol", "0 < newton_tol <= 1e-3", fmt(time.newton_tol));
  if (time.newton != "fixed" && time.newton != "scaled") fail("time.newton", "'fixed' or 'scaled'", "'" + time.newton + "'");
  if (!(time.rtol >= 1e-12 && time.rtol <= 0.1)) fail("time.rtol", "1e-12 <= rtol <= 0.1", fmt(time.rtol));
  if (!(time.atol >= 1e-14 && time.atol <= 1.0)) fail("time.atol", "1e-14 <= atol <= 1", fmt(time.atol));
  if (!(time.max_step > 0)) fail("time.max_step", "a positive step (s), or inf for none", fmt(time.max_step));
  for (const auto& [name, value] : time.rtol_blocks)
    if (!(value >= 1e-12 && value <= 0.1)) fail("time.rtol_blocks." + name, "1e-12 <= " + name + " <= 0.1", fmt(value));
  for (const auto& [name, value] : time.atol_blocks)
    if (!(value >= 1e-14 && value <= 1.0)) fail("time.atol_blocks." + name, "1e-14 <= " + name + " <= 1", fmt(value));
  if (time.error_controlled() && !(time.duration / time.max_step <= kMaxSteps))
    fail("time.max_step", ">= duration / " + fmt(kMaxSteps) + " = " + fmt(time.duration / kMaxSteps) +
         " s (at most " + fmt(kMaxSteps) + " steps per run)", fmt(time.max_step));

  const ControlParams& k = control;
  if (!std::isfinite(k.period) || k.period < 0)
    fail("control.period", "0 (continuous) or a positive multiple of dt", fmt(k.period));
  if (k.period > 0) {
    const double r = k.period / time.dt;
    if (!(r <= kMaxSteps) || r < 1 - 1e-9 || std::abs(r - std::round(r)) > 1e-9 * r)
      fail("control.period", "0 (continuous) or a positive integer multiple of dt = " + fmt(time.dt) + " s", fmt(k.period));
  }
  one_of("control.velocity", k.velocity, {"exact", "backward"});
  for (auto [name, value] : {std::pair{"control.noise_angle", k.noise_angle}, {"control.noise_rate", k.noise_rate},
                             {"control.noise_deflection", k.noise_deflection}, {"control.noise_velocity", k.noise_velocity},
                             {"control.noise_curvature", k.noise_curvature}, {"control.noise_shear", k.noise_shear}}) {
    if (!std::isfinite(value) || value < 0) fail(name, "a finite number >= 0 (standard deviation)", fmt(value));
    if (value > 0 && k.period == 0) fail(name, "0 unless control.period > 0 (noise is sampled)", fmt(value));
  }
  if (k.velocity == "backward" && k.period == 0)
    throw ConfigError("control.velocity = 'backward' needs a control period: set control.period > 0");
  if (k.seed < 0) fail("control.seed", ">= 0", std::to_string(k.seed));
  if (std::isnan(k.tau_max) || !(k.tau_max > 0)) fail("control.tau_max", "> 0 (inf: no limit)", fmt(k.tau_max));
  if (std::isnan(k.f_max) || !(k.f_max > 0)) fail("control.f_max", "> 0 (inf: no limit)", fmt(k.f_max));
  // the limits act on the held inputs of a sampled controller (a clip inside the implicit
  // integrator's residual would make it non-smooth)
  if (k.period == 0 && std::isfinite(k.tau_max))
    fail("control.tau_max", "inf unless control.period > 0 (saturation acts on the sampled inputs)", fmt(k.tau_max));
  if (k.period == 0 && std::isfinite(k.f_max))
    fail("control.f_max", "inf unless control.period > 0 (saturation acts on the sampled inputs)", fmt(k.f_max));
}

Config Config::paper() { return Config(); }

Config::Config(std::unique_ptr<PlantSections> own) : own_(std::move(own)) {
  if (!own_) throw std::invalid_argument("Config: a plant's sections, not none");
}
Config::Config(const Config& o)
    : law(o.law), law_params(o.law_params), target(o.target), grid(o.grid), time(o.time), control(o.control),
      linear(o.linear), own_(o.own_->clone()) {}
Config& Config::operator=(const Config& o) {
  if (this == &o) return *this;
  std::unique_ptr<PlantSections> replaced;
  if (!own_->assign(*o.own_)) replaced = o.own_->clone();  // (before any field changes: clone may throw)
  law = o.law;
  law_params = o.law_params;
  target = o.target;
  grid = o.grid;
  time = o.time;
  control = o.control;
  linear = o.linear;
  if (replaced) own_ = std::move(replaced);
  return *this;
}

void Config::wrong_plant(const char* kind) {
  throw std::logic_error(std::string("Config: these are the sections of plant.kind = '") + kind +
                         "', not of the plant asked for");
}

void Config::visit_own(PlantSection section, FieldVisitor& v) {
  switch (section) {
    case PlantSection::plant: {  // kind first: it decides the rest (a Config keeps its plant)
      std::string k = kind();
      v("kind", k);
      if (k != kind())
        throw ConfigError("plant.kind = '" + k + "' cannot be set on a configuration of plant.kind = '" + kind() +
                          "': make the configuration for that plant (Config::of)");
      own_->visit(section, v);
      return;
    }
    case PlantSection::target:
      own_->visit(section, v);
      v("profile", target.profile);
      v("ramp_time", target.ramp_time);
      return;
    case PlantSection::controller:
      v("kind", law);
      own_->visit(section, v);
      v("params", law_params);
      return;
    case PlantSection::disturbance:
      own_->visit(section, v);
      return;
  }
}

}  // namespace flexarm
