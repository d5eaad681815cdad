#include "flexarm/integrators/jacobian.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>

namespace flexarm {

double fd_step(double yi) { return std::sqrt(std::numeric_limits<double>::epsilon()) * std::max(1.0, std::abs(yi)); }

namespace {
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

JacobianPattern JacobianPattern::probe(System& sys) {
  const int n = sys.size();
  JacobianPattern p;
  p.rows_of_col.assign(n, {});
  std::vector<std::vector<char>> dep(n, std::vector<char>(n, 0));
  Probe rng{0x5eedULL};
  Eigen::VectorXd y(n), yp(n), f0(n), f1(n);
  for (int trial = 0; trial < 2; ++trial) {
    for (int i = 0; i < n; ++i) {
      y[i] = sys.plant().probe_scale(i) * rng.next();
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
  for (int i = 0; i < n; ++i)
    for (int r = 0; r < n; ++r)
      if (dep[i][r]) p.rows_of_col[i].push_back(r);
  // Greedy colouring: columns of one colour share no row, so one RHS evaluation gives them all.
  std::vector<std::vector<char>> used;  // used[c][r]: row r already touched by colour c
  for (int i = 0; i < n; ++i) {
    int c = 0;
    for (; c < static_cast<int>(p.colors.size()); ++c) {
      bool clash = false;
      for (int r : p.rows_of_col[i])
        if (used[c][r]) { clash = true; break; }
      if (!clash) break;
    }
    if (c == static_cast<int>(p.colors.size())) {
      p.colors.emplace_back();
      used.emplace_back(n, 0);
    }
    p.colors[c].push_back(i);
    for (int r : p.rows_of_col[i]) used[c][r] = 1;
  }
  return p;
}

Eigen::SparseMatrix<double> JacobianPattern::identity_matrix() const {
  const int n = static_cast<int>(rows_of_col.size());
  std::vector<Eigen::Triplet<double>> trip;
  for (int i = 0; i < n; ++i)
    for (int r : rows_of_col[i]) trip.emplace_back(r, i, r == i ? 1.0 : 0.0);
  Eigen::SparseMatrix<double> A(n, n);
  A.setFromTriplets(trip.begin(), trip.end());
  A.makeCompressed();
  return A;
}

void colored_jacobian(System& sys, const JacobianPattern& pattern, double t, const Eigen::VectorXd& y,
                      const Eigen::VectorXd& fy, Eigen::SparseMatrix<double>& J, Eigen::VectorXd& ypert,
                      Eigen::VectorXd& fpert) {
  double* val = J.valuePtr();
  const int* outer = J.outerIndexPtr();
  for (const auto& group : pattern.colors) {
    ypert = y;
    for (int i : group) ypert[i] += fd_step(y[i]);
    sys.rhs(t, ypert.data(), fpert.data());
    for (int i : group) {
      const double d = ypert[i] - y[i];
      const auto& rows = pattern.rows_of_col[i];
      for (size_t k = 0; k < rows.size(); ++k) val[outer[i] + k] = (fpert[rows[k]] - fy[rows[k]]) / d;
    }
  }
}

Eigen::MatrixXd exact_jacobian(System& sys, double t, const Eigen::VectorXd& y) {
  const int n = sys.size();
  Eigen::MatrixXd J(n, n);
  Eigen::VectorXd e = Eigen::VectorXd::Zero(n), col(n);
  sys.tangent_at(t, y.data());
  for (int i = 0; i < n; ++i) {
    e[i] = 1.0;
    sys.tangent(e.data(), col.data());
    J.col(i) = col;
    e[i] = 0.0;
  }
  return J;
}

}  // namespace flexarm
