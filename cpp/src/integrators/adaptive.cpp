// TR-BDF2 with error control (docs/model.md §6).
//
// As an ESDIRK (Hosea & Shampine 1996), with d = 1 - sqrt(2)/2 and w = sqrt(2)/4:
//     c = (0, 2d, 1),   A = [[0, 0, 0], [d, d, 0], [w, w, d]],   b = (w, w, d) (stiffly accurate),
//     bhat = ((1 - w)/3, (3w + 1)/3, d/3) (third order): error estimate h sum (b_i - bhat_i) k_i.
#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "flexarm/core/errors.hpp"
#include "flexarm/integrators/integrator.hpp"

namespace flexarm {

namespace {
constexpr double kD = AdaptiveIntegrator::kDiag;
constexpr double kC2 = 2.0 * kD;            // the trapezoidal stage ends at t + c2 h
constexpr double kW = 0.35355339059327376;  // sqrt(2)/4
constexpr double kE1 = kW - (1.0 - kW) / 3.0;        // b - bhat
constexpr double kE2 = kW - (3.0 * kW + 1.0) / 3.0;
constexpr double kE3 = kD - kD / 3.0;
constexpr int kMaxNewton = 10;
constexpr double kSafety = 0.9, kMinFactor = 0.2, kMaxFactor = 5.0;
constexpr double kOrder = 3.0;  // the estimate is O(h^3)
// a proposed step within [0.8, 1.2] h keeps h: the iteration matrix need not be factorised again
// (a factorisation costs about as much as three steps at dx = 0.06)
constexpr double kKeepLow = 0.8, kKeepHigh = 1.2;
constexpr double kEps = std::numeric_limits<double>::epsilon();
}  // namespace

AdaptiveIntegrator::AdaptiveIntegrator(System& sys, const AdaptiveSettings& settings, NewtonSolver solver)
    : ErrorControlledIntegrator(settings), matrix_(sys, solver) {
  kappa_ = std::max(10.0 * kEps / set_.rtol, std::min(0.03, std::sqrt(set_.rtol)));
  tolerances(sys.size());
  for (auto* v : {&k1_, &k2_, &k3_, &base_, &z_, &fz_, &g_, &delta_, &est_, &filt_, &w_, &ynew_, &y0_, &f0_, &y1_, &f1_})
    v->setZero(sys.size());
}

double AdaptiveIntegrator::wrms(const Eigen::VectorXd& v) const {
  double s = 0.0;
  const Eigen::Index n = v.size();
  for (Eigen::Index i = 0; i < n; ++i) {
    const double x = v[i] * w_[i];
    s += x * x;
  }
  return std::sqrt(s / static_cast<double>(n));  // NaN or inf if any entry is
}

void AdaptiveIntegrator::refresh_jacobian(System& sys, double t, const Eigen::VectorXd& y) {
  // F(t, y) afresh: k1_ may be the last stage's slope, which differs from F by the Newton error / (d h)
  sys.rhs(t, y.data(), fz_.data());
  matrix_.update_jacobian(sys, t, y, fz_);
  ++stats_.jacobian_updates;
  fresh_j_ = true;
  stale_j_ = false;
  eta_ = 1.0;  // the contraction of a new matrix is not known yet
}

bool AdaptiveIntegrator::ensure_factored(double h) {
  const double c = kD * h;
  if (matrix_.factored() && matrix_.c() == c) return true;
  ++stats_.factorizations;
  eta_ = 1.0;  // the contraction of a new matrix is not known yet
  return matrix_.factorize(c);
}

bool AdaptiveIntegrator::stage(System& sys, double t, double h, const Eigen::VectorXd& base, Eigen::VectorXd& z) {
  // Simplified Newton on G(z) = z - base - d h F(t, z) = 0 with A = I - d h J; converged when the
  // estimated remaining error eta |dz| is below kappa in the error norm (eta = theta / (1 - theta)).
  double eta = std::pow(std::max(eta_, kEps), 0.8), prev = 0.0;
  const double dh = kD * h;
  for (int k = 1; k <= kMaxNewton; ++k) {
    sys.rhs(t, z.data(), fz_.data());
    g_ = z - base - dh * fz_;
    matrix_.solve(g_, delta_);
    z -= delta_;
    ++stats_.iterations;
    const double dn = wrms(delta_) / kappa_;
    if (!std::isfinite(dn)) return false;
    if (k >= 2) {
      const double theta = dn / prev;
      if (theta >= 0.9) return false;
      if (theta > 0.5) stale_j_ = true;  // J no longer describes F well: a fresh one at the next step
      eta = theta / (1.0 - theta);
    }
    if (eta * dn <= 1.0) {
      eta_ = eta;
      stats_.max_iterations = std::max<long>(stats_.max_iterations, k);
      if (k > 3) stale_j_ = true;  // slow contraction: a fresh J at the next step
      return true;
    }
    prev = dn;
  }
  return false;
}

AdaptiveIntegrator::Attempt AdaptiveIntegrator::attempt(System& sys, const Eigen::VectorXd& y, double t, double h,
                                                        double& err) {
  if (!ensure_factored(h)) return Attempt::NewtonFailed;
  const Eigen::Index n = y.size();
  for (Eigen::Index i = 0; i < n; ++i) w_[i] = 1.0 / (atol_[i] + rtol_[i] * std::abs(y[i]));
  const double dh = kD * h;
  // the trapezoidal stage to t + 2dh; predictor: explicit Euler
  base_ = y + dh * k1_;
  z_ = base_ + dh * k1_;
  if (!stage(sys, t + kC2 * h, h, base_, z_)) return Attempt::NewtonFailed;
  k2_ = (z_ - base_) / dh;
  // the BDF2 stage to t + h; predictor: the last stage's slope
  base_ = y + (kW * h) * (k1_ + k2_);
  z_ = base_ + dh * k2_;
  if (!stage(sys, t + h, h, base_, z_)) return Attempt::NewtonFailed;
  k3_ = (z_ - base_) / dh;
  ynew_ = z_;
  est_ = h * (kE1 * k1_ + kE2 * k2_ + kE3 * k3_);
  matrix_.solve(est_, filt_);  // filtered: (I - d h J)^-1 est
  for (Eigen::Index i = 0; i < n; ++i)
    w_[i] = 1.0 / (atol_[i] + rtol_[i] * std::max(std::abs(y[i]), std::abs(ynew_[i])));
  err = wrms(filt_);
  return err <= 1.0 ? Attempt::Accepted : Attempt::Rejected;
}

bool AdaptiveIntegrator::advance(System& sys, Eigen::VectorXd& y, double t, double t_end, long step,
                                 StepObserver* obs) {
  t_ = t;
  if (!(t_end > t)) return true;
  sys.rhs(t, y.data(), k1_.data());  // inputs may have changed since the last call: F afresh
  if (!matrix_.has_jacobian() || stale_j_) refresh_jacobian(sys, t, y);
  else fresh_j_ = false;
  const double hmax = set_.max_step > 0 ? set_.max_step : std::numeric_limits<double>::infinity();
  while (t_ < t_end) {
    if (stale_j_) refresh_jacobian(sys, t_, y);
    bool last = false, shortened = false;
    const double h = next_step(t_end, hmax, last, shortened);
    double err = 0.0;
    const Attempt a = attempt(sys, y, t_, h, err);
    if (a != Attempt::Accepted) {
      ++stats_.rejected;
      if (a == Attempt::NewtonFailed && !fresh_j_) {  // first a fresh Jacobian, same step
        ++stats_.retries;
        refresh_jacobian(sys, t_, y);
        continue;
      }
      const double fac = a == Attempt::NewtonFailed || !std::isfinite(err)
                             ? 0.25
                             : std::max(kMinFactor, kSafety * std::pow(err, -1.0 / kOrder));
      h_ = h * std::min(fac, 0.9);
      rejected_last_ = true;
      check_step_size(err, a == Attempt::NewtonFailed, step, obs);
      continue;
    }
    // accepted: the dense output's ends, then the next step size (PI control, Gustafsson)
    ++stats_.accepted;
    y0_ = y;
    f0_ = k1_;
    y = ynew_;
    y1_ = ynew_;
    f1_ = k3_;
    k1_ = k3_;  // first same as last: F at the new state is the last stage's slope
    t_prev_ = t_;
    t_ = last ? t_end : t_ + h;
    remember(t_, h);
    const double e = std::max(err, 1e-10);
    double fac = kSafety * std::pow(e, -0.7 / kOrder) * std::pow(err_prev_, 0.4 / kOrder);
    fac = std::min(kMaxFactor, std::max(kMinFactor, fac));
    if (rejected_last_) fac = std::min(fac, 1.0);
    double hn = h * fac;
    if (hn >= kKeepLow * h && hn <= kKeepHigh * h) hn = h;  // keep the factorisation
    h_ = shortened ? std::max(hn, h_) : hn;
    err_prev_ = std::max(err, 1e-4);
    rejected_last_ = false;
    fresh_j_ = false;
    if (obs && !obs->accepted(t_prev_, t_)) return false;
  }
  return true;
}

void AdaptiveIntegrator::interpolate(double tq, double* out) const {
  const double h = t_ - t_prev_;
  const double s = h > 0 ? (tq - t_prev_) / h : 1.0;
  const double h00 = (1 + 2 * s) * (1 - s) * (1 - s), h10 = s * (1 - s) * (1 - s);
  const double h01 = s * s * (3 - 2 * s), h11 = s * s * (s - 1);
  const Eigen::Index n = y0_.size();
  for (Eigen::Index i = 0; i < n; ++i)
    out[i] = h00 * y0_[i] + h10 * h * f0_[i] + h01 * y1_[i] + h11 * h * f1_[i];
}

}  // namespace flexarm
