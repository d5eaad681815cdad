// Linear solvers of the Newton matrices A = I - c J of the implicit integrators, behind one interface.
//
//   Bordered  banded beams + dense border (default; linear in the nodes, allocation-free), falling back
//             to a general sparse LU when the band meets a tiny pivot
//   SparseLU  Eigen's general sparse LU on the same matrix (the reference kernel of the benchmark)
//   Dense     dense partial-pivoting LU of the whole matrix (what the structure avoids; benchmark only)
#pragma once

#include <complex>
#include <memory>
#include <vector>

#include <Eigen/Core>
#include <Eigen/SparseCore>

#include "flexarm/core/plant.hpp"

namespace flexarm {

/// Which linear solver factorises the Newton matrix.
enum class NewtonSolver { Bordered, SparseLU, Dense };

/// A real (double) or complex (std::complex<double>: Radau's complex system) solver.
template <typename Scalar>
class LinearSolverT {
 public:
  virtual ~LinearSolverT() = default;
  /// Factorises A (the structure given at construction); false if it is numerically singular.
  virtual bool factorize(const Eigen::SparseMatrix<Scalar>& A) = 0;
  /// x = A^-1 b with the last successful factorisation (b and x of size n, distinct).
  virtual void solve(const Scalar* b, Scalar* x) = 0;
};
using LinearSolver = LinearSolverT<double>;
using ComplexLinearSolver = LinearSolverT<std::complex<double>>;

/// The solver `kind` for matrices with the sparsity rows_of_col (rows of each column) on the plant's layout.
template <typename Scalar>
std::unique_ptr<LinearSolverT<Scalar>> make_solver(NewtonSolver kind, const Plant& plant,
                                                   const std::vector<std::vector<int>>& rows_of_col);
inline std::unique_ptr<LinearSolver> make_linear_solver(NewtonSolver kind, const Plant& plant,
                                                        const std::vector<std::vector<int>>& rows_of_col) {
  return make_solver<double>(kind, plant, rows_of_col);
}

}  // namespace flexarm
