// Time integration, docs/model.md §6: one file per scheme.
//
//   Explicit     the paper's central difference in time = symplectic Euler; stable below a limit
//                (explicit.cpp; its limit in stability.hpp)
//   Trapezoidal  implicit trapezoidal rule (Newmark average acceleration), simplified Newton on the
//                IterationMatrix I - dt/2 J (trapezoidal.cpp)
//   Adaptive     TR-BDF2, an L-stable ESDIRK pair of orders 2(3) with an error estimate, PI step-size
//                control, dense output and Jacobian reuse across steps (adaptive.cpp)
//   Radau        Radau IIA of order 5 (RADAU5): three implicit stages solved on one real and one complex
//                iteration matrix, error control, dense output (radau.cpp)
//   Dop853       Dormand & Prince's explicit Runge-Kutta pair of order 8(5,3), error control, dense
//                output of order 7 (dop853.cpp); no Jacobian, no solve, a step limited by stability
#pragma once

#include <limits>
#include <memory>
#include <vector>

#include <Eigen/Core>

#include "flexarm/integrators/iteration_matrix.hpp"
#include "flexarm/integrators/jacobian.hpp"
#include "flexarm/integrators/linear_solver.hpp"
#include "flexarm/integrators/stability.hpp"
#include "flexarm/system.hpp"

namespace flexarm {

/// Counters of the implicit solvers (and of the adaptive step-size control).
struct NewtonStats {
  long iterations = 0;        ///< Newton iterations, all steps (and stages)
  long jacobian_updates = 0;  ///< Jacobian evaluations
  long factorizations = 0;    ///< factorisations of the iteration matrix
  long max_iterations = 0;    ///< most iterations in one step (adaptive: in one stage)
  long retries = 0;           ///< steps restarted with a fresh Jacobian
  long accepted = 0;          ///< steps taken (adaptive: accepted steps)
  long rejected = 0;          ///< adaptive: steps rejected by the error test or a failed Newton iteration
  long rhs = -1;              ///< right-hand sides evaluated (dop853; -1: not counted)
};

/// One-step method on the state vector y (advanced in place).
class Integrator {
 public:
  virtual ~Integrator() = default;
  /// Advance y by dt. Throws NumericalInstability (component "newton", time t and step count `step`
  /// of the step's start, value = the last Newton correction) if the implicit solve fails; y is then
  /// left unchanged. t and step are only used in error messages.
  virtual void step(System& sys, Eigen::VectorXd& y, double dt, double t, long step) = 0;
  virtual const NewtonStats& stats() const { return stats_; }
  /// Forget every value cached from earlier steps (F(y_n)): the next step evaluates afresh.
  virtual void invalidate() {}
  /// Evaluate F at (t, y) for a record (the System's Data then holds its signals and inputs); the
  /// next step may use it if nothing changed in between. False: the integrator keeps no such value.
  virtual bool evaluate(System&, const Eigen::VectorXd&, double) { return false; }
  /// Did the last step find every entry of the new state finite and within the blow-up limit? (False:
  /// not known, the caller checks.)
  virtual bool state_checked() const { return false; }

 protected:
  NewtonStats stats_;
};

/// Symplectic Euler: v+ = v + dt a(q, v), q+ = q + dt v+, first-order states by forward Euler (docs/model.md §6).
/// The step checks the new state against the blow-up limit as it writes it, and a record's evaluation
/// of F at the step's start (evaluate()) serves as its own.
class ExplicitIntegrator final : public Integrator {
 public:
  explicit ExplicitIntegrator(const System& sys);
  void step(System& sys, Eigen::VectorXd& y, double dt, double t, long step) override;
  void invalidate() override { valid_ = false; }
  bool evaluate(System& sys, const Eigen::VectorXd& y, double t) override;
  bool state_checked() const override { return fine_; }

 private:
  Eigen::VectorXd f_;
  bool valid_ = false;  // f_ = F(t_, y) of evaluate(), for the step from (t_, y) at generation gen_
  double t_ = 0.0;
  long gen_ = -1;
  bool fine_ = false;
};

/// Implicit trapezoidal rule, y+ = y + dt/2 (F(y) + F(y+)), simplified Newton (docs/model.md §6).
class TrapezoidalIntegrator final : public Integrator {
 public:
  /// scaled (time.newton = "scaled"): Newton stops when each component's estimated remaining error is
  /// below kScaledNewton times its own local error estimate, dt/12 |F_{n+1} - 2 F_n + F_{n-1}| of the
  /// step before (dt^3/12 |y'''|), or below the fixed test's tol (1 + max|y|), whichever is larger; the
  /// fixed test alone while no such estimate exists (the first two steps after a change of F from
  /// outside: a state written, held inputs, a payload change, a jump, another dt).
  TrapezoidalIntegrator(System& sys, double tol, NewtonSolver solver = NewtonSolver::Bordered, bool scaled = false);
  /// The share of a component's local error estimate that Newton may leave (time.newton = "scaled").
  static constexpr double kScaledNewton = 0.1;
  void step(System& sys, Eigen::VectorXd& y, double dt, double t, long step) override;
  void invalidate() override { fn_valid_ = false; }
  int colors() const { return matrix_.colors(); }  ///< RHS evaluations per Jacobian
  long nonzeros() const { return matrix_.nonzeros(); }
  /// x = A^-1 b with the current factorisation of A = I - dt/2 J (after a step; for benchmarks).
  void solve(const Eigen::VectorXd& b, Eigen::VectorXd& x);

 private:
  bool newton(System& sys, double t1, const Eigen::VectorXd& y0, double dt, long& iters);
  void refresh(System& sys, double t, const Eigen::VectorXd& y, double dt);

  double tol_;
  IterationMatrix matrix_;
  bool stale_ = false;
  double factored_dt_ = 0.0;
  Eigen::VectorXd fn_, yn_cache_, ycur_, fcur_, g_, delta_;
  bool fn_valid_ = false;
  double tn_cache_ = 0.0;
  long gen_cache_ = -1;
  double last_correction_ = 0.0;  // max|dy| of the last Newton iteration
  double eta_ = 1.0;  // Newton's estimated contraction factor eta = theta/(1-theta), carried across steps
  // time.newton = "scaled": F_{n-1}, F_n of the steps before, the local error estimate, and how many
  // consecutive steps of one dt the history spans (the estimate needs 2)
  bool scaled_ = false;
  Eigen::VectorXd fprev_, fprev2_, est_;
  int history_ = 0;
  double history_dt_ = 0.0;
};

/// Called by AdaptiveIntegrator::advance after each accepted step.
class StepObserver {
 public:
  virtual ~StepObserver() = default;
  /// The step from t0 to t1 was accepted (AdaptiveIntegrator::interpolate serves [t0, t1] now);
  /// return false to stop the integration there.
  virtual bool accepted(double t0, double t1) = 0;
  /// The step count (intervals of time.dt passed) at time t, for messages; default: none known (-1).
  virtual long step_at(double /*t*/) const { return -1; }
};

/// Settings of the error-controlled integrators (the [time] section).
struct AdaptiveSettings {
  double rtol = 1e-5, atol = 1e-6;  ///< error per step <= atol + rtol |y_i| (weighted RMS norm)
  /// Per component (n entries each, or empty: rtol and atol for every one): time.rtol_blocks and
  /// time.atol_blocks spread over the state. Newton's tolerance follows the scalar rtol.
  std::vector<double> rtol_of, atol_of;
  double first_step = 5e-4;         ///< the first step tried (time.dt)
  double max_step = 0.0;            ///< largest step (time.max_step; 0: none)
};

/// A scheme with steps of its own under error control (TR-BDF2, Radau IIA): it advances to a given
/// time by as many accepted steps as the control needs, reports each to an observer, and interpolates
/// within the last one (dense output). It keeps a bounded history of its steps.
class ErrorControlledIntegrator : public Integrator {
 public:
  /// One interval [t, t + dt] by as many accepted steps as the error control needs.
  void step(System& sys, Eigen::VectorXd& y, double dt, double t, long step) override {
    advance(sys, y, t, t + dt, step, nullptr);
  }
  /// Nothing to forget: every advance() evaluates F at its start (inputs may change between calls);
  /// the step-size proposal and J are kept.
  void invalidate() override {}
  /// Advances y from t to exactly t_end with adaptive steps, calling obs->accepted after each (if
  /// obs). Returns false if the observer stopped it (then y and time() are at the last accepted step).
  /// Throws NumericalInstability when the step size falls below the smallest allowed (y and time()
  /// then hold the last accepted step); `step` is only used in messages.
  virtual bool advance(System& sys, Eigen::VectorXd& y, double t, double t_end, long step, StepObserver* obs) = 0;
  /// The dense output at tq in the last accepted step [t0, t1] (n values into out), while the observer's
  /// accepted(t0, t1) runs (Dop853 evaluates its interpolant's extra stages then, on the first call).
  virtual void interpolate(double tq, double* out) const = 0;
  double time() const { return t_; }            ///< the time of the last accepted step's end
  double proposed_step() const { return h_; }   ///< the next step size the controller proposes
  /// Accepted steps since construction: the end times and sizes of every history_stride()-th one, in
  /// order (history_size() of them). The history has a fixed room of kHistory entries: when it is
  /// full, every other entry is dropped and the stride doubles, so it covers the whole run in
  /// bounded memory and never allocates.
  const double* step_ends() const { return hist_t_.data(); }
  const double* step_sizes() const { return hist_h_.data(); }
  long history_size() const { return hist_n_; }
  /// The smallest and largest accepted step since construction (every step, not only the history's).
  double smallest_step() const { return min_h_; }
  double largest_step() const { return max_h_; }
  long history_stride() const { return hist_stride_; }
  static constexpr long kHistory = 16384;

 protected:
  explicit ErrorControlledIntegrator(const AdaptiveSettings& settings);
  void remember(double t, double h);
  /// The next step from t_ toward t_end: the proposal h_ within hmax, the rest of the way if it
  /// reaches (last), half the rest if it would leave a sliver; shortened if below the proposal.
  double next_step(double t_end, double hmax, bool& last, bool& shortened) const;
  /// Throws NumericalInstability (component "step_size") if the proposed step h_ is below the smallest,
  /// naming the step count at t_ (the observer's, else `step`).
  void check_step_size(double err, bool newton_failed, long step, const StepObserver* obs) const;

  /// rtol and atol of component i (the settings' per-component values, or the scalars for all)
  void tolerances(int n);
  AdaptiveSettings set_;
  Eigen::VectorXd rtol_, atol_;   // per component (tolerances())
  double h_;                      // the proposed next step
  double t_ = 0.0, t_prev_ = 0.0;  // the last accepted step's ends

 private:
  std::vector<double> hist_t_, hist_h_;  // kHistory entries each, hist_n_ of them used
  long hist_n_ = 0, hist_stride_ = 1, hist_skipped_ = 0;
  double min_h_ = std::numeric_limits<double>::infinity(), max_h_ = 0.0;
};

/// TR-BDF2 (docs/model.md §6): a trapezoidal stage to t + (2 - sqrt 2) h, then a BDF2 stage to t + h,
/// written as a stiffly accurate ESDIRK whose implicit stages both factor I - d h J, d = 1 - sqrt(2)/2.
/// The embedded third-order solution gives the local error estimate, filtered through
/// (I - d h J)^-1 (stiff components do not inflate it). Steps are controlled by a PI controller
/// (a proposal within [0.8, 1.2] h keeps h, and with it the factorisation) and rejected when the
/// weighted RMS error exceeds 1; J is kept across steps and refreshed when a
/// Newton iteration converges slowly or fails. Dense output: the cubic Hermite interpolant of the
/// step's end values and slopes. Allocation-free per step.
class AdaptiveIntegrator final : public ErrorControlledIntegrator {
 public:
  AdaptiveIntegrator(System& sys, const AdaptiveSettings& settings, NewtonSolver solver = NewtonSolver::Bordered);
  bool advance(System& sys, Eigen::VectorXd& y, double t, double t_end, long step, StepObserver* obs) override;
  void interpolate(double tq, double* out) const override;

  /// d = 1 - sqrt(2)/2: every implicit stage solves with I - d h J; the trapezoidal stage ends at 2 d h.
  static constexpr double kDiag = 0.29289321881345248;

 private:
  enum class Attempt { Accepted, Rejected, NewtonFailed };
  Attempt attempt(System& sys, const Eigen::VectorXd& y, double t, double h, double& err);
  bool stage(System& sys, double t, double h, const Eigen::VectorXd& base, Eigen::VectorXd& z);
  bool ensure_factored(double h);
  void refresh_jacobian(System& sys, double t, const Eigen::VectorXd& y);
  double wrms(const Eigen::VectorXd& v) const;

  IterationMatrix matrix_;
  double kappa_;      // Newton tolerance in the weighted norm
  double err_prev_ = 1e-4;
  double eta_ = 1.0;      // Newton's contraction estimate theta/(1 - theta), carried across stages
  bool rejected_last_ = false;
  bool fresh_j_ = false;  // J was evaluated at the current step's start
  bool stale_j_ = true;   // refresh J at the next step
  // k1_, k2_, k3_: F at the stages; y0_, f0_ and y1_, f1_: the last accepted step's ends (dense output)
  Eigen::VectorXd k1_, k2_, k3_, base_, z_, fz_, g_, delta_, est_, filt_, w_, ynew_;
  Eigen::VectorXd y0_, f0_, y1_, f1_;
};

/// Radau IIA of order 5 (docs/model.md §6), after Hairer & Wanner's RADAU5: three collocation stages
/// at c = ((4 - sqrt 6)/10, (4 + sqrt 6)/10, 1), L-stable and stiffly accurate. The stage increments Z
/// solve Z = h (A x I) F(y + Z) by a simplified Newton iteration on W = (T^-1 x I) Z, in which
/// T^-1 A^-1 T = [[gamma, 0, 0], [0, alpha, beta], [0, -beta, alpha]] splits the 3n x 3n system into
/// one real system with I - (h/gamma) J and one complex one with I - (h/mu) J, mu = alpha - i beta,
/// both on the bordered band (two factorisations per step size, one Jacobian for both). The iteration
/// stops when its estimated remaining error is below kappa in the error norm, and a rate that cannot
/// get there in the iterations left shrinks h at once. The local error is that of the embedded third-
/// order formula filtered through (I - (h/gamma) J)^-1, refined after a rejected (or the first) step;
/// h follows err^(-1/4) with Gustafsson's predictive controller, within [h/5, 8h]; J and the
/// factorisations are kept while Newton contracts fast (rate <= kThetaReuse) and the proposal lies in
/// [0.8, 2] h; a rejected step takes a fresh J unless its J is already of its start. Dense output: the step's collocation polynomial (order 3 between the nodes, 5 at the
/// ends), which also predicts the next step's stages. Allocation-free per step.
class RadauIntegrator final : public ErrorControlledIntegrator {
 public:
  RadauIntegrator(System& sys, const AdaptiveSettings& settings, NewtonSolver solver = NewtonSolver::Bordered);
  bool advance(System& sys, Eigen::VectorXd& y, double t, double t_end, long step, StepObserver* obs) override;
  void interpolate(double tq, double* out) const override;

  static constexpr int kMaxNewton = 7;
  static constexpr double kThetaReuse = 0.1;  ///< J is kept after a step whose Newton rate was at most this
  static constexpr double kKeepLow = 0.8, kKeepHigh = 2.0;  ///< a proposal within [kKeepLow, kKeepHigh] h keeps h

 private:
  enum class Attempt { Accepted, Rejected, NewtonFailed };
  Attempt attempt(System& sys, const Eigen::VectorXd& y, double t, double h, bool predict, double& err,
                  double& hnew);
  void refresh_jacobian(System& sys, double t, const Eigen::VectorXd& y);
  bool ensure_factored(double h);
  double wrms(const Eigen::VectorXd& v) const;

  IterationMatrix matrix_;
  double kappa_;
  double faccon_ = 1.0;     // Newton's theta / (1 - theta), carried across steps
  double theta_ = 1.0;      // the last step's contraction rate
  double h_acc_ = 0.0, err_acc_ = 1e-2;  // the last accepted step (Gustafsson)
  double h_old_ = 0.0;      // the step of the polynomial in cont_
  double factored_h_ = -1.0;
  bool first_ = true, reject_ = false;
  bool need_j_ = true, fresh_j_ = false;
  Eigen::VectorXd f0_, z1_, z2_, z3_, w1_, w2_, w3_, f1_, f2_, f3_, d1_, iscal_, est_, tmp_, ytmp_;
  Eigen::VectorXcd bc_, dc_;
  Eigen::VectorXd cont0_, cont1_, cont2_, cont3_;  // the collocation polynomial of the last step
};

/// Dormand & Prince's explicit Runge-Kutta method of order 8 (docs/model.md §6), after Hairer, Norsett &
/// Wanner's DOP853 (Solving ODEs I, §II.10): twelve stages, the last one at the step's end evaluated once
/// more at the new state (first same as last: twelve right-hand sides an accepted step); the error
/// estimate blends the embedded fifth- and third-order formulas, err = h e5^2 / sqrt(n (e5^2 + 0.01 e3^2))
/// in the weighted RMS norm of atol + rtol max(|y|, |y+|); h follows 0.9 err^-(1/8 - beta/5) err_prev^beta
/// (Lund's stabilised controller, beta = kBeta) within [h/3, 6h], and a rejected step does not grow the
/// next. Dense output: the seventh-order interpolant, from three more stages evaluated only in a step that
/// is interpolated. No Jacobian and no linear solve: its steps are limited by stability (the method's
/// region reaches 5.96 on the imaginary axis: h about 5.96 / omega on average for the fastest beam mode),
/// which the error control finds by itself; a trial step whose stage states overflow (the law's outputs
/// with them) is rejected. Allocation-free per step.
class Dop853Integrator final : public ErrorControlledIntegrator {
 public:
  Dop853Integrator(System& sys, const AdaptiveSettings& settings);
  bool advance(System& sys, Eigen::VectorXd& y, double t, double t_end, long step, StepObserver* obs) override;
  void interpolate(double tq, double* out) const override;

  static constexpr int kStages = 16;  ///< 12 of the step, and the new state's F, and 3 of the interpolant
  static constexpr int kMain = 12;
  static constexpr double kBeta = 0.08;  ///< the step-size controller's stabilisation (Lund's beta)

 private:
  struct Row {  // the nonzero coefficients a_ij of one stage
    int m = 0;
    int j[kStages] = {};
    double a[kStages] = {};
  };
  double attempt(System& sys, const Eigen::VectorXd& y, double t, double h);
  void dense() const;  // the interpolant of the step in k_ (its three extra stages)
  void combine(int row, const Eigen::VectorXd& y, double h, Eigen::VectorXd& out) const;
  template <int M>
  void fused(const Row& r, const Eigen::VectorXd& y, double h, Eigen::VectorXd& out) const;

  Row rows_[kStages];
  mutable Eigen::MatrixXd k_;  // the stages' F, one column each (the interpolant's three: dense())
  Eigen::VectorXd ynew_, ytmp_, e5_, e3_;
  bool reject_ = false;
  double facold_ = 1e-4;  // the last accepted step's error (Lund's stabilisation)
  // the interpolated step: its start, its System (during advance only), whether cont_ holds it
  System* sys_ = nullptr;
  mutable Eigen::VectorXd y0_;
  mutable Eigen::MatrixXd cont_;  // n x 8: the interpolant's coefficients
  mutable Eigen::VectorXd dtmp_;
  mutable bool dense_ = false;
};

}  // namespace flexarm
