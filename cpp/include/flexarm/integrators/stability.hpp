// Linear stability of the explicit scheme (docs/model.md §6): the largest stable dt.
#pragma once

#include <Eigen/Core>

#include "flexarm/system.hpp"

namespace flexarm {

/// Linear stability of the explicit scheme at a state y: the one-step amplification matrix M(dt) of the
/// linearisation J = dF/dy at (0, y). A step dt is stable when rho(M(dt)) <= (1 + 1e-4) exp(g dt),
/// g = max(0, max Re eig J) (the linearisation's own growth; 0 for the controlled cases).
///
/// Up to kDenseStabilityStates states the whole J is analysed (dense eigensolves, O(n^3)). Beyond,
/// the structure is used (docs/model.md §6): the interior of each link is the beam stencil, whose
/// highest frequency is omega = 4/h^2 sqrt(EI/rho), so its modes are stable for dt <= h^2/2 sqrt(rho/EI)
/// (undamped: exactly 2/omega, from below as the grid is refined; with damping c = kv omega^2 + cv/rho,
/// the root of dt^2 omega^2 + 2 dt c = 4); the modes that the boundaries,
/// the joints, the tips and the law add live near the link ends, and are found in the dense problem
/// of a border block (kBorderNodes nodes at each end of each link, the joints, the tips and every
/// first-order state, with the rest of the arm held still). The limit is the smaller of the two.
/// How ExplicitStability analyses the scheme: by the state size (Auto), or forced.
enum class StabilityMethod { Auto, Dense, Structured };

class ExplicitStability {
 public:
  /// One finite-difference Jacobian (or its border block).
  ExplicitStability(System& sys, const Eigen::VectorXd& y, StabilityMethod method = StabilityMethod::Auto);
  double radius(double dt) const;                            ///< rho(M(dt)) of J or of the border block
  /// Is dt stable? One eigensolve when rho(M(dt)) <= 1 + 1e-4, else one more for g.
  bool stable(double dt);
  /// The largest stable dt: bracketing by doubling or halving from 2 / max|eig J|, then bisection to
  /// relative width 1e-6 (about 20 eigensolves); 0 below 1e-12 s, infinity if stable beyond 1e6 s.
  double limit();
  /// Whether the border block and the stencil bound are used (more than kDenseStabilityStates states).
  bool structured() const { return interior_ > 0; }
  /// The stencil bound (structured analysis only; else 0): min_i h_i^2/2 sqrt(rho_i/EI_i) undamped.
  double interior_limit() const { return interior_; }

 private:
  void spectrum();  // growth_ and fastest_ from eig J, once
  int np_;
  Eigen::MatrixXd J_;
  double growth_ = -1.0, fastest_ = 0.0;
  double interior_ = 0.0;
};

/// Largest state for which the explicit stability analysis is dense (above: border block + stencil).
constexpr int kDenseStabilityStates = 400;
/// Nodes kept at each end of each link in the border block of the structured analysis.
constexpr int kBorderNodes = 24;

/// ExplicitStability(sys, y, method).limit().
double explicit_stability_limit(System& sys, const Eigen::VectorXd& y,
                                StabilityMethod method = StabilityMethod::Auto);


}  // namespace flexarm
