// The Newton (iteration) matrix A = I - c J of the implicit integrators and its factorisation
// (docs/model.md §6). J is evaluated on the probed sparsity pattern by coloured differences and kept:
// a change of c (of the step size, or of the stage coefficient) refactorises A without evaluating J
// again.
#pragma once

#include <complex>
#include <memory>

#include <Eigen/Core>
#include <Eigen/SparseCore>

#include "flexarm/integrators/jacobian.hpp"
#include "flexarm/integrators/linear_solver.hpp"
#include "flexarm/system.hpp"

namespace flexarm {

class IterationMatrix {
 public:
  /// Probes the sparsity of F (JacobianPattern::probe) and builds the solver.
  IterationMatrix(System& sys, NewtonSolver solver);

  /// J = dF/dy at (t, y), fy = F(t, y) (one right-hand side per colour). Invalidates the factorisation.
  void update_jacobian(System& sys, double t, const Eigen::VectorXd& y, const Eigen::VectorXd& fy);
  /// Factorises A = I - c J with the current J; false if A is singular.
  bool factorize(double c);
  /// x = A^-1 b with the current factorisation (throws std::logic_error before one).
  void solve(const Eigen::VectorXd& b, Eigen::VectorXd& x);
  /// The complex matrix A_c = I - c J (c complex; Radau's second system) on the same J and pattern:
  /// factorised beside the real one, with a solver of its own (made at the first call).
  bool factorize_complex(std::complex<double> c);
  void solve_complex(const Eigen::VectorXcd& b, Eigen::VectorXcd& x);
  bool complex_factored() const { return cfactored_; }

  bool has_jacobian() const { return has_j_; }
  bool factored() const { return factored_; }
  double c() const { return c_; }  ///< the c of the current factorisation
  int colors() const { return static_cast<int>(pattern_.colors.size()); }  ///< RHS evaluations per Jacobian
  long nonzeros() const { return J_.nonZeros(); }

 private:
  JacobianPattern pattern_;
  Eigen::SparseMatrix<double> J_, A_;
  std::unique_ptr<LinearSolver> solver_;
  Eigen::SparseMatrix<std::complex<double>> Ac_;
  std::unique_ptr<ComplexLinearSolver> csolver_;
  NewtonSolver kind_;
  const Plant* plant_ = nullptr;
  bool cfactored_ = false;
  Eigen::VectorXd ypert_, fpert_;
  bool has_j_ = false, factored_ = false;
  double c_ = 0.0;
};

}  // namespace flexarm
