// Sparse direct solver for the Newton matrix A = I - dt/2 J of the trapezoidal rule.
//
// A is banded once the beam nodes are interleaved, (u_j, v_j) node by node, except for a few rows and
// columns (joints, integral and controller states, and the handful of nodes whose values enter the
// boundary signals): those form a border. With B the banded block, C and R the border columns and rows
// and D the corner,
//     [B C] [x1]   [b1]        S = D - R B^-1 C   (k x k, k = border size, independent of the grid)
//     [R D] [x2] = [b2],       x2 = S^-1 (b2 - R B^-1 b1),   x1 = B^-1 b1 - (B^-1 C) x2.
// factorize() is O(m bw^2 + m bw k + k^3) and solve() is O(m bw + m k + k^2) with m band unknowns:
// linear in the number of nodes. Neither allocates once analyze() has run. The scalar is real (the
// trapezoidal rule, TR-BDF2, Radau's real system) or complex (Radau's complex system I - c J, c complex).
#pragma once

#include <complex>
#include <vector>

#include <Eigen/Core>
#include <Eigen/LU>
#include <Eigen/SparseCore>

namespace flexarm {

template <typename Scalar>
class BorderedBandedLUT {
 public:
  using Vector = Eigen::Matrix<Scalar, Eigen::Dynamic, 1>;
  using Matrix = Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic>;

  /// Chooses the band and the border from the sparsity pattern (rows_of_col[c] = rows of column c) and
  /// the candidate band order (state indices, in the order they should appear in the band). A
  /// candidate whose row or column reaches farther than max_bw along the band goes to the border, as
  /// does every index not in band_order.
  void analyze(int n, const std::vector<std::vector<int>>& rows_of_col, const std::vector<int>& band_order,
               int max_bw);

  /// Factorises A (same pattern as analyzed, compressed column storage). Returns false if a pivot of
  /// the band (no pivoting) or the Schur complement is numerically singular; the caller then falls back
  /// to a general sparse LU.
  bool factorize(const Eigen::SparseMatrix<Scalar>& A);

  /// x = A^-1 b (x and b of size n, distinct).
  void solve(const Scalar* b, Scalar* x) const;

  int band_size() const { return m_; }
  int border_size() const { return k_; }
  int bandwidth() const { return bw_; }

 private:
  Scalar& band(int i, int j) { return band_[static_cast<size_t>(i) * (2 * bw_ + 1) + (j - i + bw_)]; }
  Scalar band(int i, int j) const { return band_[static_cast<size_t>(i) * (2 * bw_ + 1) + (j - i + bw_)]; }
  void band_solve() const;  // in place on work_, B = LU from factorize

  int n_ = 0, m_ = 0, k_ = 0, bw_ = 0;
  std::vector<int> band_idx_, border_idx_;  // position -> state index
  std::vector<int> pos_, bpos_;             // state index -> band / border position, or -1
  std::vector<Scalar> band_;                // m x (2 bw + 1), LU factors in place
  std::vector<Scalar> lower_, upper_;       // L rows (bw each), U rows (1/diag, then bw entries / diag)
  std::vector<char> lower_empty_;           // L row i has no nonzero
  Matrix C_, R_, D_, Z_;           // border columns, rows, corner; Z = B^-1 C (its first kz_
                                            // columns: those of the nonzero columns zcols_ of C)
  std::vector<int> zcols_;
  int kz_ = 0;
  Eigen::PartialPivLU<Matrix> S_;           // Schur complement S = D - R Z
  Matrix Smat_, Sinv_;                      // S and S^-1 (real only)
  struct Entry { int row, col; Scalar value; };
  std::vector<Entry> r_entries_;            // nonzeros of R
  // the entries of C, R and D the last factorize wrote (the next one zeroes these, not the whole blocks)
  struct Cell { int block, row, col; };  // block 0: C, 1: R, 2: D (indices: the object may be copied)
  Matrix& block(int b) { return b == 0 ? C_ : b == 1 ? R_ : D_; }
  std::vector<Cell> written_;
  mutable Vector work_, r2_, x2_, xz_;
  // complex only: S's LU factors (L unit lower and U, in one k x k array), 1/diag(U), P, and Z, with
  // their real and imaginary parts apart, and scratch for the solve
  std::vector<double> lu_re_, lu_im_, dinv_re_, dinv_im_, z_re_, z_im_;  // (Sinv_, xz_: real only)
  std::vector<int> perm_, rows_;  // P (as x[perm_[i]] = b[i]); rows_: the LU's row order (factorize's scratch)
  mutable std::vector<double> split_;  // work_: band unknowns with bw zeros on each side
};

using BorderedBandedLU = BorderedBandedLUT<double>;
extern template class BorderedBandedLUT<double>;
extern template class BorderedBandedLUT<std::complex<double>>;

}  // namespace flexarm
