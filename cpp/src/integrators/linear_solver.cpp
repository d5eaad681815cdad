#include "flexarm/integrators/linear_solver.hpp"

#include <Eigen/LU>
#include <Eigen/SparseLU>

#include "flexarm/integrators/bordered.hpp"

namespace flexarm {

namespace {

template <typename S>
class SparseLUSolver final : public LinearSolverT<S> {
 public:
  bool factorize(const Eigen::SparseMatrix<S>& A) override {
    if (!analyzed_) {
      lu_.analyzePattern(A);
      analyzed_ = true;
    }
    lu_.factorize(A);
    return lu_.info() == Eigen::Success;
  }
  void solve(const S* b, S* x) override {
    using V = Eigen::Matrix<S, Eigen::Dynamic, 1>;
    const Eigen::Index n = lu_.rows();
    Eigen::Map<V>(x, n) = lu_.solve(Eigen::Map<const V>(b, n));
  }

 private:
  Eigen::SparseLU<Eigen::SparseMatrix<S>> lu_;
  bool analyzed_ = false;
};

template <typename S>
class BorderedSolver final : public LinearSolverT<S> {
 public:
  BorderedSolver(const Plant& plant, const std::vector<std::vector<int>>& rows_of_col) {
    // band candidates: the plant's (for beams, the nodes interleaved with their rates)
    blu_.analyze(plant.layout().n, rows_of_col, plant.band_order(), plant.band_width());
  }
  bool factorize(const Eigen::SparseMatrix<S>& A) override {
    structured_ = blu_.factorize(A);
    return structured_ || fallback_.factorize(A);  // a numerically awkward matrix: general sparse LU
  }
  void solve(const S* b, S* x) override {
    if (structured_) blu_.solve(b, x);
    else fallback_.solve(b, x);
  }

 private:
  BorderedBandedLUT<S> blu_;
  SparseLUSolver<S> fallback_;
  bool structured_ = false;
};

template <typename S>
class DenseSolver final : public LinearSolverT<S> {
 public:
  using M = Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic>;
  using V = Eigen::Matrix<S, Eigen::Dynamic, 1>;
  explicit DenseSolver(int n) : dense_(M::Zero(n, n)), lu_(n) {}
  bool factorize(const Eigen::SparseMatrix<S>& A) override {
    dense_.setZero();
    for (int c = 0; c < A.outerSize(); ++c)
      for (typename Eigen::SparseMatrix<S>::InnerIterator it(A, c); it; ++it) dense_(it.row(), c) = it.value();
    lu_.compute(dense_);
    return true;
  }
  void solve(const S* b, S* x) override {
    const Eigen::Index n = dense_.rows();
    Eigen::Map<V>(x, n).noalias() = lu_.solve(Eigen::Map<const V>(b, n));
  }

 private:
  M dense_;
  Eigen::PartialPivLU<M> lu_;
};

}  // namespace

template <typename Scalar>
std::unique_ptr<LinearSolverT<Scalar>> make_solver(NewtonSolver kind, const Plant& plant,
                                                   const std::vector<std::vector<int>>& rows_of_col) {
  switch (kind) {
    case NewtonSolver::SparseLU: return std::make_unique<SparseLUSolver<Scalar>>();
    case NewtonSolver::Dense: return std::make_unique<DenseSolver<Scalar>>(plant.layout().n);
    case NewtonSolver::Bordered: break;
  }
  return std::make_unique<BorderedSolver<Scalar>>(plant, rows_of_col);
}

template std::unique_ptr<LinearSolverT<double>> make_solver<double>(NewtonSolver, const Plant&,
                                                                    const std::vector<std::vector<int>>&);
template std::unique_ptr<LinearSolverT<std::complex<double>>> make_solver<std::complex<double>>(
    NewtonSolver, const Plant&, const std::vector<std::vector<int>>&);

}  // namespace flexarm
