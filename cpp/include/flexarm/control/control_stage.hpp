// The control stage: everything between the plant's boundary signals and the inputs it receives.
//
//   reference    the target angles theta_d(t) of the plant's joints (the [target] section): the
//                tracking errors e, de the law reads are formed here, not in the plant
//   law          a Controller (built-in from the registry, compiled, or Python); a law that does not
//                declare reads_oracle() gets NaN in the plant's oracle signals (the arm's a, a_dot)
//   sampling     the [control] section: at each control period, measure (seeded noise by the plant's
//                noise groups, backward-difference velocities of the plant's positions), compute,
//                saturate (by each input's limit) and hold (zero-order hold); the law's state
//                advances by forward Euler over the period. period = 0: continuous-time control.
//   external     inputs given from outside (Simulator::hold): Replace the law's output (the law is
//                not called and its state does not move), or Add to it (a residual).
//
// The stage does not change along a run: what does (the measurements, the held sample, the inputs
// from outside) is its ControlData, a part of the System's Data. Every change of what the stage
// returns for a given (t, y) bumps ControlData::generation, which invalidates the cached F(y_n) of the
// implicit integrators.
#pragma once

#include <cmath>
#include <memory>
#include <random>
#include <vector>

#include "flexarm/control/controller.hpp"
#include "flexarm/core/plant.hpp"

namespace flexarm {

/// How inputs given from outside combine with the law's.
enum class External {
  None,     ///< the law (or its held sample) alone
  Replace,  ///< the given inputs; the law is not called and its state is frozen
  Add,      ///< the law's inputs plus the given ones (a residual)
};

constexpr int kMaxJoints = 4;  ///< room for the joints a plant's reference tracks

/// The desired joint angles and rates at time t: the set-point (30), or the quintic of target.profile,
/// for each of the plant's joints (its targets()).
class Reference {
 public:
  Reference(const TargetProfile& target, const std::vector<double>& targets);
  void at(double t, double* th_d, double* dth_d) const;
  int joints() const { return n_; }
  /// The set-point (30): constant targets at zero rate, the same at every t.
  bool constant() const { return !quintic_; }
  double target(int i) const { return targets_[i]; }

 private:
  double targets_[kMaxJoints] = {};
  int n_;
  double ramp_time_;
  bool quintic_;
};

/// The previous sample's positions (the plant's difference_positions()), for backward differences.
struct SampleHistory {
  bool valid = false;
  double z[kMaxDifferences] = {};
};

/// What the control stage changes along a run (a part of Data): the measurements, the held sample,
/// the inputs from outside and the generation. The ControlStage itself does not change.
struct ControlData {
  // sampled-data control
  bool holding = false;      ///< a sample is held (from the first sample on)
  Inputs held;               ///< the held sample, saturated
  long last_sample = -1;     ///< step count of the last sample
  long last_measure = -1;    ///< step count of the last measurement (samples, and instants while replaced)
  Signals measured;          ///< what the last measurement read
  SampleHistory history;     ///< for backward differences
  bool force = false;        ///< sample at the next step (a replaced law was released)
  long origin = 0;           ///< the step count the control instants count from (the last new start)
  std::mt19937_64 rng;       ///< measurement noise, seeded by control.seed
  std::vector<double> dxc;   ///< the law's state rates at the last sample
  // inputs from outside
  External external = External::None;
  Inputs ext;
  long generation = 0;  ///< changes whenever the inputs at a given (t, y) change other than through (t, y)
  bool checks = true;   ///< check the law's outputs for finiteness (off while the sparsity is probed)
};

class ControlStage {
 public:
  /// The stage of cfg's [target] and [control] sections for the plant (which must outlive it) and the law.
  ControlStage(const Config& cfg, const Plant& plant, std::unique_ptr<Controller> law);

  /// The stage's data at the start of a run: nothing held, nothing from outside, noise seeded.
  ControlData make_data() const;

  /// Fills the tracking errors e = theta - theta_d(t), de = dtheta - dtheta_d(t) of the plant's joints in s.
  void track(double t, Signals& s) const;

  const Controller& law() const { return *law_; }
  int state_size() const { return nc_; }

  /// The inputs applied at time t with the plant's signals s (whose tracking errors it fills) and the
  /// law's state xc; writes the rates of the law's state into dxc (nc entries; zero while the law is
  /// held). Throws ControllerOutputError when the law returns a non-finite input, estimate or rate.
  Inputs inputs(const ControlData& d, double t, Signals& s, const double* xc, double* dxc) const;

  /// The tangent of inputs() in the direction (ds, dx_dir) of the plant's signals and the law's state, at
  /// the signals s (tracked, as inputs() left them), the law's state xc and the inputs `in` that
  /// inputs() returned there: fills ds's tracking errors (the reference does not depend on the state),
  /// writes the inputs' derivatives into din and those of the law's state rates into d_rates. A held or
  /// replaced law contributes nothing; a law without a tangent() of its own is differentiated by
  /// Richardson-extrapolated central differences (work: 5 state_size() doubles).
  void tangent(const ControlData& d, const Signals& s, const Inputs& in, Signals& ds, const double* xc,
               const double* dx_dir, Inputs& din, double* d_rates, double* work) const;

  /// Whether an actuator limit clips input i of the inputs `in` that inputs() applied (the limits act on
  /// what is held or given from outside under sampled control).
  bool clipped(const ControlData& d, const Inputs& in, int i) const {
    return sampled() && (d.holding || d.external != External::None) && std::abs(in[i]) >= limit_[i];
  }

  /// Sampled-data control at step count `steps` (time t): at a sample instant, and once per step
  /// count, measure s (the plant's signals at the current state), compute, saturate and hold; the
  /// law's state xc advances by forward Euler over the period. No-op for continuous control.
  void sample(ControlData& d, double t, long steps, const Signals& s, double* xc) const;

  /// Inputs from outside (see External); bumps the generation.
  void set_external(ControlData& d, External mode, const Inputs& u) const;

  /// The state was written from outside at step count `steps`: a new start. The control instants count
  /// from it (a sampled law samples the new state at once, then every period, as a new simulator would),
  /// nothing measured before is reused, and backward differences restart.
  static void restart(ControlData& d, long steps) {
    d.history = SampleHistory{};
    d.last_sample = d.last_measure = -1;
    d.origin = steps;
  }
  /// The step count of the first control instant after step count `steps` (>= d.origin, a past count).
  long next_instant(const ControlData& d, long steps) const { return steps + cstride_ - (steps - d.origin) % cstride_; }

  bool sampled() const { return cstride_ > 0; }
  /// Is a sample due at step count `steps`? (At each control instant, once; or at once after a law
  /// that was replaced by inputs from outside is released.)
  bool due(const ControlData& d, long steps) const {
    return cstride_ > 0 && d.last_sample != steps && (d.force || (steps - d.origin) % cstride_ == 0);
  }

 private:
  /// The measured signals at time t (noise from d's generator, velocities from differences over T);
  /// the new history goes into next, committed by the caller once the law has answered.
  Signals measure(ControlData& d, double t, const Signals& s, double T, SampleHistory& next) const;
  Inputs saturate(Inputs in) const;
  /// The law's tangent by Richardson-extrapolated central differences of compute() along (dm, dx_dir).
  void numeric_tangent(const Signals& m, const double* xc, const Signals& dm, const double* dx_dir, Inputs& du,
                       double* d_rates, double* work) const;
  /// s with the plant's oracle signals (the two-link arm's a, a_dot) set to NaN: what a law that does
  /// not read them gets.
  Signals withheld(Signals s) const;
  /// in, if every output is finite; else a ControllerOutputError naming the output (and the first
  /// signal of s beyond the blow-up limit, when the simulation had diverged before the law).
  Inputs checked(const Inputs& in, const double* dxc, const Signals& s) const;
  /// The time since the last measurement: the period between regular instants.
  double since_last_measure(const ControlData& d, long steps) const;

  const Plant& plant_;
  std::unique_ptr<Controller> law_;
  bool withhold_;  // the law does not read the oracle: it gets NaN in the oracle signals
  Reference ref_;
  ControlParams ctl_;
  int nc_;
  long cstride_;
  // the plant's named data, copied once (no lookups while running)
  Joint joints_[kMaxJoints];
  int nj_;
  std::vector<int> oracle_;                        // the oracle signals
  int ni_;                                         // inputs
  double limit_[kMaxInputs];                       // each input's actuator limit
  std::vector<std::string> input_names_, signal_names_;
  std::string estimate_name_;
  std::vector<Measured> positions_, rates_;        // sampled measurements, in the order of the noise
};

}  // namespace flexarm
