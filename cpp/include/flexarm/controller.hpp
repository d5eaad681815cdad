// Controllers: they read the boundary measurements (Signals) and return the inputs (Inputs), and may
// carry a state of their own with its rates. The plant never knows which controller drives it.
//
//   "rbf"       boundary law (31)-(34) with a_hat from the RBF network (35)-(41)
//   "boundary"  the same law with the fixed estimate a_hat = rho2 L2 sin^2 + m2_hat + mt_hat sin^2 (Ref. [6])
//   "pd"        joint PD only: tau_i = -k e_i - k de_i, f = 0
//   "none"      all inputs zero
#pragma once

#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "flexarm/model.hpp"

namespace flexarm {

/// Gaussian radial-basis network, eq. (35)-(37): Phi_j(p) = exp(-|p - c_j|^2 / (2 sigma_j^2)), a_hat = W.Phi.
/// Any number of neurons K and any input dimension d.
class RbfNetwork {
 public:
  /// centers: K rows of d entries (row j = c_j); sigma: K widths.
  RbfNetwork(const std::vector<std::vector<double>>& centers, const std::vector<double>& sigma);
  int neurons() const { return static_cast<int>(centers_.rows()); }
  int inputs() const { return static_cast<int>(centers_.cols()); }
  /// Phi(p) into phi (K entries); p has d entries.
  void basis(const double* p, double* phi) const;

 private:
  Eigen::MatrixXd centers_;       // K x d
  Eigen::VectorXd inv_two_sigma2_;  // 1 / (2 sigma_j^2)
};

/// Controller interface. compute() must be a pure function of its arguments (it is called many times
/// per step by the implicit integrator and its finite-difference Jacobian).
class Controller {
 public:
  virtual ~Controller() = default;
  virtual std::string name() const = 0;
  /// Size of the controller's own state (0 for static laws).
  virtual int state_size() const { return 0; }
  /// Initial controller state (state_size() entries).
  virtual void initial_state(double* /*xc*/) const {}
  /// Inputs from the measurements m and controller state xc; writes the rates of xc into dxc.
  virtual Inputs compute(const Signals& m, const double* xc, double* dxc) const = 0;
};

/// The boundary control law (31)-(34) for a given estimate a_hat of a(t) (f2, then f1, then tau1, tau2).
Inputs boundary_law(const Config& cfg, const Signals& m, double a_hat);

/// The controller named by cfg.controller.kind.
std::unique_ptr<Controller> make_controller(const Config& cfg);

}  // namespace flexarm
