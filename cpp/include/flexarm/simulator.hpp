// Simulator: owns the state, the system and the integrator; steps, runs and records (docs/model.md §6-§7).
//
// One Simulator serves one thread at a time: every public call marks it busy, and a second call while
// it is busy throws SimulatorBusy (no interleaving). Many Simulators run in parallel, one thread each.
#pragma once

#include <atomic>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "flexarm/core/config.hpp"
#include "flexarm/core/errors.hpp"
#include "flexarm/integrators/integrator.hpp"
#include "flexarm/system.hpp"

namespace flexarm {

/// Recorded time series, one row per record, each field a preallocated row-major buffer
/// (rows x width): the fields time.record keeps, in the order of the plant's record schema
/// (PlantSchema::records, the one owner of it; Python reads it as RECORD_FIELDS).
struct Recording {
  struct Field {
    std::string name;
    int width = 0;
    bool scalar = false;
    std::vector<double> data;
  };
  long rows = 0;      ///< rows written
  long capacity = 0;  ///< rows allocated
  std::vector<Field> fields;
  /// The field called name, or nullptr (not a field, or not kept by time.record).
  const Field* field(const std::string& name) const {
    for (const Field& f : fields)
      if (f.name == name) return &f;
    return nullptr;
  }
};

/// Hooks called from the run loop between steps, at most every poll_seconds of wall time.
struct RunHooks {
  std::function<bool()> interrupted;        ///< return true to stop the run (throws Interrupted)
  std::function<void(double)> progress;     ///< fraction of the run done, in [0, 1]
  double poll_seconds = 0.05;
};

/// The explicit step test's cache (Simulator construction): (configurations found stable and reused,
/// configurations held). A configuration is every field but the time section's other than dt and the
/// integrator; only simulators of a built-in law use it.
std::pair<long, long> step_test_cache_info();

class Simulator {
 public:
  /// Builds the model, the controller and the integrator of cfg (validated; throws ConfigError). With
  /// the explicit integrator and check_stability, an unstable dt is refused (the stability limit in the
  /// message).
  explicit Simulator(const Config& cfg, bool check_stability = true,
                     NewtonSolver solver = NewtonSolver::Bordered);
  /// As above, driven by the given controller instead of the one cfg.controller.kind names.
  Simulator(const Config& cfg, std::unique_ptr<Controller> controller, bool check_stability = true,
            NewtonSolver solver = NewtonSolver::Bordered);

  const Config& config() const { return sys_.config(); }
  const Layout& layout() const { return sys_.layout(); }
  const Plant& plant() const { return sys_.plant(); }
  System& system() { return sys_; }
  const System& system() const { return sys_; }
  double time() const { return t0_ + steps_ * dt_; }
  long steps() const { return steps_; }

  /// The state vector (contiguous, never reallocated; writing to it changes the simulation).
  Eigen::VectorXd& state() { return y_; }
  /// Sets the time without changing the step count.
  void set_time(double t);

  /// Advances n steps; checks the state after each (throws NumericalInstability).
  void step(long n = 1, const RunHooks& hooks = RunHooks{});

  /// Inputs from outside, held (zero-order hold) until changed: Replace the law's inputs, or Add to
  /// them; External::None releases them. Throws std::invalid_argument for a non-finite value.
  void hold(External mode, const Inputs& u);

  /// Steps needed for `duration` seconds: ceil(duration/dt - 1e-9).
  long steps_for(double duration) const;
  /// Records made by the next n steps (a record whenever steps % stride == 0, and at the start when
  /// steps == 0).
  long records_for(long n) const;
  /// An empty recording with room for `rows` records.
  Recording make_recording(long rows) const;
  /// Runs `duration` seconds, appending records to out (allocated by make_recording). On failure or
  /// interruption, out keeps what was recorded so far.
  void run(double duration, Recording& out, const RunHooks& hooks = RunHooks{});
  /// Runs `duration` seconds, or without one the rest of time.duration, into a recording it allocates
  /// in out, all while the simulator is marked busy (so the default duration is read from the time at
  /// which the run starts). On failure or interruption, out keeps what was recorded so far.
  void run_into(std::optional<double> duration, Recording& out, const RunHooks& hooks = RunHooks{});
  /// Records the current state as one row of out.
  void record(Recording& out);

  /// F(t, y), the inputs, V and the dense Jacobian at a given state (for analysis; the simulator's
  /// own state and time are untouched).
  /// Without t, at the simulator's current time (read while it is marked busy).
  void rhs(std::optional<double> t, const double* y, double* ydot);
  Inputs inputs(std::optional<double> t, const double* y, Signals& s);
  double lyapunov(std::optional<double> t, const double* y);
  Eigen::MatrixXd jacobian(std::optional<double> t, const Eigen::VectorXd& y);
  /// The exact linear model of F at (t, y) with the inputs as they are now held (Simulator::hold):
  /// A = dF/dy, B = dF/du (the plant's inputs), Bd = dF/dd (each disturbance channel's value, a unit
  /// constant load since t = 0: its integral is t), C = d(measurements)/dy (the published ones).
  struct LinearParts {
    Eigen::MatrixXd A, B, Bd, C;
  };
  LinearParts linear_parts(std::optional<double> t, const Eigen::VectorXd& y);
  /// The plant's signals with the tracking errors at y (what a law reads), without calling the law.
  void measure(std::optional<double> t, const double* y, Signals& s);
  /// Overwrites the state (n entries) and, if given, the time, while marked busy.
  void set_state(const double* y, std::optional<double> t);

  /// Explicit scheme's stability limit at the configured initial state (s); computed once.
  double stability_limit();
  /// The limit by a given method (Dense or Structured: not cached; Auto: stability_limit()).
  double stability_limit(StabilityMethod method);
  /// The limit, smallest over every payload of plant.mt_schedule.
  double limit_over_payloads(StabilityMethod method);
  const NewtonStats& newton_stats() const { return integ_->stats(); }
  /// The error-controlled integrator (time.integrator = "adaptive", "radau" or "dop853"), else nullptr: its step history.
  const ErrorControlledIntegrator* adaptive() const { return adaptive_; }

  /// Marks the simulator busy for the lifetime of the guard; throws SimulatorBusy if it already is.
  class Guard {
   public:
    explicit Guard(const Simulator& s);
    ~Guard();
    Guard(const Guard&) = delete;
    Guard& operator=(const Guard&) = delete;

   private:
    const Simulator& s_;
  };
  bool busy() const { return busy_.load(); }

 private:
  void check_state() { check_state_at(time(), steps_); }
  void check_state_at(double t, long step);
  void setup(bool check_stability, NewtonSolver solver);
  /// A per-component tolerance from a table of state blocks (empty if the table is); throws ConfigError
  /// naming field and the plant's blocks for a name that is not one.
  std::vector<double> block_tolerances(const std::string& field, const std::map<std::string, double>& table,
                                       double rest) const;
  void record_row(Recording& out) { record_row(out, time(), y_.data()); }
  void record_row(Recording& out, double t, const double* y);
  void run_locked(long n, Recording& out, const RunHooks& hooks);
  void advance(long n, const RunHooks& hooks, Recording* rec);
  void advance_adaptive(long n, const RunHooks& hooks, Recording* rec);
  /// One fixed step from time(), split at the breaks inside it (breaks_).
  void step_through_breaks();
  /// Whether a disturbance jumps at t (within 1e-9 dt).
  bool at_jump(double t) const;
  [[noreturn]] void controller_failed(const ControllerOutputError& e);
  /// Rethrows a solver's failure (a step size that fell to its floor, a Newton iteration that does not
  /// converge), naming the active disturbances when there are any.
  [[noreturn]] void solver_failed(const NumericalInstability& e) const;

  System sys_;
  double dt_;
  long stride_;
  Eigen::VectorXd y_;
  std::unique_ptr<Integrator> integ_;
  ErrorControlledIntegrator* adaptive_ = nullptr;  // integ_, when it is error-controlled (adaptive, radau)
  std::vector<double> onsets_;              // disturbance onsets: the adaptive steps stop there
  std::vector<double> breaks_;              // onsets and payload changes: a fixed step splits there
  Eigen::VectorXd split_start_;             // the state at a split step's start (restored if a part fails)
  std::vector<double> jumps_;               // the disturbances' breaks alone: a step ending there ends at their left limit
  Eigen::VectorXd ybuf_;                    // a dense-output state (adaptive records)
  double t0_ = 0.0;
  long steps_ = 0;
  bool fresh_start_ = true;  // no step since construction or set_state: the next run records the state first
  /// the step count of the last new start (construction, set_state): records at origin + k stride, as the
  /// control instants (its one owner is the control stage's data)
  long origin() const { return sys_.data().control.origin; }
  bool record_due(long steps) const { return (steps - origin()) % stride_ == 0; }
  double limit_ = -1.0;
  bool builtin_law_ = false;  // the law is the configuration's (not given from outside)
  std::vector<double*> rows_;  // record_row: each field's row (null: not kept)
  std::vector<int> slot_;      // each record field's place in a Recording's fields (-1: time.record leaves it out)
  std::vector<std::pair<int, RecordSource>> shared_fields_;  // the kept record fields not of the plant
  double row_bytes_ = 0.0;                                   // bytes of one record row
  std::vector<double> change_times_;                         // the payload's changes (plant.change_times())
  mutable std::atomic<bool> busy_{false};
};

}  // namespace flexarm
