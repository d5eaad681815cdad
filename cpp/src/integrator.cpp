#include "flexarm/integrator.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <stdexcept>

#include <Eigen/Eigenvalues>

#include "flexarm/errors.hpp"

namespace flexarm {

// ------------------------------------------------------------------------------------------ explicit
ExplicitIntegrator::ExplicitIntegrator(const System& sys) : f_(sys.size()) {}

void ExplicitIntegrator::step(System& sys, Eigen::VectorXd& y, double dt, double t, long) {
  const Layout& L = sys.layout();
  sys.rhs(t, y.data(), f_.data());
  for (int i = 0; i < L.npos; ++i) y[L.rate + i] += dt * f_[L.rate + i];  // rates first
  for (int i = 0; i < L.npos; ++i) y[i] += dt * y[L.rate + i];            // positions with the new rates
  for (int i = L.integ; i < L.n; ++i) y[i] += dt * f_[i];                // I, controller state
}

// ------------------------------------------------------------------------------------------ helpers
namespace {

double fd_step(double yi) { return std::sqrt(std::numeric_limits<double>::epsilon()) * std::max(1.0, std::abs(yi)); }

// Deterministic pseudo-random numbers in [-1, 1) (splitmix64), for the sparsity probe.
struct Probe {
  uint64_t s;
  double next() {
    uint64_t z = (s += 0x9E3779B97F4A7C15ULL);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    z ^= z >> 31;
    return (z >> 11) * (2.0 / 9007199254740992.0) - 1.0;
  }
};

}  // namespace

Eigen::MatrixXd fd_jacobian(System& sys, double t, const Eigen::VectorXd& y) {
  const int n = sys.size();
  Eigen::MatrixXd J(n, n);
  Eigen::VectorXd f0(n), f1(n), yp = y;
  sys.rhs(t, y.data(), f0.data());
  for (int i = 0; i < n; ++i) {
    const double d = fd_step(y[i]);
    yp[i] = y[i] + d;
    sys.rhs(t, yp.data(), f1.data());
    J.col(i) = (f1 - f0) / d;
    yp[i] = y[i];
  }
  return J;
}

// --------------------------------------------------------------------------------------- trapezoidal
TrapezoidalIntegrator::TrapezoidalIntegrator(System& sys, double tol, NewtonSolver solver)
    : tol_(tol), solver_(solver) {
  const int n = sys.size();
  const Layout& L = sys.layout();
  // Sparsity of dF/dy, probed once at two pseudo-random states: row r depends on column i when F_r
  // changes at all under a finite perturbation of y_i.
  rows_of_col_.assign(n, {});
  std::vector<std::vector<char>> dep(n, std::vector<char>(n, 0));
  Probe rng{0x5eedULL};
  Eigen::VectorXd y(n), yp(n), f0(n), f1(n);
  for (int trial = 0; trial < 2; ++trial) {
    for (int i = 0; i < n; ++i) {
      const bool angle = i < 2 || (i >= L.rate && i < L.rate + 2);
      const bool beam = (i >= 2 && i < L.npos) || (i >= L.rate + 2 && i < L.integ);
      y[i] = angle ? rng.next() : beam ? 0.01 * rng.next() : 0.1 * rng.next();
    }
    sys.rhs(0.0, y.data(), f0.data());
    for (int i = 0; i < n; ++i) {
      yp = y;
      yp[i] += 0.05 + 0.1 * std::abs(rng.next());
      sys.rhs(0.0, yp.data(), f1.data());
      for (int r = 0; r < n; ++r)
        if (f1[r] != f0[r] || r == i) dep[i][r] = 1;
    }
  }
  std::vector<Eigen::Triplet<double>> trip;
  for (int i = 0; i < n; ++i)
    for (int r = 0; r < n; ++r)
      if (dep[i][r]) {
        rows_of_col_[i].push_back(r);
        trip.emplace_back(r, i, r == i ? 1.0 : 0.0);
      }
  // Greedy colouring: columns of one colour share no row, so one RHS evaluation gives them all.
  std::vector<std::vector<char>> used;  // used[c][r]: row r already touched by colour c
  for (int i = 0; i < n; ++i) {
    int c = 0;
    for (; c < static_cast<int>(colors_.size()); ++c) {
      bool clash = false;
      for (int r : rows_of_col_[i])
        if (used[c][r]) { clash = true; break; }
      if (!clash) break;
    }
    if (c == static_cast<int>(colors_.size())) {
      colors_.emplace_back();
      used.emplace_back(n, 0);
    }
    colors_[c].push_back(i);
    for (int r : rows_of_col_[i]) used[c][r] = 1;
  }
  A_.resize(n, n);
  A_.setFromTriplets(trip.begin(), trip.end());
  A_.makeCompressed();
  // band candidates: the beam nodes interleaved, (u_j, v_j), link by link
  std::vector<int> order;
  for (int j = 0; j < L.N1; ++j) { order.push_back(L.u1 + j); order.push_back(L.rate + L.u1 + j); }
  for (int j = 0; j < L.N2; ++j) { order.push_back(L.u2 + j); order.push_back(L.rate + L.u2 + j); }
  blu_.analyze(n, rows_of_col_, order, 5);
  for (auto* v : {&fn_, &yn_cache_, &ycur_, &fcur_, &g_, &delta_, &ypert_, &fpert_}) v->setZero(n);
  if (solver_ == NewtonSolver::Dense) {
    dense_.setZero(n, n);
    dlu_ = Eigen::PartialPivLU<Eigen::MatrixXd>(n);
  }
}

void TrapezoidalIntegrator::refresh(System& sys, double t, const Eigen::VectorXd& y, double dt) {
  sys.rhs(t, y.data(), fcur_.data());
  double* val = A_.valuePtr();
  const int* outer = A_.outerIndexPtr();
  for (const auto& group : colors_) {
    ypert_ = y;
    for (int i : group) ypert_[i] += fd_step(y[i]);
    sys.rhs(t, ypert_.data(), fpert_.data());
    for (int i : group) {
      const double d = ypert_[i] - y[i];
      const auto& rows = rows_of_col_[i];
      for (size_t k = 0; k < rows.size(); ++k) {
        const int r = rows[k];
        val[outer[i] + k] = (r == i ? 1.0 : 0.0) - 0.5 * dt * (fpert_[r] - fcur_[r]) / d;
      }
    }
  }
  structured_ = solver_ == NewtonSolver::Bordered && blu_.factorize(A_);
  if (solver_ == NewtonSolver::Dense) {
    dense_.setZero();
    for (int c = 0; c < A_.outerSize(); ++c)
      for (Eigen::SparseMatrix<double>::InnerIterator it(A_, c); it; ++it) dense_(it.row(), c) = it.value();
    dlu_.compute(dense_);
    factored_ = true;
  } else if (structured_) {
    factored_ = true;
  } else {  // a numerically awkward matrix: general sparse LU
    if (!lu_analyzed_) { lu_.analyzePattern(A_); lu_analyzed_ = true; }
    lu_.factorize(A_);
    factored_ = lu_.info() == Eigen::Success;
  }
  factored_dt_ = dt;
  stale_ = false;
  ++stats_.jacobian_updates;
}

void TrapezoidalIntegrator::solve(const Eigen::VectorXd& b, Eigen::VectorXd& x) {
  if (!factored_) throw std::logic_error("TrapezoidalIntegrator::solve before a factorisation (take a step first)");
  if (structured_) blu_.solve(b.data(), x.data());
  else if (solver_ == NewtonSolver::Dense) x.noalias() = dlu_.solve(b);
  else x = lu_.solve(b);
}

bool TrapezoidalIntegrator::newton(System& sys, double t1, const Eigen::VectorXd& y0, double dt, long& iters) {
  // Simplified Newton on G(y) = y - y0 - dt/2 (F(y0) + F(y)) = 0 with the frozen matrix A = I - dt/2 J.
  // Stopping test on the estimated remaining error eta |dy| (eta = theta / (1 - theta), theta the
  // observed contraction; the first iteration uses the previous step's eta, relaxed as eta^0.8):
  // converged when eta max|dy| <= tol (1 + max|y|).
  // Predictor: one linearly implicit Euler step, y0 + dt A^-1 F(y0) = the first simplified-Newton
  // iterate from y0 (whose residual -dt F(y0) is known, so it costs a solve and no evaluation of F).
  g_ = dt * fn_;
  solve(g_, delta_);
  ycur_ = y0 + delta_;
  double eta = std::pow(std::max(eta_, std::numeric_limits<double>::epsilon()), 0.8);
  double prev = 0.0;
  for (int k = 1; k <= 10; ++k) {
    sys.rhs(t1, ycur_.data(), fcur_.data());
    g_ = ycur_ - y0 - 0.5 * dt * (fn_ + fcur_);
    solve(g_, delta_);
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
    const double dn = last_correction_ / (tol_ * (1.0 + ymax));
    if (!std::isfinite(dn)) return false;
    if (k >= 2) {
      const double theta = dn / prev;
      if (theta >= 0.9) return false;
      eta = theta / (1.0 - theta);
    }
    if (eta * dn <= 1.0) {
      eta_ = eta;
      return true;
    }
    prev = dn;
  }
  return false;
}

void TrapezoidalIntegrator::step(System& sys, Eigen::VectorXd& y, double dt, double t, long step) {
  const bool same = fn_valid_ && gen_cache_ == sys.generation() && std::abs(tn_cache_ - t) <= 1e-12 * (1.0 + std::abs(t)) &&
                    yn_cache_.size() == y.size() && yn_cache_ == y;
  if (!same) sys.rhs(t, y.data(), fn_.data());
  bool fresh = false;
  if (!factored_ || stale_ || factored_dt_ != dt) {
    refresh(sys, t, y, dt);
    fresh = true;
  }
  long iters = 0, last = 0;
  bool ok = factored_ && newton(sys, t + dt, y, dt, last);
  iters += last;
  if (!ok && !fresh) {
    ++stats_.retries;
    refresh(sys, t, y, dt);
    last = 0;
    ok = factored_ && newton(sys, t + dt, y, dt, last);
    iters += last;
  }
  stats_.iterations += iters;
  stats_.max_iterations = std::max(stats_.max_iterations, iters);
  if (!ok)
    throw NumericalInstability("Newton iteration of the trapezoidal rule did not converge in the step from t = " +
                                   std::to_string(t) + " s (step " + std::to_string(step) +
                                   ") even with a fresh Jacobian (last correction " + std::to_string(last_correction_) +
                                   "); reduce time.dt or check the gains",
                               t, step, "newton", last_correction_);
  if (last > 2) stale_ = true;  // slow contraction: refresh J at the next step
  y = ycur_;
  sys.rhs(t + dt, y.data(), fn_.data());  // F at the new state: the next step's F_n
  yn_cache_ = y;
  tn_cache_ = t + dt;
  gen_cache_ = sys.generation();
  fn_valid_ = true;
}

// ------------------------------------------------------------------------------ explicit stability
namespace {
// Tolerance on the spectral radius: well above the eigenvalue round-off of the many undamped modes on
// the unit circle (M is far from normal on fine grids), and harmless for the limit itself, since past
// it the radius grows like 1 + 2 sqrt(relative excess of dt).
constexpr double kStabilityTol = 1e-4;
}  // namespace

namespace {
/// The state indices of the border block: [kept positions | their rates | every first-order state].
std::vector<int> border_indices(const Layout& L, int& np_kept) {
  std::vector<int> q = {L.theta, L.theta + 1};
  auto ends = [&q](int start, int N) {
    for (int j = 0; j < N; ++j)
      if (j < kBorderNodes || j >= N - kBorderNodes) q.push_back(start + j);
  };
  ends(L.u1, L.N1);
  ends(L.u2, L.N2);
  if (L.psi >= 0) q.insert(q.end(), {L.psi, L.psi + 1});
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
  const PlantParams& p = sys.config().plant;
  // the stencil's highest mode, omega = 4/h^2 sqrt(EI/rho), with its damping c = kv omega^2 + cv/rho:
  // symplectic Euler on q'' = -omega^2 q - c q' is stable for dt^2 omega^2 + 2 dt c <= 4
  auto stencil_limit = [](double h, double EI, double rho, double kv, double cv) {
    const double w2 = 16.0 * EI / (rho * h * h * h * h), c = kv * w2 + cv / rho;
    return (-c + std::sqrt(c * c + 4.0 * w2)) / w2;
  };
  interior_ = std::min(stencil_limit(sys.model().h1(), p.EI1, p.rho1, p.kv1, p.cv1),
                       stencil_limit(sys.model().h2(), p.EI2, p.rho2, p.kv2, p.cv2));
  const std::vector<int> idx = border_indices(L, np_);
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
