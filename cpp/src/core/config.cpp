// Validation of the configuration (the benchmark runs without Python, so the core checks again).
#include "flexarm/core/config.hpp"

#include <cmath>
#include <limits>
#include <sstream>

#include "flexarm/core/errors.hpp"

namespace flexarm {
namespace {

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
void one_of(const std::string& f, const std::string& x, std::initializer_list<const char*> allowed) {
  std::string list;
  for (const char* a : allowed) {
    if (x == a) return;
    list += (list.empty() ? "" : ", ") + std::string("'") + a + "'";
  }
  throw ConfigError(f + " = '" + x + "' is not valid: expected one of " + list);
}

}  // namespace

int cells_for(double L, double dx) {
  const double n = std::floor(L / dx + 0.5);
  return n < 1e9 ? static_cast<int>(n) : 1000000000;  // (validation refuses anything above 5000)
}
int Config::N1() const { return cells_for(plant.L1, grid.dx); }
int Config::N2() const { return cells_for(plant.L2, grid.dx); }
long Config::record_stride() const { return std::lround(time.record_every / time.dt); }
long Config::control_stride() const { return std::lround(control.period / time.dt); }

void Config::validate() const {
  check_plant_kind(*this);  // the registry owns the plants' list
  const PlantParams& p = plant;
  for (auto [name, value] : {std::pair{"plant.L1", p.L1}, {"plant.L2", p.L2}, {"plant.EI1", p.EI1},
                             {"plant.EI2", p.EI2}, {"plant.rho1", p.rho1}, {"plant.rho2", p.rho2},
                             {"plant.Jm1", p.Jm1}, {"plant.Jm2", p.Jm2}, {"plant.Jt1", p.Jt1},
                             {"plant.Jt2", p.Jt2}, {"plant.m1", p.m1}, {"plant.m2", p.m2}, {"plant.mt", p.mt}})
    positive(name, value);
  one_of("plant.tip_moment", p.tip_moment, {"free", "rotary"});
  for (auto [name, value] : {std::pair{"plant.kv1", p.kv1}, {"plant.kv2", p.kv2}, {"plant.cv1", p.cv1},
                             {"plant.cv2", p.cv2}})
    if (!std::isfinite(value) || value < 0) fail(name, "a finite number >= 0", fmt(value));
  finite("target.theta1d", target.theta1d);
  finite("target.theta2d", target.theta2d);
  one_of("target.profile", target.profile, {"step", "quintic"});
  positive("target.ramp_time", target.ramp_time);

  const ControllerParams& c = controller;
  check_law(*this);  // and the laws' (which plants each supports)
  for (auto [name, value] : {std::pair{"controller.k1", c.k1}, {"controller.k2", c.k2}, {"controller.k3", c.k3},
                             {"controller.k4", c.k4}, {"controller.k5", c.k5}, {"controller.k6", c.k6},
                             {"controller.m2_hat", c.m2_hat}, {"controller.mt_hat", c.mt_hat},
                             {"controller.m2_min", c.m2_min}, {"controller.mt_max", c.mt_max}})
    positive(name, value);
  if (!std::isfinite(c.alpha) || c.alpha < 0) fail("controller.alpha", "a finite number >= 0", fmt(c.alpha));
  if (!std::isfinite(c.gamma) || c.gamma < 0) fail("controller.gamma", "a finite number >= 0", fmt(c.gamma));
  positive("controller.m2_max", c.m2_max);
  one_of("controller.adapt", c.adapt, {"both", "payload"});
  positive("controller.id_lambda", c.id_lambda);
  if (!(c.id_p0 > 0 && c.id_p0 <= 1e12)) fail("controller.id_p0", "0 < id_p0 <= 1e12", fmt(c.id_p0));
  positive("controller.id_rate", c.id_rate);
  if (!std::isfinite(c.id_forget) || c.id_forget < 0) fail("controller.id_forget", "a finite number >= 0", fmt(c.id_forget));
  if (c.kind == "identifier" && !(c.m2_max > c.m2_min))
    fail("controller.m2_max", "greater than controller.m2_min = " + fmt(c.m2_min) + " (the identifier's range of m2_hat)",
         fmt(c.m2_max));
  if (!(c.beta > 0 && c.beta < 1)) fail("controller.beta", "0 < beta < 1", fmt(c.beta));
  const size_t K = c.W0.size();
  if (K < 1) fail("controller.W0", "at least one neuron", "[]");
  if (c.sigma.size() != K)
    fail("controller.sigma", std::to_string(K) + " widths (one per neuron, as W0)", std::to_string(c.sigma.size()) + " values");
  if (c.centers.size() != K)
    fail("controller.centers", std::to_string(K) + " rows (one per neuron, as W0)", std::to_string(c.centers.size()) + " rows");
  for (size_t j = 0; j < K; ++j) {
    const std::string idx = "[" + std::to_string(j) + "]";
    positive("controller.sigma" + idx, c.sigma[j]);
    finite("controller.W0" + idx, c.W0[j]);
    if (c.centers[j].size() != 6)
      fail("controller.centers" + idx, "6 entries (e1, e2, de1, de2, u1(L1), u2(L2))", std::to_string(c.centers[j].size()) + " entries");
    for (size_t i = 0; i < 6; ++i) finite("controller.centers" + idx + "[" + std::to_string(i) + "]", c.centers[j][i]);
  }

  positive("grid.dx", grid.dx);
  for (auto [name, L] : {std::pair{"grid.dx (link 1)", p.L1}, {"grid.dx (link 2)", p.L2}}) {
    const int N = cells_for(L, grid.dx);
    if (N < 4 || N > 5000)
      fail(name, "4 to 5000 cells per link, i.e. dx in [" + fmt(L / 5000.5) + ", " + fmt(L / 4.5) + "] m", fmt(grid.dx) + " (" + std::to_string(N) + " cells)");
  }

  one_of("time.integrator", time.integrator, {"trapezoidal", "explicit", "adaptive"});
  if (!(time.dt > 0 && time.dt <= 0.1)) fail("time.dt", "0 < dt <= 0.1 s", fmt(time.dt));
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
  if (!(time.rtol >= 1e-12 && time.rtol <= 0.1)) fail("time.rtol", "1e-12 <= rtol <= 0.1", fmt(time.rtol));
  if (!(time.atol > 0 && time.atol <= 1.0)) fail("time.atol", "0 < atol <= 1", fmt(time.atol));
  if (!(time.max_step > 0)) fail("time.max_step", "a positive step (s), or inf for none", fmt(time.max_step));
  if (time.integrator == "adaptive" && !(time.duration / time.max_step <= kMaxSteps))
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
  // disturbances: kinds and finite parameters
  const DisturbanceParams& dist = disturbance;
  const std::pair<const char*, const DisturbanceChannel*> channels[] = {
      {"tau1", &dist.tau1}, {"tau2", &dist.tau2}, {"f1", &dist.f1}, {"f2", &dist.f2}, {"q1", &dist.q1}, {"q2", &dist.q2}};
  // a list of [a, b] pairs: a finite in [lo, hi] and strictly increasing, b finite
  auto pairs = [&](const std::string& field, const std::vector<std::vector<double>>& rows, double lo, double hi,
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
  };
  for (const auto& [name, ch] : channels) {
    const std::string f = std::string("disturbance.") + name;
    one_of(f + "_kind", ch->kind, {"none", "constant", "step", "sine", "noise", "series"});
    finite(f + "_amplitude", ch->amplitude);
    finite(f + "_phase", ch->phase);
    if (!std::isfinite(ch->frequency) || ch->frequency < 0) fail(f + "_frequency", "a finite number >= 0", fmt(ch->frequency));
    if (!std::isfinite(ch->time) || ch->time < 0) fail(f + "_time", "a finite number >= 0", fmt(ch->time));
    if ((ch->kind == "sine" || ch->kind == "noise") && ch->active() && !(ch->frequency <= 0.5 / time.dt))
      fail(f + "_frequency", "<= 1/(2 time.dt) = " + fmt(0.5 / time.dt) + " Hz (the time step's Nyquist frequency)",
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
  // payload changes: on step boundaries (after time.dt is known valid)
  const PlantParams& ps = plant;
  for (size_t k = 0; k < ps.mt_schedule.size(); ++k) {
    const std::string idx = "plant.mt_schedule[" + std::to_string(k) + "]";
    const auto& row = ps.mt_schedule[k];
    if (row.size() != 2) fail(idx, "a [t, mt] pair", std::to_string(row.size()) + " entries");
    positive(idx + "[0]", row[0]);
    positive(idx + "[1]", row[1]);
    if (k > 0 && !(row[0] > ps.mt_schedule[k - 1][0]))
      fail(idx + "[0]", "times strictly increasing, after " + fmt(ps.mt_schedule[k - 1][0]), fmt(row[0]));
    if (!(row[0] / time.dt <= kMaxSteps))
      fail(idx + "[0]", "t = n time.dt with n <= " + fmt(kMaxSteps), fmt(row[0]));
    const double n = std::round(row[0] / time.dt);
    if (n < 1 || std::abs(row[0] - n * time.dt) > 1e-9 * row[0])
      fail(idx + "[0]", "a multiple of time.dt = " + fmt(time.dt) + " s (a step boundary)", fmt(row[0]));
  }
}

Config Config::paper() { return Config{}; }

Config Config::comparison() {
  Config c;
  c.plant.L1 = 0.6; c.plant.L2 = 0.6; c.plant.EI1 = 2; c.plant.EI2 = 4; c.plant.rho1 = 0.2; c.plant.rho2 = 0.2;
  c.plant.Jm1 = 0.05; c.plant.Jm2 = 0.06; c.plant.Jt1 = 0.1; c.plant.Jt2 = 2; c.plant.m1 = 0.6;
  c.plant.m2 = 0.7; c.plant.mt = 2;
  return c;
}

}  // namespace flexarm
