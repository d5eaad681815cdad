#include "flexarm/integrators/iteration_matrix.hpp"

#include <stdexcept>

namespace flexarm {

IterationMatrix::IterationMatrix(System& sys, NewtonSolver solver)
    : pattern_(JacobianPattern::probe(sys)), kind_(solver), plant_(&sys.plant()) {
  J_ = pattern_.identity_matrix();
  A_ = J_;
  solver_ = make_linear_solver(solver, sys.plant(), pattern_.rows_of_col);
  ypert_.setZero(sys.size());
  fpert_.setZero(sys.size());
}

void IterationMatrix::update_jacobian(System& sys, double t, const Eigen::VectorXd& y, const Eigen::VectorXd& fy) {
  colored_jacobian(sys, pattern_, t, y, fy, J_, ypert_, fpert_);
  has_j_ = true;
  factored_ = false;
  cfactored_ = false;
}

bool IterationMatrix::factorize(double c) {
  const int n = static_cast<int>(J_.outerSize());
  const int* outer = J_.outerIndexPtr();
  const int* inner = J_.innerIndexPtr();
  const double* j = J_.valuePtr();
  double* a = A_.valuePtr();
  for (int col = 0; col < n; ++col)
    for (int k = outer[col]; k < outer[col + 1]; ++k) a[k] = (inner[k] == col ? 1.0 : 0.0) - c * j[k];
  factored_ = solver_->factorize(A_);
  c_ = c;
  return factored_;
}

void IterationMatrix::solve(const Eigen::VectorXd& b, Eigen::VectorXd& x) {
  if (!factored_) throw std::logic_error("IterationMatrix::solve before a factorisation");
  solver_->solve(b.data(), x.data());
}

bool IterationMatrix::factorize_complex(std::complex<double> c) {
  if (!csolver_) {
    Ac_ = J_.cast<std::complex<double>>();
    csolver_ = make_solver<std::complex<double>>(kind_, *plant_, pattern_.rows_of_col);
  }
  const int n = static_cast<int>(J_.outerSize());
  const int* outer = J_.outerIndexPtr();
  const int* inner = J_.innerIndexPtr();
  const double* j = J_.valuePtr();
  std::complex<double>* a = Ac_.valuePtr();
  for (int col = 0; col < n; ++col)
    for (int k = outer[col]; k < outer[col + 1]; ++k) a[k] = (inner[k] == col ? 1.0 : 0.0) - c * j[k];
  cfactored_ = csolver_->factorize(Ac_);
  return cfactored_;
}

void IterationMatrix::solve_complex(const Eigen::VectorXcd& b, Eigen::VectorXcd& x) {
  if (!cfactored_) throw std::logic_error("IterationMatrix::solve_complex before a factorisation");
  csolver_->solve(b.data(), x.data());
}

}  // namespace flexarm
