// Radau IIA of order 5 with error control (docs/model.md §6), after Hairer & Wanner, Solving ODEs II,
// §IV.8 (RADAU5). The NumPy twin is RadauIntegrator in python/flexarm/plants/two_link/integrators.py.
#include <algorithm>
#include <cmath>
#include <limits>

#include "flexarm/core/errors.hpp"
#include "flexarm/integrators/integrator.hpp"

namespace flexarm {

namespace {
const double kSq6 = std::sqrt(6.0);
const double kC1 = (4.0 - kSq6) / 10.0, kC2 = (4.0 + kSq6) / 10.0;
const double kC1m1 = kC1 - 1.0, kC2m1 = kC2 - 1.0, kC1mC2 = kC1 - kC2;
// T and T^-1 (T^-1 A^-1 T = [[gamma, 0, 0], [0, alpha, beta], [0, -beta, alpha]]); the third row of T
// is (1, 1, 0): Z3 = W1 + W2
constexpr double kT11 = 0.094438762488975241487, kT12 = -0.14125529502095420843, kT13 = 0.030029194105147424492;
constexpr double kT21 = 0.25021312296533331138, kT22 = 0.204129352293799932, kT23 = -0.3829421127572619378;
constexpr double kTI11 = 4.1787185915519047273, kTI12 = 0.32768282076106238708, kTI13 = 0.52337644549944954804;
constexpr double kTI21 = -4.1787185915519047273, kTI22 = -0.32768282076106238708, kTI23 = 0.47662355450055045196;
constexpr double kTI31 = 0.50287263494578687595, kTI32 = -2.5719269498556054292, kTI33 = 0.59603920482822492497;
constexpr double kGamma = 3.6378342527444957322, kAlpha = 2.6810828736277521339, kBeta = 3.0504301992474105694;
// the embedded formula: err = (gamma0 h) (I - gamma0 h J)^-1 (F(y) + (d . Z) / h), gamma0 = 1/gamma
const double kD1 = -(13.0 + 7.0 * kSq6) / 3.0, kD2 = (-13.0 + 7.0 * kSq6) / 3.0;
constexpr double kD3 = -1.0 / 3.0;
constexpr double kSafety = 0.9, kFacUp = 1.0 / 8.0, kFacDown = 5.0;  // h/5 <= h_new <= 8 h
// a proposal within [0.8, 2] h keeps h and the two factorisations (each costs about as much as ten
// steps; measured on the nominal case, RESULTS.md): RADAU5's default window [1, 1.2] refactorises on
// most steps here
constexpr double kKeepLow = RadauIntegrator::kKeepLow, kKeepHigh = RadauIntegrator::kKeepHigh;
constexpr double kEps = std::numeric_limits<double>::epsilon();
constexpr int kNit = RadauIntegrator::kMaxNewton;
}  // namespace

RadauIntegrator::RadauIntegrator(System& sys, const AdaptiveSettings& settings, NewtonSolver solver)
    : ErrorControlledIntegrator(settings), matrix_(sys, solver) {
  kappa_ = std::max(10.0 * kEps / set_.rtol, std::min(0.03, std::sqrt(set_.rtol)));
  tolerances(sys.size());
  for (auto* v : {&f0_, &iscal_, &z1_, &z2_, &z3_, &w1_, &w2_, &w3_, &f1_, &f2_, &f3_, &d1_, &est_, &tmp_, &ytmp_,
                  &cont0_, &cont1_, &cont2_, &cont3_})
    v->setZero(sys.size());
  bc_.setZero(sys.size());
  dc_.setZero(sys.size());
}

double RadauIntegrator::wrms(const Eigen::VectorXd& v) const {
  double s = 0.0;
  const Eigen::Index n = v.size();
  for (Eigen::Index i = 0; i < n; ++i) {
    const double x = v[i] * iscal_[i];
    s += x * x;
  }
  return std::sqrt(s / static_cast<double>(n));
}

void RadauIntegrator::refresh_jacobian(System& sys, double t, const Eigen::VectorXd& y) {
  matrix_.update_jacobian(sys, t, y, f0_);  // f0_ = F(t, y)
  ++stats_.jacobian_updates;
  need_j_ = false;
  fresh_j_ = true;
  factored_h_ = -1.0;
}

bool RadauIntegrator::ensure_factored(double h) {
  if (factored_h_ == h) return true;
  stats_.factorizations += 2;  // the real and the complex matrix
  factored_h_ = h;
  const bool ok = matrix_.factorize(h / kGamma) && matrix_.factorize_complex(h / std::complex<double>(kAlpha, -kBeta));
  if (!ok) factored_h_ = -1.0;
  return ok;
}

RadauIntegrator::Attempt RadauIntegrator::attempt(System& sys, const Eigen::VectorXd& y, double t, double h,
                                                  bool predict, double& err, double& hnew) {
  const Eigen::Index n = y.size();
  if (!ensure_factored(h)) {
    hnew = 0.5 * h;
    return Attempt::NewtonFailed;
  }
  // starting values: the last step's collocation polynomial beyond its end, or zero
  if (predict) {
    const double s1 = kC1 * h / h_old_, s2 = kC2 * h / h_old_, s3 = h / h_old_;
    for (Eigen::Index i = 0; i < n; ++i) {
      const double a = cont1_[i], b = cont2_[i], c = cont3_[i];
      z1_[i] = s1 * (a + (s1 - kC2m1) * (b + (s1 - kC1m1) * c));
      z2_[i] = s2 * (a + (s2 - kC2m1) * (b + (s2 - kC1m1) * c));
      z3_[i] = s3 * (a + (s3 - kC2m1) * (b + (s3 - kC1m1) * c));
    }
  } else {
    z1_.setZero();
    z2_.setZero();
    z3_.setZero();
  }
  for (Eigen::Index i = 0; i < n; ++i) {
    w1_[i] = kTI11 * z1_[i] + kTI12 * z2_[i] + kTI13 * z3_[i];
    w2_[i] = kTI21 * z1_[i] + kTI22 * z2_[i] + kTI23 * z3_[i];
    w3_[i] = kTI31 * z1_[i] + kTI32 * z2_[i] + kTI33 * z3_[i];
    iscal_[i] = 1.0 / (atol_[i] + rtol_[i] * std::abs(y[i]));  // the error weights
  }
  const double cr = h / kGamma;
  const std::complex<double> cc = h / std::complex<double>(kAlpha, -kBeta);
  faccon_ = std::pow(std::max(faccon_, kEps), 0.8);
  double theta = kThetaReuse;  // (a first iteration that converges leaves J good enough)
  double dyn_old = 0.0, thq_old = 0.0;
  int newt = 0;
  while (true) {
    if (newt >= kNit) {
      hnew = 0.5 * h;
      theta_ = theta;
      return Attempt::NewtonFailed;
    }
    ytmp_ = y + z1_;
    sys.rhs(t + kC1 * h, ytmp_.data(), f1_.data());
    ytmp_ = y + z2_;
    sys.rhs(t + kC2 * h, ytmp_.data(), f2_.data());
    ytmp_ = y + z3_;
    sys.rhs(t + h, ytmp_.data(), f3_.data());
    for (Eigen::Index i = 0; i < n; ++i) {
      const double g1 = kTI11 * f1_[i] + kTI12 * f2_[i] + kTI13 * f3_[i];
      const double g2 = kTI21 * f1_[i] + kTI22 * f2_[i] + kTI23 * f3_[i];
      const double g3 = kTI31 * f1_[i] + kTI32 * f2_[i] + kTI33 * f3_[i];
      tmp_[i] = -w1_[i] + cr * g1;
      bc_[i] = -std::complex<double>(w2_[i], w3_[i]) + cc * std::complex<double>(g2, g3);
    }
    matrix_.solve(tmp_, d1_);
    matrix_.solve_complex(bc_, dc_);
    ++newt;
    ++stats_.iterations;
    double sum = 0.0;
    for (Eigen::Index i = 0; i < n; ++i) {
      const double a = d1_[i] * iscal_[i], b = dc_[i].real() * iscal_[i], c = dc_[i].imag() * iscal_[i];
      sum += a * a + b * b + c * c;
    }
    const double dyno = std::sqrt(sum / (3.0 * static_cast<double>(n)));
    if (!std::isfinite(dyno)) {
      hnew = 0.5 * h;
      theta_ = theta;
      return Attempt::NewtonFailed;
    }
    if (newt > 1 && newt < kNit) {
      const double thq = dyno / dyn_old;
      theta = newt == 2 ? thq : std::sqrt(thq * thq_old);
      thq_old = thq;
      if (theta >= 0.99) {
        hnew = 0.5 * h;
        theta_ = theta;
        return Attempt::NewtonFailed;
      }
      faccon_ = theta / (1.0 - theta);
      const double dyth = faccon_ * dyno * std::pow(theta, kNit - 1 - newt) / kappa_;
      if (dyth >= 1.0) {  // it would not converge in the iterations left: a smaller step at once
        const double q = std::max(1e-4, std::min(20.0, dyth));
        hnew = h * 0.8 * std::pow(q, -1.0 / (4.0 + kNit - 1 - newt));
        theta_ = theta;
        return Attempt::NewtonFailed;
      }
    }
    dyn_old = std::max(dyno, kEps);
    for (Eigen::Index i = 0; i < n; ++i) {
      w1_[i] += d1_[i];
      w2_[i] += dc_[i].real();
      w3_[i] += dc_[i].imag();
      z1_[i] = kT11 * w1_[i] + kT12 * w2_[i] + kT13 * w3_[i];
      z2_[i] = kT21 * w1_[i] + kT22 * w2_[i] + kT23 * w3_[i];
      z3_[i] = w1_[i] + w2_[i];
    }
    if (faccon_ * dyno <= kappa_) break;
  }
  theta_ = theta;
  stats_.max_iterations = std::max<long>(stats_.max_iterations, newt);
  // the error estimate, filtered through (I - h/gamma J)^-1
  for (Eigen::Index i = 0; i < n; ++i) {
    f2_[i] = (kD1 * z1_[i] + kD2 * z2_[i] + kD3 * z3_[i]) / h;  // (d . Z) / h
    tmp_[i] = cr * (f0_[i] + f2_[i]);
  }
  matrix_.solve(tmp_, est_);
  err = std::max(wrms(est_), 1e-10);
  if (err >= 1.0 && (first_ || reject_)) {  // once more, from F at y + est (stiff components)
    ytmp_ = y + est_;
    sys.rhs(t, ytmp_.data(), f1_.data());
    for (Eigen::Index i = 0; i < n; ++i) tmp_[i] = cr * (f1_[i] + f2_[i]);
    matrix_.solve(tmp_, est_);
    err = std::max(wrms(est_), 1e-10);
  }
  const double fac = std::min(kSafety, kSafety * (1 + 2 * kNit) / (newt + 2 * kNit));
  double quot = std::max(kFacUp, std::min(kFacDown, std::pow(err, 0.25) / fac));
  hnew = h / quot;
  if (!(err < 1.0)) return Attempt::Rejected;
  if (stats_.accepted > 0) {  // Gustafsson's predictive control
    const double gus = (h_acc_ / h) * std::pow(err * err / err_acc_, 0.25) / kSafety;
    quot = std::max(quot, std::max(kFacUp, std::min(kFacDown, gus)));
    hnew = h / quot;
  }
  return Attempt::Accepted;
}

bool RadauIntegrator::advance(System& sys, Eigen::VectorXd& y, double t, double t_end, long step,
                              StepObserver* obs) {
  t_ = t;
  if (!(t_end > t)) return true;
  sys.rhs(t, y.data(), f0_.data());  // inputs may have changed since the last call: F afresh
  const double hmax = set_.max_step > 0 ? set_.max_step : std::numeric_limits<double>::infinity();
  bool predict = false;  // the last accepted step of this call predicts the stages
  while (t_ < t_end) {
    if (need_j_) refresh_jacobian(sys, t_, y);
    bool last = false, shortened = false;
    const double h = next_step(t_end, hmax, last, shortened);
    double err = 0.0, hnew = h;
    const Attempt a = attempt(sys, y, t_, h, predict, err, hnew);
    if (a != Attempt::Accepted) {
      ++stats_.rejected;
      h_ = a == Attempt::Rejected && first_ ? 0.1 * h : hnew;
      reject_ = true;
      if (!fresh_j_) {  // J from an earlier step: a fresh one for the retry
        if (a == Attempt::NewtonFailed) ++stats_.retries;
        need_j_ = true;
      }
      predict = false;
      check_step_size(err, a == Attempt::NewtonFailed, step, obs);
      continue;
    }
    h_acc_ = h;
    err_acc_ = std::max(1e-2, err);
    first_ = false;
    ++stats_.accepted;
    // the new state and the step's collocation polynomial (Newton's divided differences on the nodes
    // s = 0, c2 - 1, c1 - 1, -1 of s = (t - t_end) / h)
    const Eigen::Index n = y.size();
    for (Eigen::Index i = 0; i < n; ++i) {
      y[i] += z3_[i];
      cont0_[i] = y[i];
      const double k1 = (z2_[i] - z3_[i]) / kC2m1;
      const double ak = (z1_[i] - z2_[i]) / kC1mC2;
      const double a3 = (ak - z1_[i] / kC1) / kC2;
      const double k2 = (ak - k1) / kC1m1;
      cont1_[i] = k1;
      cont2_[i] = k2;
      cont3_[i] = k2 - a3;
    }
    h_old_ = h;
    predict = true;
    t_prev_ = t_;
    t_ = last ? t_end : t_ + h;
    remember(t_, h);
    sys.rhs(t_, y.data(), f0_.data());
    if (reject_) hnew = std::min(hnew, h);
    reject_ = false;
    if (theta_ <= kThetaReuse && hnew >= kKeepLow * h && hnew <= kKeepHigh * h) hnew = h;  // keep J and the LUs
    else if (theta_ > kThetaReuse) need_j_ = true;
    hnew = std::min(hnew, hmax);  // (after the window: a step below max_step still grows to it)
    h_ = shortened ? std::max(hnew, h_) : hnew;
    fresh_j_ = false;
    if (obs && !obs->accepted(t_prev_, t_)) return false;
  }
  return true;
}

void RadauIntegrator::interpolate(double tq, double* out) const {
  const double h = t_ - t_prev_;
  const double s = h > 0 ? (tq - t_) / h : 0.0;
  const Eigen::Index n = cont0_.size();
  for (Eigen::Index i = 0; i < n; ++i)
    out[i] = cont0_[i] + s * (cont1_[i] + (s - kC2m1) * (cont2_[i] + (s - kC1m1) * cont3_[i]));
}

}  // namespace flexarm
