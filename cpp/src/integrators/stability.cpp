#include "flexarm/integrators/stability.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include <Eigen/Eigenvalues>

#include "flexarm/integrators/jacobian.hpp"

namespace flexarm {

namespace {
// Tolerance on the spectral radius: well above the eigenvalue round-off of the many undamped modes on
// the unit circle (M is far from normal on fine grids), and harmless for the limit itself, since past
// it the radius grows like 1 + 2 sqrt(relative excess of dt).
constexpr double kStabilityTol = 1e-4;
}  // namespace

namespace {
/// The state indices of the border block: [kept positions | their rates | every first-order state].
std::vector<int> border_indices(const Plant& plant, int& np_kept) {
  const Layout& L = plant.layout();
  const std::vector<int> q = plant.border_positions(kBorderNodes);
  np_kept = static_cast<int>(q.size());
  std::vector<int> idx = q;
  for (int i : q) idx.push_back(L.rate + i);
  for (int i = L.integ; i < L.n; ++i) idx.push_back(i);
  return idx;
}

/// Rows and columns `idx` of dF/dy at (0, y) (forward differences, one right-hand side per column).
Eigen::MatrixXd fd_jacobian_block(System& sys, const Eigen::VectorXd& y, const std::vector<int>& idx) {
  const int n = sys.size(), k = static_cast<int>(idx.size());
  Eigen::MatrixXd J(k, k);
  Eigen::VectorXd f0(n), f1(n), yp = y;
  sys.rhs(0.0, y.data(), f0.data());
  for (int c = 0; c < k; ++c) {
    const int i = idx[c];
    const double d = fd_step(y[i]);
    yp[i] = y[i] + d;
    sys.rhs(0.0, yp.data(), f1.data());
    for (int r = 0; r < k; ++r) J(r, c) = (f1[idx[r]] - f0[idx[r]]) / d;
    yp[i] = y[i];
  }
  return J;
}
}  // namespace

ExplicitStability::ExplicitStability(System& sys, const Eigen::VectorXd& y, StabilityMethod method)
    : np_(sys.layout().npos) {
  const Layout& L = sys.layout();
  const bool dense = method == StabilityMethod::Dense ||
                     (method == StabilityMethod::Auto && L.n <= kDenseStabilityStates);
  if (dense) {
    J_ = fd_jacobian(sys, 0.0, y);
    return;
  }
  interior_ = sys.plant().stencil_limit();
  const std::vector<int> idx = border_indices(sys.plant(), np_);
  J_ = fd_jacobian_block(sys, y, idx);
}

double ExplicitStability::radius(double dt) const {
  const int n = static_cast<int>(J_.rows()), np = np_;
  // rows: [q | v | z]; the rate rows np..2np hold the accelerations, the rows 2np..n the first-order states
  Eigen::MatrixXd M = Eigen::MatrixXd::Identity(n, n);
  M.middleRows(np, np) += dt * J_.middleRows(np, np);  // v+ = v + dt (a_q q + a_v v + a_z z)
  M.topRows(np) += dt * M.middleRows(np, np);           // q+ = q + dt v+
  if (n > 2 * np) M.bottomRows(n - 2 * np) += dt * J_.bottomRows(n - 2 * np);  // z+ = z + dt c
  Eigen::EigenSolver<Eigen::MatrixXd> es(M, false);
  return es.eigenvalues().cwiseAbs().maxCoeff();
}

void ExplicitStability::spectrum() {
  if (growth_ >= 0) return;
  Eigen::EigenSolver<Eigen::MatrixXd> ej(J_, false);
  growth_ = std::max(0.0, ej.eigenvalues().real().maxCoeff());
  fastest_ = ej.eigenvalues().cwiseAbs().maxCoeff();
}

bool ExplicitStability::stable(double dt) {
  if (interior_ > 0 && dt > interior_) return false;  // the stencil's highest mode (undamped)
  const double r = std::log(radius(dt));
  if (r <= std::log1p(kStabilityTol)) return true;  // enough whatever the growth g >= 0: one eigensolve
  spectrum();
  return r <= std::log1p(kStabilityTol) + growth_ * dt;
}

double ExplicitStability::limit() {
  spectrum();
  // bracket around 2 / max|eig(J)| (the limit of an undamped oscillator), then bisect
  double guess = fastest_ > 0 ? 2.0 / fastest_ : 1.0;
  if (interior_ > 0) {
    if (stable(interior_)) return interior_;  // the border is stable up to the stencil's limit
    guess = std::min(guess, interior_);
  }
  double lo, hi;
  if (stable(guess)) {
    lo = guess;
    hi = 2.0 * guess;
    while (stable(hi)) {
      lo = hi;
      hi *= 2.0;
      if (hi > 1e6) return std::numeric_limits<double>::infinity();
    }
  } else {
    hi = guess;
    lo = 0.5 * guess;
    while (!stable(lo)) {
      hi = lo;
      lo *= 0.5;
      if (lo < 1e-12) return 0.0;
    }
  }
  while (hi - lo > 1e-6 * lo) {
    const double mid = 0.5 * (lo + hi);
    (stable(mid) ? lo : hi) = mid;
  }
  return lo;
}

double explicit_stability_limit(System& sys, const Eigen::VectorXd& y, StabilityMethod method) {
  return ExplicitStability(sys, y, method).limit();
}

}  // namespace flexarm
