// Configuration of one flexarm simulation (docs/model.md §1). All quantities SI.
//
// The field list of each section is given once, by its visit() member, which the validation, the
// Python binding and the benchmark's command line all use. Defaults are the paper's nominal case,
// eq. (80)-(85).
#pragma once

#include <initializer_list>
#include <limits>
#include <map>
#include <string>
#include <utility>
#include <vector>

namespace flexarm {

/// Physical parameters of the two flexible links, joints, tips and payload (eq. 80; Tables 1-2); kind
/// selects the plant.
struct PlantParams {
  std::string kind = "two_link";  ///< the plant (plants/registry.hpp): "two_link", the paper's arm
  double L1 = 0.6, L2 = 0.8;      ///< link lengths (m)
  double EI1 = 3.5, EI2 = 4.0;    ///< flexural rigidities (N m^2)
  double rho1 = 0.2, rho2 = 0.2;  ///< linear densities (kg/m)
  double Jm1 = 0.2, Jm2 = 0.2;    ///< motor (hub) inertias (kg m^2)
  double Jt1 = 0.6, Jt2 = 2.0;    ///< tip rotary inertias (kg m^2); Jt2 includes the payload
  double m1 = 0.55;               ///< motor-1 mass (kg); does not enter the model
  double m2 = 0.65;               ///< joint-2 mass, true value (kg); uncertain to the controller
  double mt = 2.0;                ///< payload mass, true value (kg); uncertain to the controller
  std::string tip_moment = "free";  ///< "free" (u''(L) = 0) or "rotary" (tip inertias Jt1, Jt2)
  double kv1 = 0.0, kv2 = 0.0;    ///< Kelvin-Voigt damping (s): moment EI (u'' + kv u_t'')
  double cv1 = 0.0, cv2 = 0.0;    ///< viscous damping (N s/m^2) on the absolute transverse velocity
  /// payload changes {t, mt}: from time t (a multiple of dt, increasing) the payload is mt (kg)
  std::vector<std::vector<double>> mt_schedule;

  template <class V> void visit(V&& v) {
    v("kind", kind); v("L1", L1); v("L2", L2); v("EI1", EI1); v("EI2", EI2); v("rho1", rho1); v("rho2", rho2);
    v("Jm1", Jm1); v("Jm2", Jm2); v("Jt1", Jt1); v("Jt2", Jt2); v("m1", m1); v("m2", m2); v("mt", mt);
    v("tip_moment", tip_moment); v("kv1", kv1); v("kv2", kv2); v("cv1", cv1); v("cv2", cv2);
    v("mt_schedule", mt_schedule);
  }
};

/// The single flexible link with a tip payload, plant.kind = "single_link" (docs/plants.md): a hub of
/// inertia Jh, one Euler-Bernoulli link, a tip payload of mass mt and rotary inertia Jt.
struct SingleLinkParams {
  double L = 0.8;     ///< link length (m)
  double EI = 4.0;    ///< flexural rigidity (N m^2)
  double rho = 0.2;   ///< linear density (kg/m)
  double Jh = 0.2;    ///< hub inertia (kg m^2)
  double mt = 0.5;    ///< payload mass, true value (kg); unknown to the adaptive law
  double Jt = 0.0;    ///< payload rotary inertia (kg m^2); 0: a point mass, w''(L) = 0
  double kv = 0.0;    ///< Kelvin-Voigt damping (s): moment EI (w'' + kv w_t'')
  double cv = 0.0;    ///< viscous damping (N s/m^2) on the absolute transverse velocity
  double theta_d = 0.5;  ///< target hub angle (rad), the [target] section's
  /// payload changes {t, mt}: from time t (a multiple of dt, increasing) the payload is mt (kg)
  std::vector<std::vector<double>> mt_schedule;
};

/// The single link's built-in laws (docs/plants.md): "classical" tau = -kp e - kd de, F = -ks ydot(L);
/// "pd" the hub PD alone; "adaptive" tau as "classical", F = -ka m_hat ydot(L) with m_hat estimated
/// from the tip balance (filter bandwidth lam, gain gamma, normalisation mu, bounds m_min, m_max).
struct SingleLinkControllerParams {
  double kp = 20.0;    ///< hub position gain (N m/rad)
  double kd = 5.0;     ///< hub rate gain (N m s/rad)
  double ks = 2.0;     ///< tip velocity gain of "classical" (N s/m)
  double ka = 4.0;     ///< mass-normalised tip damping of "adaptive" (1/s)
  double m_hat = 0.2;  ///< initial payload estimate of "adaptive" (kg)
  double m_min = 0.05, m_max = 5.0;  ///< bounds of the estimate (kg)
  double gamma = 5.0;  ///< adaptation rate (1/s)
  double lam = 20.0;   ///< filter bandwidth of the tip balance (1/s)
  double mu = 0.01;    ///< normalisation of the adaptation ((m/s^2)^2)
};

/// Desired joint angles (rad); theta2d is relative to link 1. profile "step" is the paper's set-point
/// (30); "quintic" moves the reference from the initial angles to the targets over ramp_time with a
/// quintic polynomial (zero rate and acceleration at both ends), which removes the t = 0 torque step.
struct TargetParams {
  double theta1d = 0.5, theta2d = 1.0;
  std::string profile = "step";
  double ramp_time = 1.0;  ///< duration of the quintic (s)
  template <class V> void visit(V&& v) {
    v("theta1d", theta1d); v("theta2d", theta2d); v("profile", profile); v("ramp_time", ramp_time);
  }
};

/// Sampled-data control: a control period with a zero-order hold, measurement noise, velocity
/// estimates and actuator saturation. period = 0 is continuous-time control (the paper's).
struct ControlParams {
  double period = 0.0;             ///< control period (s): 0 or a positive integer multiple of dt
  std::string velocity = "exact";  ///< "exact" rates, or "backward" differences of sampled angles and deflections
  double noise_angle = 0.0;        ///< std of the noise on theta1, theta2 (rad)
  double noise_rate = 0.0;         ///< std on dtheta1, dtheta2 (rad/s)
  double noise_deflection = 0.0;   ///< std on u1(L1), u2(L2) (m)
  double noise_velocity = 0.0;     ///< std on the tip velocities (m/s)
  double noise_curvature = 0.0;    ///< std on the curvatures at roots and tips (1/m)
  double noise_shear = 0.0;        ///< std on the third derivatives at the tips and u2 root (1/m^2)
  long seed = 0;                   ///< seed of the measurement noise
  double tau_max = std::numeric_limits<double>::infinity();  ///< |tau_i| limit (N m)
  double f_max = std::numeric_limits<double>::infinity();    ///< |f_i| limit (N)
  template <class V> void visit(V&& v) {
    v("period", period); v("velocity", velocity); v("noise_angle", noise_angle); v("noise_rate", noise_rate);
    v("noise_deflection", noise_deflection); v("noise_velocity", noise_velocity);
    v("noise_curvature", noise_curvature); v("noise_shear", noise_shear); v("seed", seed);
    v("tau_max", tau_max); v("f_max", f_max);
  }
  bool sampled() const { return period > 0; }
};

/// Controller choice, gains (31)-(34) and RBF network (35)-(41), (83)-(85).
struct ControllerParams {
  std::string kind = "rbf";  ///< a law of the registry: "rbf", "boundary", "adaptive", "identifier", "pd" or "none"
  double k1 = 600, k2 = 350, k3 = 600, k4 = 520, k5 = 10, k6 = 8;
  double alpha = 7.3, beta = 0.21;  ///< adaptation constants of (41)
  std::vector<double> sigma = std::vector<double>(6, 2000.0);  ///< Gaussian width per neuron (84)
  std::vector<std::vector<double>> centers = {{1, 1, 0, 0, 1, 1}, {2, 1, 0, 0, 1, 2}, {1, 1, 0, 0, 3, 2},
                                              {3, 1, 1, 2, 0, 1}, {2, 1, 2, 2, 1, 0}, {1, 1, 0, 0, 2, 1}};
  std::vector<double> W0 = std::vector<double>(6, 0.05);  ///< initial weights (83)
  double m2_hat = 0.58, mt_hat = 2.5;  ///< fixed estimates of the pure boundary controller
  double m2_min = 0.58, mt_max = 2.5;  ///< estimate bounds of the gain condition (72)
  double gamma = 0.21;                 ///< adaptation gain of "adaptive" (kg s^2/m^2)
  double m2_max = 1.0;                 ///< upper bound of the adapted m2_hat of "adaptive" (kg)
  std::string adapt = "both";          ///< "adaptive" adapts "both" (m2_hat, mt_hat) or the "payload" only
  double id_lambda = 0.2;              ///< filter bandwidth of "identifier" (1/s)
  double id_p0 = 1e5;                   ///< initial covariance of "identifier" (s/m^2): the regularisation
  double id_forget = 0.0;              ///< covariance resetting rate of "identifier" (1/s)
  double id_rate = 200.0;              ///< normalisation of "identifier": no estimate moves faster (1/s)
  /// a law of your own's parameters by name ([controller.params]; no built-in law reads them, every plant
  /// has them): what sweeps and the command line vary for a Python or compiled law
  std::map<std::string, double> params;

  template <class V> void visit(V&& v) {
    v("kind", kind); v("k1", k1); v("k2", k2); v("k3", k3); v("k4", k4); v("k5", k5); v("k6", k6);
    v("alpha", alpha); v("beta", beta); v("sigma", sigma); v("centers", centers); v("W0", W0);
    v("m2_hat", m2_hat); v("mt_hat", mt_hat); v("m2_min", m2_min); v("mt_max", mt_max);
    v("gamma", gamma); v("m2_max", m2_max); v("adapt", adapt);
    v("id_lambda", id_lambda); v("id_p0", id_p0); v("id_forget", id_forget); v("id_rate", id_rate);
    v("params", params);
  }
};

/// The built-in linear law, controller.kind = "linear", of every plant (docs/linear.md): a linear
/// controller on named measurements m (a subset of the plant's published ones, no oracle),
///     xc' = A xc + B (m - m_op),   u = u_op + C xc + D (m - m_op),   xc(0) = x0,
/// A nx x nx, B nx x nm, C nu x nx, D nu x nm (nu: the plant's inputs, in its order). Empty A: a static
/// law u = u_op + D (m - m_op); an empty D, x0, m_op or u_op is zero.
struct LinearParams {
  std::vector<std::string> measurements;  ///< the names the law reads, in the order of B's and D's columns
  std::vector<std::vector<double>> A, B, C, D;
  std::vector<double> x0, m_op, u_op;
  /// 0: a continuous law, xc' = A xc + B dm; > 0: a discrete one of this sample time (control.period),
  /// xc[k+1] = A xc[k] + B dm[k]
  double dt = 0.0;
  template <class V> void visit(V&& v) {
    v("measurements", measurements); v("A", A); v("B", B); v("C", C); v("D", D); v("x0", x0); v("m_op", m_op);
    v("u_op", u_op); v("dt", dt);
  }
};

/// Finite-difference grid: N_i = floor(L_i/dx + 1/2) cells per link, h_i = L_i / N_i.
struct GridParams {
  double dx = 0.06;  ///< target grid spacing (m)
  template <class V> void visit(V&& v) { v("dx", dx); }
};

/// Time integration and recording.
struct TimeParams {
  std::string integrator = "trapezoidal";  ///< "trapezoidal" (implicit, default), "explicit", "adaptive" or "radau"
  double dt = 5e-4;            ///< time step (s); adaptive: the first step, and the grid of records and control
  double rtol = 1e-5;          ///< adaptive: relative error per step
  double atol = 1e-6;          ///< adaptive: absolute error per step (state units)
  double max_step = std::numeric_limits<double>::infinity();  ///< adaptive: largest step (s)
  /// adaptive, radau: rtol and atol of named state blocks (Plant::blocks()); the others take rtol, atol
  std::map<std::string, double> rtol_blocks, atol_blocks;
  double duration = 15.0;      ///< simulated time of run() (s)
  double record_every = 5e-3;  ///< record interval (s), a positive integer multiple of dt
  double newton_tol = 1e-10;   ///< Newton tolerance: max|dy| <= tol (1 + max|y|)
  /// trapezoidal: Newton's stopping test, "fixed" (newton_tol) or "scaled" (each component below 0.1 of
  /// its local error estimate, newton_tol the floor)
  std::string newton = "fixed";
  double memory_limit = 4e9;   ///< most bytes the records of one run may take
  /// the record fields a run keeps: "all", names of the plant's record fields (PlantSchema::records) or of
  /// its groups (PlantSchema::record_groups, "inputs"); t is always kept
  std::vector<std::string> record = {"all"};
  /// The error-controlled schemes ("adaptive", "radau"): steps of their own, records by dense output.
  bool error_controlled() const { return integrator == "adaptive" || integrator == "radau"; }
  template <class V> void visit(V&& v) {
    v("integrator", integrator); v("dt", dt); v("duration", duration); v("record_every", record_every);
    v("newton_tol", newton_tol); v("newton", newton); v("memory_limit", memory_limit);
    v("rtol", rtol); v("atol", atol); v("max_step", max_step);
    v("rtol_blocks", rtol_blocks); v("atol_blocks", atol_blocks); v("record", record);
  }
};

/// Disturbances the plant receives and no law sees (docs/model.md §3): on each joint torque, each tip
/// force and along each link (uniform, per unit length). kind "none", "constant", "step" (from time on),
/// "sine" (amplitude sin(2 pi frequency (t - time) + phase), from time on), "noise" (band-limited, of
/// standard deviation amplitude and bandwidth frequency, from time on: a random-phase multisine of
/// kNoiseComponents components, phases drawn from seed) or "series" (amplitude times the linear
/// interpolation of the [t, value] pairs of series; zero outside their span).
struct DisturbanceChannel {
  std::string kind = "none";
  double amplitude = 0.0, frequency = 0.0, phase = 0.0, time = 0.0;
  long seed = 0;
  std::vector<std::vector<double>> series;
  /// loads along a link (q1, q2) only: [x/L, factor] pairs, the load's shape along the link (linear in
  /// between, the end factors held beyond); empty: uniform
  std::vector<std::vector<double>> shape;
  bool active() const { return kind != "none" && amplitude != 0.0; }
};

/// Components of a "noise" disturbance (frequencies bandwidth k / kNoiseComponents, k = 1..K).
constexpr int kNoiseComponents = 32;

struct DisturbanceParams {
  DisturbanceChannel tau1;
  DisturbanceChannel tau2;
  DisturbanceChannel f1;
  DisturbanceChannel f2;
  DisturbanceChannel q1;
  DisturbanceChannel q2;
  bool any() const { return tau1.active() || tau2.active() || f1.active() || f2.active() || q1.active() || q2.active(); }
  template <class V> void visit(V&& v) {
    v("tau1_kind", tau1.kind); v("tau1_amplitude", tau1.amplitude); v("tau1_frequency", tau1.frequency); v("tau1_phase", tau1.phase); v("tau1_time", tau1.time); v("tau1_seed", tau1.seed); v("tau1_series", tau1.series);
    v("tau2_kind", tau2.kind); v("tau2_amplitude", tau2.amplitude); v("tau2_frequency", tau2.frequency); v("tau2_phase", tau2.phase); v("tau2_time", tau2.time); v("tau2_seed", tau2.seed); v("tau2_series", tau2.series);
    v("f1_kind", f1.kind); v("f1_amplitude", f1.amplitude); v("f1_frequency", f1.frequency); v("f1_phase", f1.phase); v("f1_time", f1.time); v("f1_seed", f1.seed); v("f1_series", f1.series);
    v("f2_kind", f2.kind); v("f2_amplitude", f2.amplitude); v("f2_frequency", f2.frequency); v("f2_phase", f2.phase); v("f2_time", f2.time); v("f2_seed", f2.seed); v("f2_series", f2.series);
    v("q1_kind", q1.kind); v("q1_amplitude", q1.amplitude); v("q1_frequency", q1.frequency); v("q1_phase", q1.phase); v("q1_time", q1.time); v("q1_seed", q1.seed); v("q1_series", q1.series); v("q1_shape", q1.shape);
    v("q2_kind", q2.kind); v("q2_amplitude", q2.amplitude); v("q2_frequency", q2.frequency); v("q2_phase", q2.phase); v("q2_time", q2.time); v("q2_seed", q2.seed); v("q2_series", q2.series); v("q2_shape", q2.shape);
  }
};

/// The whole configuration: its sections.
struct Config;

/// The sections of the single link, as views on the Config's storage: its own parameters, and the
/// fields it shares with every plant (plant.kind, controller.kind, the target's profile, the
/// disturbance channels, which it stores in tau1, f1 and q1 of DisturbanceParams as tau, f and q).
struct SingleLinkPlantView {
  std::string& kind;
  SingleLinkParams& p;
  template <class V> void visit(V&& v) {
    v("kind", kind); v("L", p.L); v("EI", p.EI); v("rho", p.rho); v("Jh", p.Jh); v("mt", p.mt); v("Jt", p.Jt);
    v("kv", p.kv); v("cv", p.cv); v("mt_schedule", p.mt_schedule);
  }
};
struct SingleLinkTargetView {
  double& theta_d;
  TargetParams& t;
  template <class V> void visit(V&& v) { v("theta_d", theta_d); v("profile", t.profile); v("ramp_time", t.ramp_time); }
};
struct SingleLinkControllerView {
  std::string& kind;
  SingleLinkControllerParams& c;
  std::map<std::string, double>& params;  ///< stored with the two-link arm's (ControllerParams::params)
  template <class V> void visit(V&& v) {
    v("kind", kind); v("kp", c.kp); v("kd", c.kd); v("ks", c.ks); v("ka", c.ka); v("m_hat", c.m_hat);
    v("m_min", c.m_min); v("m_max", c.m_max); v("gamma", c.gamma); v("lam", c.lam); v("mu", c.mu);
    v("params", params);
  }
};
/// The disturbance channels of a plant that names them `names` and stores them in `channels`.
template <class V> void visit_channels(V&& v, std::initializer_list<std::pair<const char*, DisturbanceChannel*>> channels) {
  for (const auto& [name, ch] : channels) {
    const std::string n = name;
    v((n + "_kind").c_str(), ch->kind); v((n + "_amplitude").c_str(), ch->amplitude);
    v((n + "_frequency").c_str(), ch->frequency); v((n + "_phase").c_str(), ch->phase);
    v((n + "_time").c_str(), ch->time); v((n + "_seed").c_str(), ch->seed); v((n + "_series").c_str(), ch->series);
    if (n[0] == 'q') v((n + "_shape").c_str(), ch->shape);  // the loads along the link
  }
}
struct SingleLinkDisturbanceView {
  DisturbanceParams& d;
  template <class V> void visit(V&& v) { visit_channels(v, {{"tau", &d.tau1}, {"f", &d.f1}, {"q", &d.q1}}); }
};

/// The whole configuration: its sections. Which fields the sections "plant", "target", "controller"
/// and "disturbance" have depends on plant.kind (visit() gives the plant's own); grid, time and
/// control are every plant's.
struct Config {
  PlantParams plant;
  TargetParams target;
  ControllerParams controller;
  GridParams grid;
  TimeParams time;
  ControlParams control;
  DisturbanceParams disturbance;
  LinearParams linear;                           ///< the linear law's matrices (every plant)
  SingleLinkParams single_link;                  ///< plant.kind = "single_link": its [plant] and theta_d
  SingleLinkControllerParams single_link_controller;  ///< and its [controller]

  template <class V> void visit(V&& v) {
    if (plant.kind == "single_link") {
      SingleLinkPlantView p{plant.kind, single_link};
      SingleLinkTargetView t{single_link.theta_d, target};
      SingleLinkControllerView c{controller.kind, single_link_controller, controller.params};
      SingleLinkDisturbanceView d{disturbance};
      v("plant", p); v("target", t); v("controller", c); v("grid", grid); v("time", time); v("control", control);
      v("disturbance", d); v("linear", linear);
      return;
    }
    v("plant", plant); v("target", target); v("controller", controller); v("grid", grid); v("time", time);
    v("control", control); v("disturbance", disturbance); v("linear", linear);
  }

  /// Throws ConfigError naming the field, the allowed range and the value when anything is invalid.
  void validate() const;

  /// The kind of the plant: a Config that names another plant is checked by that plant's rules.
  const std::string& kind() const { return plant.kind; }
  int N1() const;            ///< cells of link 1
  int N2() const;            ///< cells of link 2
  int K() const { return static_cast<int>(controller.W0.size()); }  ///< RBF neurons
  long record_stride() const;  ///< record_every / dt (steps between records)
  long control_stride() const;  ///< control period / dt (0 for continuous control)

  static Config paper();       ///< nominal case, eq. (80)-(85)
  static Config comparison();  ///< comparison with pure boundary control, Tables 1-2
};

/// Cells for a link of length L at target spacing dx: floor(L/dx + 1/2).
int cells_for(double L, double dx);

/// Most steps one run may take (duration / dt).
constexpr double kMaxSteps = 1e11;
// Validation needs the registry of plants and laws, one layer up: these three are declared here and
// defined with the registry (plants/registry.cpp).
/// Throws ConfigError unless plant.kind names a plant of the registry; then runs that plant's own checks
/// of its sections (its registry entry's validate).
void check_plant_kind(const Config& cfg);

/// Checks every plant's validation uses (core/config.cpp): each throws ConfigError naming the field, the
/// allowed range and the value.
namespace check {
[[noreturn]] void fail(const std::string& field, const std::string& range, const std::string& given);
void finite(const std::string& field, double x);
void positive(const std::string& field, double x);
void nonnegative(const std::string& field, double x);
void one_of(const std::string& field, const std::string& x, std::initializer_list<const char*> allowed);
/// The cells of a link of length L at grid.dx: 4 to 5000 (field names the link in messages).
void cells(const std::string& field, double L, double dx);
/// A disturbance channel `name` (its fields disturbance.<name>_*) under the time step dt.
void channel(const std::string& name, const DisturbanceChannel& ch, double dt);
/// A payload schedule (field, e.g. "plant.mt_schedule") on the step grid of dt.
void schedule(const std::string& field, const std::vector<std::vector<double>>& rows, double dt);
/// The target's profile and ramp time.
void target(const TargetParams& t);
std::string fmt(double x);
}  // namespace check
/// Throws ConfigError unless controller.kind names a built-in law that supports the plant (and, for
/// "linear", unless the [linear] section fits the plant's measurements and inputs).
void check_law(const Config& cfg);
/// Which fields of the plant's record schema cfg's time.record keeps (one flag per field; t always); a
/// ConfigError naming the entry of time.record that names no field or group of the plant.
std::vector<bool> recorded_fields(const Config& cfg);
/// Bytes of one record row (the fields time.record keeps) for cfg's grid and built-in law.
double record_row_bytes(const Config& cfg);

}  // namespace flexarm
