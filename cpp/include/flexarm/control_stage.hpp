// The control stage: everything between the plant's boundary signals and the inputs it receives.
//
//   reference    the target angles theta_d(t) (the [target] section): the tracking errors e, de the
//                law reads are formed here, not in the plant
//   law          a Controller (built-in from the registry, compiled, or Python); a law that does not
//                declare reads_oracle() gets NaN in the oracle channels a, a_dot
//   sampling     the [control] section: at each control period, measure (seeded noise, backward-
//                difference velocities), compute, saturate and hold (zero-order hold); the law's state
//                advances by forward Euler over the period. period = 0: continuous-time control.
//   external     inputs given from outside (Simulator::hold): Replace the law's output (the law is
//                not called and its state does not move), or Add to it (a residual).
//
// Every change of what the stage returns for a given (t, y) bumps generation(), which invalidates the
// cached F(y_n) of the implicit integrator.
#pragma once

#include <memory>
#include <random>
#include <vector>

#include "flexarm/controller.hpp"
#include "flexarm/model.hpp"

namespace flexarm {

/// How inputs given from outside combine with the law's.
enum class External {
  None,     ///< the law (or its held sample) alone
  Replace,  ///< the given inputs; the law is not called and its state is frozen
  Add,      ///< the law's inputs plus the given ones (a residual)
};

/// The desired joint angles and rates at time t: the set-point (30), or the quintic of target.profile.
class Reference {
 public:
  explicit Reference(const TargetParams& target);
  void at(double t, double th_d[2], double dth_d[2]) const;

 private:
  TargetParams g_;
  bool quintic_;
};

class ControlStage {
 public:
  ControlStage(const Config& cfg, std::unique_ptr<Controller> law);

  /// Fills the tracking errors e = theta - theta_d(t), de = dtheta - dtheta_d(t) of s.
  void track(double t, Signals& s) const;

  const Controller& law() const { return *law_; }
  int state_size() const { return nc_; }

  /// The inputs applied at time t with the plant's signals s (whose tracking errors it fills) and the
  /// law's state xc; writes the rates of the law's state into dxc (nc entries; zero while the law is
  /// held). Throws ControllerOutputError when the law returns a non-finite input, estimate or rate.
  Inputs inputs(double t, Signals& s, const double* xc, double* dxc) const;

  /// Sampled-data control at step count `steps` (time t): at a sample instant, and once per step
  /// count, measure s (the plant's signals at the current state), compute, saturate and hold; the
  /// law's state xc advances by forward Euler over the period. No-op for continuous control.
  void sample(double t, long steps, const Signals& s, double* xc);

  /// Inputs from outside (see External); bumps the generation.
  void set_external(External mode, const Inputs& u);
  External external_mode() const { return ext_mode_; }
  const Inputs& external() const { return ext_; }

  /// Check the law's outputs for finiteness (on by default; off while the integrator probes the
  /// sparsity of F at arbitrary states).
  void set_checks(bool on) { checks_ = on; }

  /// Backward differences restart at the next sample (the state was written from outside).
  void restart_differences();

  /// Changes whenever the inputs at a given (t, y) change other than through (t, y).
  long generation() const { return generation_; }
  bool sampled() const { return cstride_ > 0; }
  /// Is a sample due at step count `steps`? (At each control instant, once; or at once after a law
  /// that was replaced by inputs from outside is released.)
  bool due(long steps) const {
    return cstride_ > 0 && last_sample_ != steps && (force_ || steps % cstride_ == 0);
  }

 private:
  /// The previous sample's angles and tip positions, for backward differences.
  struct History {
    bool valid = false;
    double th[2] = {0, 0};
    double z1 = 0, w2 = 0;
  };
  /// The measured signals at time t (noise, velocities from differences over T); the new history goes
  /// into next, committed by the caller once the law has answered.
  Signals measure(double t, const Signals& s, double T, History& next);
  Inputs saturate(Inputs in) const;
  /// s with the oracle channels a, a_dot set to NaN: what a law that does not read them gets.
  static Signals withheld(Signals s);
  Inputs checked(const Inputs& in, const double* dxc) const;

  std::unique_ptr<Controller> law_;
  bool withhold_;  // the law does not read the oracle: it gets NaN in a, a_dot
  Reference ref_;
  ControlParams ctl_;
  double L1_, L2_;
  int nc_;
  long cstride_;
  // sampled-data control
  bool holding_ = false;
  Inputs held_;
  long last_sample_ = -1;
  std::mt19937_64 rng_;
  History hist_;
  long last_measure_ = -1;  // step of the last measurement (samples, and instants while replaced)
  Signals last_m_;          // what it measured
  bool force_ = false;      // sample at the next step (a replaced law was released)
  double since_last_measure(long steps) const;
  std::vector<double> dxc_;
  // inputs from outside
  External ext_mode_ = External::None;
  Inputs ext_;
  long generation_ = 0;
  bool checks_ = true;
};

}  // namespace flexarm
