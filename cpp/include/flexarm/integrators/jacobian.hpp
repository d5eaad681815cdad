// The Jacobian dF/dy of the closed loop (docs/model.md §6): exact, from the tangents of F, or by finite
// differences; dense (tests, analyses), or on the sparsity pattern of F, probed once, with structurally
// orthogonal columns grouped by colour so that one evaluation gives a whole group.
#pragma once

#include <vector>

#include <Eigen/Core>
#include <Eigen/SparseCore>

#include "flexarm/system.hpp"

namespace flexarm {

/// The forward-difference step of component y_i: sqrt(eps) max(1, |y_i|).
double fd_step(double yi);

/// Dense forward-difference Jacobian dF/dy at (t, y), step fd_step(y_i) (tests, stability limit).
Eigen::MatrixXd fd_jacobian(System& sys, double t, const Eigen::VectorXd& y);

/// Dense Jacobian dF/dy at (t, y), exact: one tangent of F (System::tangent) per column.
Eigen::MatrixXd exact_jacobian(System& sys, double t, const Eigen::VectorXd& y);

/// Sparsity of dF/dy (with the diagonal) and a column colouring of it.
struct JacobianPattern {
  std::vector<std::vector<int>> rows_of_col;  ///< rows of column i, increasing
  std::vector<std::vector<int>> colors;       ///< column groups that share no row

  /// Probes F at two pseudo-random states: row r depends on column i when F_r changes at all under a
  /// finite perturbation of y_i. Evaluates F 2(n + 1) times and needs n^2 bytes while it runs.
  static JacobianPattern probe(System& sys);
  /// A compressed column matrix of this pattern with 1 on the diagonal and 0 elsewhere.
  Eigen::SparseMatrix<double> identity_matrix() const;
};

/// dF/dy at (t, y), with fy = F(t, y), by coloured forward differences into the values of J (a matrix
/// of the pattern's structure, from identity_matrix()). ypert and fpert are scratch vectors of size n.
/// Evaluates F once per colour and allocates nothing.
void colored_jacobian(System& sys, const JacobianPattern& pattern, double t, const Eigen::VectorXd& y,
                      const Eigen::VectorXd& fy, Eigen::SparseMatrix<double>& J, Eigen::VectorXd& ypert,
                      Eigen::VectorXd& fpert);

}  // namespace flexarm
