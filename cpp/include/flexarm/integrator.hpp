// Time integration, docs/model.md §6.
//
//   Explicit     the paper's central difference in time = symplectic Euler; stable below a limit.
//   Trapezoidal  implicit trapezoidal rule (Newmark average acceleration), simplified Newton with a
//                finite-difference Jacobian that uses the sparsity of F (pentadiagonal beams plus a few
//                dense rows and columns) through column colouring, and a sparse LU kept across steps.
#pragma once

#include <memory>
#include <vector>

#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <Eigen/SparseLU>
#include <Eigen/LU>

#include "flexarm/bordered.hpp"
#include "flexarm/system.hpp"

namespace flexarm {

/// Counters of the implicit solver.
struct NewtonStats {
  long iterations = 0;        ///< Newton iterations, all steps
  long jacobian_updates = 0;  ///< Jacobian evaluations and factorisations
  long max_iterations = 0;    ///< most iterations in one step
  long retries = 0;           ///< steps restarted with a fresh Jacobian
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

 protected:
  NewtonStats stats_;
};

/// Symplectic Euler: v+ = v + dt a(q, v), q+ = q + dt v+, first-order states by forward Euler (docs/model.md §6).
class ExplicitIntegrator final : public Integrator {
 public:
  explicit ExplicitIntegrator(const System& sys);
  void step(System& sys, Eigen::VectorXd& y, double dt, double t, long step) override;

 private:
  Eigen::VectorXd f_;
};

/// Linear solver of the trapezoidal rule's Newton matrix.
enum class NewtonSolver {
  Bordered,  ///< banded beams + dense border (default; linear in the nodes, allocation-free)
  SparseLU,  ///< Eigen's general sparse LU on the same matrix (the reference kernel of the benchmark)
  Dense,     ///< dense partial-pivoting LU of the whole matrix (what the structure avoids; benchmark only)
};

/// Implicit trapezoidal rule, y+ = y + dt/2 (F(y) + F(y+)), simplified Newton (docs/model.md §6).
class TrapezoidalIntegrator final : public Integrator {
 public:
  TrapezoidalIntegrator(System& sys, double tol, NewtonSolver solver = NewtonSolver::Bordered);
  void step(System& sys, Eigen::VectorXd& y, double dt, double t, long step) override;
  void invalidate() override { fn_valid_ = false; }
  int colors() const { return static_cast<int>(colors_.size()); }  ///< RHS evaluations per Jacobian
  long nonzeros() const { return A_.nonZeros(); }
  const BorderedBandedLU& solver() const { return blu_; }
  /// x = A^-1 b with the current factorisation of A = I - dt/2 J (after a step; for benchmarks).
  void solve(const Eigen::VectorXd& b, Eigen::VectorXd& x);

 private:
  bool newton(System& sys, double t1, const Eigen::VectorXd& y0, double dt, long& iters);
  void refresh(System& sys, double t, const Eigen::VectorXd& y, double dt);

  double tol_;
  std::vector<std::vector<int>> rows_of_col_;  // sparsity pattern of dF/dy (plus the diagonal)
  std::vector<std::vector<int>> colors_;       // structurally orthogonal column groups
  Eigen::SparseMatrix<double> A_;              // I - dt/2 J
  BorderedBandedLU blu_;                       // the structured solver (default)
  Eigen::SparseLU<Eigen::SparseMatrix<double>> lu_;  // fallback when the band has a tiny pivot
  Eigen::MatrixXd dense_;                      // NewtonSolver::Dense: A as a dense matrix, and its LU
  Eigen::PartialPivLU<Eigen::MatrixXd> dlu_;
  bool lu_analyzed_ = false, structured_ = false;
  NewtonSolver solver_ = NewtonSolver::Bordered;
  bool factored_ = false, stale_ = false;
  double factored_dt_ = 0.0;
  Eigen::VectorXd fn_, yn_cache_, ycur_, fcur_, g_, delta_, ypert_, fpert_;
  bool fn_valid_ = false;
  double tn_cache_ = 0.0;
  long gen_cache_ = -1;
  double last_correction_ = 0.0;  // max|dy| of the last Newton iteration
  double eta_ = 1.0;  // Newton's estimated contraction factor eta = theta/(1-theta), carried across steps
};

/// Dense forward-difference Jacobian dF/dy at (t, y), step sqrt(eps) max(1, |y_i|) (tests, stability limit).
Eigen::MatrixXd fd_jacobian(System& sys, double t, const Eigen::VectorXd& y);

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
