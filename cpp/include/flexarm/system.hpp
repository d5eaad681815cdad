// The closed loop as a first-order system y' = F(y): plant (Model) + controller, MODEL.md §3-§4.
#pragma once

#include <memory>
#include <vector>

#include <Eigen/Core>

#include "flexarm/controller.hpp"
#include "flexarm/model.hpp"

namespace flexarm {

/// Plant and controller joined into the right-hand side F. Holds scratch memory, so one System serves
/// one thread; rhs() allocates nothing.
class System {
 public:
  /// Validates cfg and builds the model and the controller it names.
  explicit System(const Config& cfg);
  /// Uses the given controller (its state_size() sets the controller segment of the state).
  System(const Config& cfg, std::unique_ptr<Controller> controller);

  const Model& model() const { return model_; }
  const Layout& layout() const { return model_.layout(); }
  const Controller& controller() const { return *ctrl_; }
  int size() const { return model_.layout().n; }

  /// The configured initial state: everything zero except the controller state (W = W0).
  Eigen::VectorXd initial_state() const;

  /// y' = F(t, y): rates, accelerations (7)-(16), I' (18)-(19), controller-state rates (41).
  void rhs(double t, const double* y, double* ydot);

  /// Measurements and inputs at state y (the inputs are algebraic functions of the state, or the
  /// held, saturated ones under sampled-data control).
  Inputs inputs(double t, const double* y, Signals& s);

  /// Lyapunov function V of MODEL §7 at y.
  double lyapunov(double t, const double* y);

  /// Sampled-data control: hold these inputs (zero-order hold) until release(); meanwhile the
  /// controller is not called by rhs() and its state does not move.
  void hold(const Inputs& in) { held_ = in; holding_ = true; ++generation_; }
  void release() { holding_ = false; ++generation_; }
  /// Changes whenever F changes other than through (t, y) (a new hold): invalidates cached F values.
  long generation() const { return generation_; }
  bool holding() const { return holding_; }

  /// Clip the inputs to the actuator limits control.tau_max, control.f_max.
  Inputs saturate(Inputs in) const;

  /// The controller (to sample it).
  Controller& controller_mut() { return *ctrl_; }

 private:
  std::unique_ptr<Controller> ctrl_;
  Model model_;
  std::vector<double> kappa_;  // N1 + N2 + 2 curvatures
  std::vector<double> dxc_;    // controller-state rates when only inputs are wanted
  Inputs held_;
  bool holding_ = false;
  long generation_ = 0;
};

}  // namespace flexarm
