// Configuration of one flexarm simulation (docs/architecture.md, docs/model.md §1). All quantities SI.
//
// A configuration is the sections every plant shares (grid, time, control, linear, the law's choice and
// the target's profile), held here, and the sections the plant owns (its [plant], [target],
// [controller] and [disturbance] fields), held by the plant's own PlantSections (plants/<kind>/
// config.hpp) behind one virtual interface. The field list of each section is given once, by its
// visit() member, which the validation, the Python binding and the step-test cache all use.
#pragma once

#include <initializer_list>
#include <limits>
#include <map>
#include <memory>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

namespace flexarm {

/// A visitor of configuration fields, as a virtual interface: how a plant's own sections, compiled apart,
/// are visited by the core's templated visitors (FieldVisitorOf). One overload per field type.
struct FieldVisitor {
  virtual ~FieldVisitor() = default;
  virtual void field(const char* name, double& x) = 0;
  virtual void field(const char* name, long& x) = 0;
  virtual void field(const char* name, std::string& x) = 0;
  virtual void field(const char* name, std::vector<double>& x) = 0;
  virtual void field(const char* name, std::vector<std::vector<double>>& x) = 0;
  virtual void field(const char* name, std::vector<std::string>& x) = 0;
  virtual void field(const char* name, std::map<std::string, double>& x) = 0;
  /// So that a section's visit(v) template reads the same for this visitor and a templated one.
  template <class T> void operator()(const char* name, T& x) { field(name, x); }
};

/// A templated visitor v(name, field) seen as a FieldVisitor.
template <class V> struct FieldVisitorOf final : FieldVisitor {
  V& v;
  explicit FieldVisitorOf(V& visitor) : v(visitor) {}
  void field(const char* n, double& x) override { v(n, x); }
  void field(const char* n, long& x) override { v(n, x); }
  void field(const char* n, std::string& x) override { v(n, x); }
  void field(const char* n, std::vector<double>& x) override { v(n, x); }
  void field(const char* n, std::vector<std::vector<double>>& x) override { v(n, x); }
  void field(const char* n, std::vector<std::string>& x) override { v(n, x); }
  void field(const char* n, std::map<std::string, double>& x) override { v(n, x); }
};

/// The sections a plant owns: their fields are the plant's; the core keeps beside them the fields every
/// plant's versions of these sections share (plant.kind, controller.kind and controller.params,
/// target.profile and target.ramp_time).
enum class PlantSection { plant, target, controller, disturbance };

/// A plant's own sections (its registry entry makes its defaults): copied with the Config that holds them.
/// A plant derives its Sections from PlantSectionsOf<Sections>, which gives clone(), assign() and visit().
struct PlantSections {
  virtual ~PlantSections() = default;
  /// plant.kind of the plant these sections are for
  virtual const char* kind() const = 0;
  virtual std::unique_ptr<PlantSections> clone() const = 0;
  /// Copies `other`'s fields into these sections if they are the same plant's (and says whether).
  virtual bool assign(const PlantSections& other) = 0;
  /// Visits the plant's own fields of `section` in their order.
  virtual void visit(PlantSection section, FieldVisitor& v) = 0;
};

/// clone(), assign() and visit() of a plant's Sections (CRTP): Self holds its four sections as members
/// plant, target, controller and disturbance, each with a visit(v) of its own fields.
template <class Self> struct PlantSectionsOf : PlantSections {
  void visit(PlantSection section, FieldVisitor& v) override {
    Self& s = static_cast<Self&>(*this);
    switch (section) {
      case PlantSection::plant: s.plant.visit(v); return;
      case PlantSection::target: s.target.visit(v); return;
      case PlantSection::controller: s.controller.visit(v); return;
      case PlantSection::disturbance: s.disturbance.visit(v); return;
    }
  }
  std::unique_ptr<PlantSections> clone() const override {
    return std::make_unique<Self>(static_cast<const Self&>(*this));
  }
  bool assign(const PlantSections& other) override {
    const auto* o = dynamic_cast<const Self*>(&other);
    if (o) static_cast<Self&>(*this) = *o;
    return o != nullptr;
  }
};

/// How the reference moves from the initial state to the plant's targets (every plant's [target] ends
/// with these). profile "step" is the paper's set-point (30); "quintic" moves the reference from the
/// initial angles to the targets over ramp_time with a quintic polynomial (zero rate and acceleration at
/// both ends), which removes the t = 0 torque step.
struct TargetProfile {
  std::string profile = "step";
  double ramp_time = 1.0;  ///< duration of the quintic (s)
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
  std::string integrator = "trapezoidal";  ///< "trapezoidal" (implicit, default), "explicit", "adaptive", "radau" or "dop853"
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
  /// The error-controlled schemes ("adaptive", "radau", "dop853"): steps of their own, records by dense output.
  bool error_controlled() const { return integrator == "adaptive" || integrator == "radau" || integrator == "dop853"; }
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

/// Visits the disturbance channels of a plant that names them `name` and stores them in `channel`: the
/// fields <name>_kind, _amplitude, _frequency, _phase, _time, _seed, _series, and _shape for the loads
/// along a link (names starting with q).
template <class V> void visit_channels(V&& v, std::initializer_list<std::pair<const char*, DisturbanceChannel*>> channels) {
  for (const auto& [name, ch] : channels) {
    const std::string n = name;
    v((n + "_kind").c_str(), ch->kind); v((n + "_amplitude").c_str(), ch->amplitude);
    v((n + "_frequency").c_str(), ch->frequency); v((n + "_phase").c_str(), ch->phase);
    v((n + "_time").c_str(), ch->time); v((n + "_seed").c_str(), ch->seed); v((n + "_series").c_str(), ch->series);
    if (n[0] == 'q') v((n + "_shape").c_str(), ch->shape);  // the loads along the link
  }
}

/// Components of a "noise" disturbance (frequencies bandwidth k / kNoiseComponents, k = 1..K).
constexpr int kNoiseComponents = 32;

/// The whole configuration. Which fields the sections "plant", "target", "controller" and "disturbance"
/// have depends on plant.kind: the plant's own (its PlantSections) with the shared ones; grid, time,
/// control and linear are every plant's. A Config is made for a plant (of()) and keeps its kind: a
/// configuration of another plant is another Config.
class Config {
 public:
  /// The default plant's defaults (the registry's first plant: the paper's nominal case, eq. (80)-(85)).
  Config();
  /// The defaults of the plant `kind` names (a ConfigError listing the registry's plants if none).
  static Config of(const std::string& kind);
  /// A Config holding these sections of a plant, with the core's defaults of the shared fields (how a
  /// registry entry makes its plant's defaults; of() then applies the plant's own defaults of them).
  explicit Config(std::unique_ptr<PlantSections> own);
  /// Copies hold their own sections. A move is a copy too: a Config is never left without its plant.
  Config(const Config& other);
  /// Assigning a configuration of the same plant copies its fields into these sections, so references to
  /// them (sections<S>()) stay valid; one of another plant replaces them (and such references end).
  Config& operator=(const Config& other);
  ~Config() = default;

  std::string law;  ///< controller.kind: a law of the registry the plant can use (its entry sets its default law)
  /// controller.params: a law of your own's parameters by name (no built-in law reads them, every plant
  /// has them): what sweeps and the command line vary for a Python or compiled law
  std::map<std::string, double> law_params;
  TargetProfile target;                    ///< target.profile, target.ramp_time
  GridParams grid;
  TimeParams time;
  ControlParams control;
  LinearParams linear;                     ///< the linear law's matrices (every plant)

  /// plant.kind: the plant these sections are for.
  const char* kind() const { return own_->kind(); }
  /// The plant's own sections, as its type S (plants/<kind>/config.hpp); a std::logic_error if they are
  /// another plant's.
  template <class S> const S& sections() const& { return checked<S>(own_.get()); }
  template <class S> S& sections() & { return checked<S>(own_.get()); }
  template <class S> const S& sections() const&& = delete;  ///< (a temporary's sections would dangle)

  /// Visits the sections, v(name, section), each section with a visit(field visitor) member.
  template <class V> void visit(V&& v) {
    Own p{*this, PlantSection::plant}, t{*this, PlantSection::target}, c{*this, PlantSection::controller},
        d{*this, PlantSection::disturbance};
    v("plant", p); v("target", t); v("controller", c); v("grid", grid); v("time", time); v("control", control);
    v("disturbance", d); v("linear", linear);
  }

  /// Throws ConfigError naming the field, the allowed range and the value when anything is invalid.
  void validate() const;

  long record_stride() const;   ///< record_every / dt (steps between records)
  long control_stride() const;  ///< control period / dt (0 for continuous control)

  static Config paper();       ///< nominal case, eq. (80)-(85): the default plant's defaults

 private:
  /// One of the plant's sections: its own fields, with the shared ones where they stand in its table.
  struct Own {
    Config& cfg;
    PlantSection section;
    template <class V> void visit(V&& v) {
      FieldVisitorOf<std::remove_reference_t<V>> fv(v);
      cfg.visit_own(section, fv);
    }
  };
  void visit_own(PlantSection section, FieldVisitor& v);
  template <class S> static S& checked(PlantSections* own) {
    if (auto* s = dynamic_cast<S*>(own)) return *s;
    wrong_plant(own->kind());
  }
  [[noreturn]] static void wrong_plant(const char* kind);

  std::unique_ptr<PlantSections> own_;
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
void target(const TargetProfile& t);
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
