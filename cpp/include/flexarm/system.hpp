// The closed loop as a first-order system y' = F(y): a plant (core/plant.hpp, built by the registry) and
// the control stage, docs/model.md §3-§4. Names no plant.
#pragma once

#include <cstdint>
#include <cstring>
#include <memory>
#include <vector>

#include <Eigen/Core>

#include "flexarm/control/control_stage.hpp"
#include "flexarm/control/controller.hpp"
#include "flexarm/core/disturbance.hpp"
#include "flexarm/core/plant.hpp"

namespace flexarm {

/// The blow-up test in one vectorisable pass: OR over_blow_up_limit(y_i) together, then test with
/// blown_up(). For doubles >= 0 the order of the bit patterns is that of the values, with inf and NaN
/// above every finite one, so |x| <= limit iff (limit's bits - |x|'s bits) is not negative (both are
/// below 2^63): the sign bit of the OR says whether any entry is NaN, infinite or beyond the limit.
inline uint64_t over_blow_up_limit(double x) {
  static_assert(sizeof(double) == sizeof(uint64_t), "IEEE doubles");
  uint64_t bits, limit_bits;
  const double limit = kBlowUpLimit;
  std::memcpy(&bits, &x, sizeof bits);
  std::memcpy(&limit_bits, &limit, sizeof limit_bits);
  return limit_bits - (bits & 0x7FFFFFFFFFFFFFFFULL);
}
inline bool blown_up(uint64_t ored) { return (ored >> 63) != 0; }

/// The point at which System::tangent() differentiates F (System::tangent_at): the state, its signals
/// (tracked), the inputs and loads there, and the scratch memory of the tangents.
struct TangentPoint {
  std::vector<double> y, zero, scratch, dscratch, rates, work;
  Signals s;
  Inputs in;
  Loads loads;
  bool loaded = false;  ///< any disturbance configured (loads holds them)
};

/// What changes along a run besides the state, in the spirit of Pinocchio's Data: the payload in
/// effect, whether a step holds it, its generation, the control stage's data (measurements, the held
/// sample, inputs from outside) and all scratch memory of the right-hand side. The Plant and the
/// ControlStage beside it do not change.
struct Data {
  double payload = 0.0;         ///< the payload in effect (plant.mt, then plant.mt_schedule's)
  bool in_step = false;         ///< a PayloadScope holds the payload for a step
  bool jump_sides = false;      ///< a JumpScope: a fixed step from step_start to step_end is under way
  double step_start = 0.0, step_end = 0.0;
  long payload_generation = 0;  ///< bumped at every payload change (cached F values are stale)
  std::vector<double> scratch;  ///< the plant's scratch memory (Plant::scratch_size())
  std::vector<double> dxc;      ///< controller-state rates when only the inputs are wanted
  ControlData control;          ///< the control stage's measurements, held sample and outside inputs
  Signals signals;              ///< what the last evaluation of F read (rhs(): its signals, with tracking errors)
  Inputs inputs;                ///< and the inputs it applied (the law's, held or from outside; no disturbance)
  TangentPoint tangent;         ///< where tangent() differentiates F
};

/// Plant and control stage joined into the right-hand side F. Holds its Data (scratch memory), so one
/// System serves one thread; rhs() allocates nothing.
class System {
 public:
  /// Validates cfg and builds the plant and the controller it names (plants/registry.hpp).
  explicit System(const Config& cfg);
  /// Uses the given controller (its state_size() sets the controller segment of the state).
  System(const Config& cfg, std::unique_ptr<Controller> controller);

  const Config& config() const { return cfg_; }
  const Plant& plant() const { return *plant_; }
  const Layout& layout() const { return plant_->layout(); }
  const Controller& controller() const { return stage_.law(); }
  const ControlStage& stage() const { return stage_; }
  int size() const { return plant_->layout().n; }

  /// The configured initial state: everything zero except the controller state (W = W0).
  Eigen::VectorXd initial_state() const;

  /// y' = F(t, y): rates, the plant's accelerations and first-order rates, the law's state rates. The
  /// signals and inputs it used stay in data().signals and data().inputs.
  void rhs(double t, const double* y, double* ydot);

  /// The point at which tangent() differentiates F: (t, y), with the payload, the control stage's data
  /// (held or outside inputs) and the disturbances as they are at t now.
  void tangent_at(double t, const double* y);
  /// The tangent of F at the point of tangent_at(), exactly (the plant's analytic tangents; the law's
  /// own, or central differences of a law without one): dydot = (dF/dy) dy + (dF/du) du + (dF/dd) dd.
  /// dy: a direction of the state (nullptr: 0); du: of the inputs, added to what the control stage
  /// applies (nullptr: none; an input an actuator limit clips does not move); dloads: of the
  /// disturbances (nullptr: none). ds (optional) receives the signals' tangent, tracking errors
  /// included: the measurements' part of a linear model. Allocates nothing (a Python law, which has no
  /// tangent of its own, is called from here for its central differences).
  void tangent(const double* dy, double* dydot, const Inputs* du = nullptr, const Loads* dloads = nullptr,
               Signals* ds = nullptr);

  /// The plant's signals at (t, y) (the payload in effect at t), without calling the law.
  void signals(double t, const double* y, Signals& s);

  /// Measurements and applied inputs at state y.
  Inputs inputs(double t, const double* y, Signals& s);

  /// The plant's Lyapunov function V at y (docs/model.md §7).
  double lyapunov(double t, const double* y);
  /// The power the structural damping takes out of V at (t, y) (W; Plant::dissipation).
  double dissipation(double t, const double* y);
  /// The power the disturbances put into V at (t, y) (W; Plant::disturbance_power); 0 without any.
  double disturbance_power(double t, const double* y);
  /// The same three from the signals s that inputs() (or signals() and the stage's track()) gave at
  /// (t, y), just before (the Data's scratch memory is still theirs): one evaluation of the
  /// signals for a whole record.
  double lyapunov(const double* y, const Signals& s);
  double dissipation(const double* y, const Signals& s) const;
  double disturbance_power(double t, const double* y, const Signals& s) const;
  /// The times after 0 at which a disturbance is not smooth (its onsets, a series' ends), sorted.
  std::vector<double> disturbance_breaks() const;

  /// Sampled-data control at the current state (ControlStage::sample).
  void sample(double t, long steps, double* y);

  /// Inputs from outside (Simulator::hold); bumps the generation.
  void set_external(External mode, const Inputs& u) { stage_.set_external(data_.control, mode, u); }
  /// Check the law's outputs for finiteness (on by default; off while an integrator probes the
  /// sparsity of F at arbitrary states).
  void set_checks(bool on) { data_.control.checks = on; }
  /// The state was written from outside at step count `steps`: a new start for the control stage
  /// (ControlStage::restart); the records count from it too (control().origin).
  void restart_control(long steps) { ControlStage::restart(data_.control, steps); }

  /// Changes whenever F changes other than through (t, y): invalidates cached F values.
  long generation() const { return data_.control.generation + data_.payload_generation; }
  /// What changes along a run besides the state (the payload in effect, the control stage's data,
  /// scratch memory).
  const Data& data() const { return data_; }

  /// Every payload the run will carry: the initial one, then those of its schedule.
  std::vector<double> payloads() const { return plant_->payloads(); }

  /// While it lives, F uses one payload: that of the step from t to t + dt (plant.mt_schedule puts its
  /// changes on step boundaries), or a given one (analyses at fixed mass). Outside such a scope F at t
  /// uses the payload at t.
  class PayloadScope {
   public:
    PayloadScope(System& sys, double t, double dt);  ///< the step's payload
    PayloadScope(System& sys, double mt);            ///< this payload
    ~PayloadScope() { sys_.data_.in_step = false; }
    PayloadScope(const PayloadScope&) = delete;
    PayloadScope& operator=(const PayloadScope&) = delete;

   private:
    System& sys_;
  };

  /// While it lives, a fixed step from t0 to t1 is under way: a disturbance that jumps at t1 acts there
  /// with its left limit (the course before the jump) and one that jumps at t0 with its right limit
  /// (within 1e-9 time.dt of the jump: a grid time that rounding puts a few ulps beside it is at it), so
  /// that the trapezoidal step which ends at a jump integrates the course on each side of it exactly.
  class JumpScope {
   public:
    JumpScope(System& sys, double t0, double t1);
    ~JumpScope() { sys_.data_.jump_sides = false; }
    JumpScope(const JumpScope&) = delete;
    JumpScope& operator=(const JumpScope&) = delete;

   private:
    System& sys_;
  };

 private:
  Config cfg_;
  std::unique_ptr<Plant> plant_;
  ControlStage stage_;
  Data data_;
  bool disturbed_ = false;  // any [disturbance] channel active
  bool damped_ = false;     // any structural damping
  std::vector<DisturbanceCourse> courses_;  // the plant's channels, in its order
  std::vector<char> integral_;              // whether the plant reads each channel's integral
  std::vector<std::vector<double>> jumps_;  // each course's breaks (where a JumpScope picks a side)
  double margin_ = 0.0;                     // 1e-9 time.dt: a time this close to a jump is at it
  void payload_for(double t);  // outside a step: the payload at t
  Loads loads_at(double t) const;  // the disturbances acting at t
  void use_payload(double mt);
};

}  // namespace flexarm
