// The two-link arm's built-in laws (docs/model.md §4): every one of them reads the arm's own signals.
//
//   "rbf"         boundary law (31)-(34) with a_hat from the RBF network (35)-(41)   (reads a(t))
//   "boundary"    the same law with the fixed estimate a_hat = rho2 L2 sin^2 + m2_hat + mt_hat sin^2 (Ref. [6])
//   "adaptive"    the same law with m2_hat, mt_hat adapted by the Lyapunov gradient (oracle-free)
//   "identifier"  the same law with m2_hat, mt_hat from least squares on the tip-1 balance (oracle-free)
//   "pd"          joint PD only: tau_i = -k e_i - k de_i, f = 0
#pragma once

#include <vector>

#include "flexarm/control/controller.hpp"
#include "flexarm/plants/two_link/plant.hpp"

namespace flexarm {
namespace two_link {

/// The boundary control law (31)-(34) for a given estimate a_hat of a(t) (f2, then f1, then tau1, tau2),
/// its constant coefficients formed once.
class BoundaryLaw {
 public:
  explicit BoundaryLaw(const Config& cfg);
  Inputs operator()(const Signals& m, double a_hat) const;
  /// Its tangent at (m, a_hat) in the direction (dm, da_hat).
  Inputs tangent(const Signals& m, double a_hat, const Signals& dm, double da_hat) const;

 private:
  double EI1_, EI2_, neg_k1_, k2_, neg_k3_, k4_, neg_k5_, neg_k6_;
  double EI1_L1_, EI2_L2_;          // EI1 / L1, EI2 / L2
  double Jm2EI1_J_, Jt1EI2_J_, Jt1L1_J_;  // with J = Jt1 + Jm2
};

/// The arm's laws, in the order they are documented (registry entries for the plant "two_link").
std::vector<LawInfo> laws();

}  // namespace two_link
}  // namespace flexarm
