// The plant interface: what every plant of the core declares and provides, and what everything else
// (the control stage, the System, the integrators, the Simulator, the bindings) uses, naming no plant
// (docs/architecture.md).
//
// A plant is a set of PDEs on a grid with ODE boundary conditions, written as a second-order system
// in its generalised coordinates q plus first-order states of its own:
//
//   y = [ q (npos) | v = q' (npos) | the plant's first-order states (nint) | the law's state (nc) ]
//
// and it declares, as data:
//   - its boundary signals and measurements (SignalInfo): the names a law, the environment and the
//     records use, in the order of the Signals entries (a plant may keep internal entries after them);
//   - its inputs (InputInfo: names, units, which actuator limit applies) and its disturbance channels;
//   - its record fields (RecordFieldInfo), its state blocks (StateBlock) and component names;
//   - its joints (which signals the reference tracks), and how its measurements are sampled (noise
//     groups, backward differences);
//   - the structure the integrators exploit (the band order of the bordered solver, the positions the
//     structured stability analysis keeps, the interior stencil's explicit limit).
// Every evaluation is allocation-free and const: what changes along a run lives in the System's Data.
#pragma once

#include <string>
#include <vector>

#include "flexarm/core/config.hpp"

namespace flexarm {

constexpr int kMaxSignals = 40;      ///< room for a plant's signals (published and internal)
constexpr int kMaxInputs = 8;        ///< room for a plant's inputs
constexpr int kMaxChannels = 8;      ///< room for a plant's disturbance channels
constexpr int kMaxDifferences = 8;   ///< room for the positions a plant differentiates (backward differences)
/// Limit on |y_i| beyond which a state counts as exploding (and a signal as diverged).
constexpr double kBlowUpLimit = 1e6;

/// A plant's boundary signals and measurements at one state: entry i is the plant's SignalInfo i (the
/// published measurements first, then the plant's internal entries). A plain value type: copies are cheap.
struct Signals {
  double v[kMaxSignals] = {};
  double& operator[](int i) { return v[i]; }
  double operator[](int i) const { return v[i]; }
};

/// The inputs a law gives the plant, in the order of the plant's InputInfo, and the law's estimate of
/// the plant's uncertain quantity (recorded; the two-link arm's a_hat).
struct Inputs {
  double u[kMaxInputs] = {};
  double estimate = 0.0;
  double& operator[](int i) { return u[i]; }
  double operator[](int i) const { return u[i]; }
};

/// The disturbances acting at one time, in the order of the plant's ChannelInfo: each channel's value
/// and (for the channels that declare it) its integral since t = 0.
struct Loads {
  double value[kMaxChannels] = {};
  double integral[kMaxChannels] = {};
};

/// The noise group of a sampled measurement (the [control] section's noise_* fields).
enum class Noise { Angle, Rate, Deflection, Velocity, Curvature, Shear };
/// The actuator limit that applies to an input (control.tau_max or control.f_max).
enum class Limit { Torque, Force };

struct SignalInfo {
  const char* name;
  const char* unit;
  const char* description;
  bool oracle;  ///< not measurable on a real plant: a law that does not declare reads_oracle() gets NaN
};
struct InputInfo {
  const char* name;
  const char* unit;
  const char* description;
  Limit limit;
};
/// A disturbance channel: its name (the [disturbance] section's prefix) and whether the plant reads
/// its integral.
struct ChannelInfo {
  const char* name;
  const char* unit;
  bool integral;
};

/// Where a record field's values come from: the plant, or the parts every plant shares.
enum class RecordSource { Plant, Time, Estimate, LawState, Lyapunov, Dissipation, DisturbancePower };
/// One recorded field: name, width (a number, a grid size such as "N1+1", or "nc", the law's state
/// size), whether it is one value per row, unit, meaning and source.
struct RecordFieldInfo {
  const char* name;
  const char* width;
  bool scalar;
  const char* unit;
  const char* description;
  RecordSource source;
};

/// A joint the reference tracks: the signals of its angle and rate, and where the tracking errors go.
struct Joint {
  int angle, rate, error, rate_error;
};
/// A sampled measurement: the signal and its noise group.
struct Measured {
  int signal;
  Noise noise;
};
/// A named block of the state vector (a slice [start, start + size)).
struct StateBlock {
  std::string name;
  int start, size;
};

/// What a plant's type declares without an instance: for validation, the Python layer and the docs.
struct PlantSchema {
  std::vector<SignalInfo> signals;        ///< the published measurements, in the order of Signals
  std::vector<InputInfo> inputs;          ///< in the order of Inputs
  std::vector<ChannelInfo> channels;      ///< in the order of Loads
  std::vector<RecordFieldInfo> records;   ///< in recording order
  /// names time.record may use for several record fields at once ("inputs": the inputs applied)
  std::vector<std::pair<std::string, std::vector<std::string>>> record_groups;
  int internal_signals = 0;               ///< Signals entries after the published ones
  const char* estimate = "estimate";      ///< the name of the law's estimate (Inputs::estimate)
};

/// Offsets of the generic parts of the state vector: [q | v | plant first-order | law state].
struct Layout {
  int npos = 0;   ///< generalised coordinates q
  int nint = 0;   ///< the plant's first-order states
  int nc = 0;     ///< the law's state
  int rate = 0;   ///< start of v (= npos)
  int integ = 0;  ///< start of the plant's first-order states (= 2 npos)
  int ctrl = 0;   ///< start of the law's state
  int n = 0;      ///< total size
  Layout() = default;
  Layout(int npos, int nint, int nc)
      : npos(npos), nint(nint), nc(nc), rate(npos), integ(2 * npos), ctrl(2 * npos + nint), n(2 * npos + nint + nc) {}
};

/// A payload and its changes {t, m} (from time t, a multiple of dt, the payload is m).
struct PayloadSchedule {
  double initial = 0.0;
  std::vector<std::vector<double>> changes;
  /// The payload at time t: right-continuous, a change at t applies from t on.
  double at(double t) const;
  /// Every payload: the initial one, then the changes'.
  std::vector<double> payloads() const;
  /// The times of the changes, increasing.
  std::vector<double> times() const;
};

/// The factors at nodes 0..N of a load along a link of shape [x/L, factor] pairs (linear between them,
/// the end factors held beyond; empty: 1, a uniform load).
std::vector<double> load_shape(const std::vector<std::vector<double>>& shape, int N);

class Plant {
 public:
  virtual ~Plant() = default;

  virtual const char* kind() const = 0;
  virtual const PlantSchema& schema() const = 0;
  const Layout& layout() const { return lay_; }

  // ---------------------------------------------------------------------------------- the state
  /// The named blocks of the state (the law's block "W" included), as slices.
  virtual std::vector<StateBlock> blocks() const = 0;
  /// The name of state component i, e.g. "theta1", "u2[13]", "du1[4]", "I2", "W[0]".
  virtual std::string component_name(int i) const = 0;
  /// The node positions of each field on its grid, by name (e.g. "x1", "x2").
  virtual std::vector<std::pair<std::string, std::vector<double>>> grids() const = 0;

  // ------------------------------------------------------------------------------- evaluation
  /// Doubles of scratch memory the evaluations below need (the System's Data holds them).
  virtual int scratch_size() const = 0;
  /// The boundary signals of state y with the payload mt in effect (the tracking errors are left to
  /// the control stage). Leaves in scratch what accelerations() and the energies read. O(N).
  virtual void signals(const double* y, double mt, Signals& s, double* scratch) const = 0;
  /// The accelerations of q (npos entries into acc) and the rates of the plant's first-order states
  /// (nint into dfirst) under the inputs `in` and the disturbances `loads` (nullptr: none); s and
  /// scratch as signals() left them for the same y. O(N).
  virtual void accelerations(const double* y, const Signals& s, const Inputs& in, const Loads* loads, double* acc,
                             double* dfirst, const double* scratch) const = 0;
  /// The tangent of signals(): ds = (d signals / dy) dy at y, exactly (analytic), in the direction dy
  /// (the tracking errors are left to the control stage). s and scratch as signals() left them for y;
  /// writes into dscratch (scratch_size() doubles) what accelerations_tangent() reads. O(N).
  virtual void signals_tangent(const double* y, const Signals& s, const double* dy, Signals& ds,
                               double* dscratch) const = 0;
  /// The tangent of accelerations() at (y, in, loads) in the direction (dy, din, dloads), exactly: the
  /// directional derivatives of the accelerations (npos into dacc) and of the first-order rates (nint
  /// into ddfirst). s, scratch as signals() left them for y; ds, dscratch as signals_tangent() left
  /// them for dy. loads, dloads: nullptr for none. O(N).
  virtual void accelerations_tangent(const double* y, const Signals& s, const Inputs& in, const Loads* loads,
                                     const double* dy, const Signals& ds, const Inputs& din, const Loads* dloads,
                                     double* dacc, double* ddfirst, const double* scratch,
                                     const double* dscratch) const = 0;
  /// The Lyapunov (energy) function of the plant under its law's gains at y, from the signals s of y
  /// with their tracking errors (scratch as signals() left it; it may be overwritten).
  virtual double lyapunov(const double* y, const Signals& s, double* scratch) const = 0;
  /// Whether any structural damping is configured.
  virtual bool damped() const = 0;
  /// The power the structural damping takes out of the Lyapunov function at y (W, >= 0).
  virtual double dissipation(const double* y, const Signals& s) const = 0;
  /// The power the disturbances d put into the Lyapunov function at y (W).
  virtual double disturbance_power(const double* y, const Signals& s, const Loads& d) const = 0;

  // ----------------------------------------------------------------------------------- payload
  /// The payload at time t (its schedule: right-continuous, a change at t applies from t on).
  virtual double payload_at(double t) const = 0;
  /// Every payload a run carries: the initial one, then the schedule's.
  virtual std::vector<double> payloads() const = 0;
  /// Whether the payload changes along a run.
  virtual bool scheduled() const = 0;
  /// The times of the payload's changes (s), increasing.
  virtual std::vector<double> change_times() const = 0;

  // --------------------------------------------------------------------------------- disturbances
  /// The configured course of each channel of the schema, in its order.
  virtual std::vector<DisturbanceChannel> disturbance_channels() const = 0;

  // -------------------------------------------------------------------------- the control stage
  /// The joints the reference tracks, and their targets (rad).
  virtual std::vector<Joint> joints() const = 0;
  virtual std::vector<double> targets() const = 0;
  /// The measurements a sampled controller reads, with their noise groups, in the order the noise
  /// is drawn: positions (and curvatures) first, then the rates (replaced by backward differences).
  virtual std::vector<Measured> measured_positions() const = 0;
  virtual std::vector<Measured> measured_rates() const = 0;
  /// Recomputes the internal entries of measured signals m from the measured ones.
  virtual void derive(Signals& m) const = 0;
  /// The positions whose backward differences give the measured rates (into z, at most kMaxDifferences;
  /// returns how many).
  virtual int difference_positions(const Signals& m, double* z) const = 0;
  /// The measured rates from the positions z now and zprev one interval T before.
  virtual void rates_from_differences(Signals& m, const double* z, const double* zprev, double T) const = 0;

  // --------------------------------------------------------------------- the integrators' structure
  /// The state indices, in order, that the bordered banded solver tries to keep in its band, and the
  /// band's half width.
  virtual std::vector<int> band_order() const = 0;
  virtual int band_width() const = 0;
  /// The positions q the structured stability analysis keeps when the `nodes` nodes next to every
  /// boundary are kept (the rest is the interior stencil's).
  virtual std::vector<int> border_positions(int nodes) const = 0;
  /// The explicit scheme's limit of the interior stencil's highest mode (s).
  virtual double stencil_limit() const = 0;
  /// The magnitude of component i in the random states that probe the sparsity of F (its typical size:
  /// a pattern probed at states of the right size misses no coupling).
  virtual double probe_scale(int i) const = 0;

  // ------------------------------------------------------------------------------------ records
  /// The width of record field k (of schema().records) on this grid with a law state of nc entries.
  virtual int record_width(int k) const = 0;
  /// Writes the plant's record fields (source Plant) of state y into rows[k] (one row each; none where
  /// rows[k] is null, a field time.record leaves out; the entries of other fields are not touched).
  virtual void record(const double* y, const Signals& s, const Inputs& in, double* const* rows) const = 0;

 protected:
  Layout lay_;
};

}  // namespace flexarm
