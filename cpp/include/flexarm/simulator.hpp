// Simulator: owns the state, the system and the integrator; steps, runs and records (MODEL.md §6-§7).
#pragma once

#include <functional>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "flexarm/config.hpp"
#include "flexarm/integrator.hpp"
#include "flexarm/system.hpp"

namespace flexarm {

/// Recorded time series, one row per record, each field a preallocated row-major buffer
/// (rows x width). Field widths: t 1, theta 2, dtheta 2, u1 N1+1, u2 N2+1, tip 2, tip_velocity 2,
/// tau 2, f 2, a 1, a_hat 1, W K, b 2, V 1.
struct Recording {
  struct Field {
    std::string name;
    int width = 0;
    std::vector<double> data;
  };
  long rows = 0;      ///< rows written
  long capacity = 0;  ///< rows allocated
  std::vector<Field> fields;
};

/// Hooks called from the run loop between steps, at most every poll_seconds of wall time.
struct RunHooks {
  std::function<bool()> interrupted;        ///< return true to stop the run (throws Interrupted)
  std::function<void(double)> progress;     ///< fraction of the run done, in [0, 1]
  double poll_seconds = 0.05;
};

/// Limit on |y_i| beyond which a state counts as exploding.
constexpr double kBlowUpLimit = 1e6;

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

  const Config& config() const { return sys_.model().config(); }
  const Layout& layout() const { return sys_.layout(); }
  System& system() { return sys_; }
  const System& system() const { return sys_; }
  double time() const { return t0_ + steps_ * dt_; }
  long steps() const { return steps_; }

  /// The state vector (contiguous, never reallocated; writing to it changes the simulation).
  Eigen::VectorXd& state() { return y_; }
  /// Sets the time without changing the step count.
  void set_time(double t) { t0_ = t - steps_ * dt_; }

  /// Advances n steps; checks the state after each (throws NumericalInstability).
  void step(long n = 1, const RunHooks& hooks = RunHooks{});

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
  /// Records the current state as one row of out.
  void record(Recording& out);

  /// Explicit scheme's stability limit at the configured initial state (s); computed once.
  double stability_limit();
  const NewtonStats& newton_stats() const { return integ_->stats(); }

 private:
  void check_state();
  void setup(bool check_stability, NewtonSolver solver);
  /// Sampled-data control: at a sample instant, measure (noise, velocity estimates), compute the
  /// inputs, saturate and hold them, and advance the controller state by forward Euler over the period.
  void sample();
  Signals measure(const Signals& s);
  void advance(long n, const RunHooks& hooks, Recording* rec);

  System sys_;
  double dt_;
  long stride_;
  Eigen::VectorXd y_;
  std::unique_ptr<Integrator> integ_;
  double t0_ = 0.0;
  long steps_ = 0;
  double limit_ = -1.0;
  long cstride_ = 0;        // steps per control period (0: continuous control)
  long last_sample_ = -1;   // step of the last sample
  std::mt19937_64 rng_;
  bool have_prev_ = false;  // previous sample, for backward differences
  double prev_th_[2] = {0, 0}, prev_z1_ = 0, prev_w2_ = 0;
  std::vector<double> dxc_;
};

}  // namespace flexarm
