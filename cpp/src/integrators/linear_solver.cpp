#include "flexarm/integrators/linear_solver.hpp"

#include <Eigen/LU>
#include <Eigen/SparseLU>

#include "flexarm/integrators/bordered.hpp"

namespace flexarm {

namespace {

class SparseLUSolver final : public LinearSolver {
 public:
  bool factorize(const Eigen::SparseMatrix<double>& A) override {
    if (!analyzed_) {
      lu_.analyzePattern(A);
      analyzed_ = true;
    }
    lu_.factorize(A);
    return lu_.info() == Eigen::Success;
  }
  void solve(const double* b, double* x) override {
    const Eigen::Index n = lu_.rows();
    Eigen::Map<Eigen::VectorXd>(x, n) = lu_.solve(Eigen::Map<const Eigen::VectorXd>(b, n));
  }

 private:
  Eigen::SparseLU<Eigen::SparseMatrix<double>> lu_;
  bool analyzed_ = false;
};

class BorderedSolver final : public LinearSolver {
 public:
  BorderedSolver(const Plant& plant, const std::vector<std::vector<int>>& rows_of_col) {
    // band candidates: the plant's (for beams, the nodes interleaved with their rates)
    blu_.analyze(plant.layout().n, rows_of_col, plant.band_order(), plant.band_width());
  }
  bool factorize(const Eigen::SparseMatrix<double>& A) override {
    structured_ = blu_.factorize(A);
    return structured_ || fallback_.factorize(A);  // a numerically awkward matrix: general sparse LU
  }
  void solve(const double* b, double* x) override {
    if (structured_) blu_.solve(b, x);
    else fallback_.solve(b, x);
  }

 private:
  BorderedBandedLU blu_;
  SparseLUSolver fallback_;
  bool structured_ = false;
};

class DenseSolver final : public LinearSolver {
 public:
  explicit DenseSolver(int n) : dense_(Eigen::MatrixXd::Zero(n, n)), lu_(n) {}
  bool factorize(const Eigen::SparseMatrix<double>& A) override {
    dense_.setZero();
    for (int c = 0; c < A.outerSize(); ++c)
      for (Eigen::SparseMatrix<double>::InnerIterator it(A, c); it; ++it) dense_(it.row(), c) = it.value();
    lu_.compute(dense_);
    return true;
  }
  void solve(const double* b, double* x) override {
    const Eigen::Index n = dense_.rows();
    Eigen::Map<Eigen::VectorXd>(x, n).noalias() = lu_.solve(Eigen::Map<const Eigen::VectorXd>(b, n));
  }

 private:
  Eigen::MatrixXd dense_;
  Eigen::PartialPivLU<Eigen::MatrixXd> lu_;
};

}  // namespace

std::unique_ptr<LinearSolver> make_linear_solver(NewtonSolver kind, const Plant& plant,
                                                 const std::vector<std::vector<int>>& rows_of_col) {
  switch (kind) {
    case NewtonSolver::SparseLU: return std::make_unique<SparseLUSolver>();
    case NewtonSolver::Dense: return std::make_unique<DenseSolver>(plant.layout().n);
    case NewtonSolver::Bordered: break;
  }
  return std::make_unique<BorderedSolver>(plant, rows_of_col);
}

}  // namespace flexarm
