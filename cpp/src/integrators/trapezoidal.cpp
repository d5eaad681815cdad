#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <string>

#include "flexarm/core/errors.hpp"
#include "flexarm/integrators/integrator.hpp"

namespace flexarm {

TrapezoidalIntegrator::TrapezoidalIntegrator(System& sys, double tol, NewtonSolver solver, bool scaled)
    : tol_(tol), matrix_(sys, solver), scaled_(scaled) {
  for (auto* v : {&fn_, &yn_cache_, &ycur_, &fcur_, &g_, &delta_}) v->setZero(sys.size());
  if (scaled)
    for (auto* v : {&fprev_, &fprev2_, &est_}) v->setZero(sys.size());
}

void TrapezoidalIntegrator::refresh(System& sys, double t, const Eigen::VectorXd& y, double dt) {
  matrix_.update_jacobian(sys, t, y, fn_);  // fn_ = F(t, y): the step's F_n
  matrix_.factorize(0.5 * dt);
  factored_dt_ = dt;
  stale_ = false;
  ++stats_.jacobian_updates;
  ++stats_.factorizations;
}

void TrapezoidalIntegrator::solve(const Eigen::VectorXd& b, Eigen::VectorXd& x) {
  if (!matrix_.factored()) throw std::logic_error("TrapezoidalIntegrator::solve before a factorisation (take a step first)");
  matrix_.solve(b, x);
}

bool TrapezoidalIntegrator::newton(System& sys, double t1, const Eigen::VectorXd& y0, double dt, long& iters) {
  // Simplified Newton on G(y) = y - y0 - dt/2 (F(y0) + F(y)) = 0 with the frozen matrix A = I - dt/2 J.
  // Stopping test on the estimated remaining error eta |dy| (eta = theta / (1 - theta), theta the
  // observed contraction; the first iteration uses the previous step's eta, relaxed as eta^0.8):
  // converged when eta max|dy| <= tol (1 + max|y|); with time.newton = "scaled" and a local error
  // estimate est of the step before, when eta |dy_i| <= max(tol (1 + max|y|), kScaledNewton est_i) for
  // every i (the contraction theta is measured on max|dy| either way).
  // Predictor: one linearly implicit Euler step, y0 + dt A^-1 F(y0) = the first simplified-Newton
  // iterate from y0 (whose residual -dt F(y0) is known, so it costs a solve and no evaluation of F).
  g_ = dt * fn_;
  matrix_.solve(g_, delta_);
  ycur_ = y0 + delta_;
  double eta = std::pow(std::max(eta_, std::numeric_limits<double>::epsilon()), 0.8);
  double prev = 0.0;
  for (int k = 1; k <= 10; ++k) {
    sys.rhs(t1, ycur_.data(), fcur_.data());
    g_ = ycur_ - y0 - 0.5 * dt * (fn_ + fcur_);
    matrix_.solve(g_, delta_);
    ++iters;
    // y -= delta, with max|delta| and max|y| in the same pass; std::max drops a NaN, so non-finite
    // entries are flagged on their own (an integer OR: no floating-point chain)
    double* yc = ycur_.data();
    const double* d = delta_.data();
    double dmax = 0.0, ymax = 0.0;
    int nonfinite = 0;
    for (Eigen::Index i = 0; i < ycur_.size(); ++i) {
      yc[i] -= d[i];
      const double ad = std::abs(d[i]);
      nonfinite |= !(ad <= std::numeric_limits<double>::max());
      dmax = std::max(dmax, ad);
      ymax = std::max(ymax, std::abs(yc[i]));
    }
    last_correction_ = nonfinite ? std::numeric_limits<double>::quiet_NaN() : dmax;
    const double floor = tol_ * (1.0 + ymax);
    const double dn = last_correction_ / floor;
    if (!std::isfinite(dn)) return false;
    double test = dn;
    if (history_ >= 2) {  // (scaled_ only)
      test = 0.0;
      const double* e = est_.data();
      for (Eigen::Index i = 0; i < ycur_.size(); ++i)
        test = std::max(test, std::abs(d[i]) / std::max(floor, kScaledNewton * e[i]));
    }
    if (k >= 2) {
      const double theta = dn / prev;
      if (theta >= 0.9) return false;
      eta = theta / (1.0 - theta);
    }
    if (eta * test <= 1.0) {
      eta_ = eta;
      return true;
    }
    prev = dn;
  }
  return false;
}

void TrapezoidalIntegrator::step(System& sys, Eigen::VectorXd& y, double dt, double t, long step) {
  auto here = [&] {  // where the last step ended
    return std::abs(tn_cache_ - t) <= 1e-12 * (1.0 + std::abs(t)) && yn_cache_.size() == y.size() && yn_cache_ == y;
  };
  const bool same = fn_valid_ && gen_cache_ == sys.generation() && here();
  if (!same) {
    // F afresh: its history continues only if F at this state is what the last step left (a cache
    // dropped by a progress poll or a record changes nothing; a state written, a new held sample, a
    // payload change or a jump's other side does)
    const bool may_continue = scaled_ && history_ > 0 && here();
    if (may_continue) fcur_ = fn_;
    sys.rhs(t, y.data(), fn_.data());
    if (!(may_continue && fcur_ == fn_)) history_ = 0;
  }
  if (scaled_ && dt != history_dt_) history_ = 0;
  bool fresh = false;
  if (!matrix_.factored() || stale_ || factored_dt_ != dt) {
    refresh(sys, t, y, dt);
    fresh = true;
  }
  long iters = 0, last = 0;
  bool ok = matrix_.factored() && newton(sys, t + dt, y, dt, last);
  iters += last;
  if (!ok && !fresh) {
    ++stats_.retries;
    refresh(sys, t, y, dt);
    last = 0;
    ok = matrix_.factored() && newton(sys, t + dt, y, dt, last);
    iters += last;
  }
  stats_.iterations += iters;
  stats_.max_iterations = std::max(stats_.max_iterations, iters);
  if (!ok) {
    std::ostringstream m;
    m << "Newton iteration of the trapezoidal rule did not converge in the step from t = " << t << " s (step " << step
      << ") even with a fresh Jacobian (last correction " << last_correction_ << "); reduce time.dt or check the gains";
    throw NumericalInstability(m.str(), t, step, "newton", last_correction_);
  }
  if (last > 2) stale_ = true;  // slow contraction: refresh J at the next step
  y = ycur_;
  if (scaled_) {
    fprev2_ = fprev_;
    fprev_ = fn_;
  }
  sys.rhs(t + dt, y.data(), fn_.data());  // F at the new state: the next step's F_n
  if (scaled_) {  // the step's local error estimate dt/12 |F_{n+1} - 2 F_n + F_{n-1}| (= dt^3/12 |y'''|)
    history_dt_ = dt;
    history_ = std::min(history_ + 1, 2);  // (saturates: a run of 1e11 steps never overflows it)
    if (history_ == 2) est_ = (dt / 12.0) * (fn_ - 2.0 * fprev_ + fprev2_).cwiseAbs();
  }
  yn_cache_ = y;
  tn_cache_ = t + dt;
  gen_cache_ = sys.generation();
  fn_valid_ = true;
  ++stats_.accepted;
}

}  // namespace flexarm
