#include "flexarm/integrators/bordered.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <type_traits>

namespace flexarm {

namespace {
// |v| for the scale and pivot tests: |re| + |im| for a complex v (within sqrt 2 of its modulus,
// without hypot's cost)
inline double magnitude(double v) { return std::abs(v); }
inline double magnitude(const std::complex<double>& v) { return std::abs(v.real()) + std::abs(v.imag()); }
}  // namespace

template <typename Scalar>
void BorderedBandedLUT<Scalar>::analyze(int n, const std::vector<std::vector<int>>& rows_of_col,
                               const std::vector<int>& band_order, int max_bw) {
  n_ = n;
  std::vector<int> pos(n, -1);
  for (size_t p = 0; p < band_order.size(); ++p) pos[band_order[p]] = static_cast<int>(p);
  // Entries that reach farther than max_bw along the band ("far" pairs). Greedily move the candidate
  // with the most far entries to the border until none is left: the dense rows and columns go, the
  // local beam stencil stays.
  std::vector<std::vector<int>> far(n);
  for (int c = 0; c < n; ++c)
    for (int r : rows_of_col[c])
      if (pos[r] >= 0 && pos[c] >= 0 && std::abs(pos[r] - pos[c]) > max_bw) {
        far[r].push_back(c);
        far[c].push_back(r);
      }
  std::vector<int> count(n, 0);
  std::vector<char> removed(n, 0);
  for (int i = 0; i < n; ++i) count[i] = static_cast<int>(far[i].size());
  while (true) {
    int worst = -1;
    for (int i : band_order)
      if (!removed[i] && count[i] > 0 && (worst < 0 || count[i] > count[worst])) worst = i;
    if (worst < 0) break;
    removed[worst] = 1;
    for (int j : far[worst])
      if (!removed[j]) --count[j];
  }
  band_idx_.clear();
  border_idx_.clear();
  std::vector<char> in_band(n, 0);
  for (int i : band_order)
    if (!removed[i]) {
      band_idx_.push_back(i);
      in_band[i] = 1;
    }
  for (int i = 0; i < n; ++i)
    if (!in_band[i]) border_idx_.push_back(i);
  m_ = static_cast<int>(band_idx_.size());
  k_ = static_cast<int>(border_idx_.size());
  pos_.assign(n, -1);
  bpos_.assign(n, -1);
  for (int p = 0; p < m_; ++p) pos_[band_idx_[p]] = p;
  for (int p = 0; p < k_; ++p) bpos_[border_idx_[p]] = p;
  bw_ = 0;
  for (int c = 0; c < n; ++c)
    for (int r : rows_of_col[c])
      if (pos_[r] >= 0 && pos_[c] >= 0) bw_ = std::max(bw_, std::abs(pos_[r] - pos_[c]));
  band_.assign(static_cast<size_t>(m_) * (2 * bw_ + 1), Scalar(0));
  lower_.assign(static_cast<size_t>(m_) * bw_, Scalar(0));
  upper_.assign(static_cast<size_t>(m_) * (bw_ + 1), Scalar(0));
  lower_empty_.assign(m_, 0);
  C_.setZero(m_, k_);
  R_.setZero(k_, m_);
  D_.setZero(k_, k_);
  Z_.setZero(m_, k_);
  Sinv_.setZero(k_, k_);
  Smat_.setZero(k_, k_);
  S_ = Eigen::PartialPivLU<Matrix>(k_);
  r_entries_.reserve(static_cast<size_t>(k_) * m_);
  size_t border_entries = 0;
  for (int c = 0; c < n; ++c)
    for (int r : rows_of_col[c]) border_entries += (pos_[r] < 0 || pos_[c] < 0) ? 1 : 0;
  written_.reserve(border_entries);
  work_.setZero(m_ + 2 * bw_);
  r2_.setZero(k_);
  x2_.setZero(k_);
  xz_.setZero(k_);
  zcols_.assign(k_, 0);
  kz_ = 0;
  if constexpr (!std::is_same_v<Scalar, double>) {
    lu_re_.assign(static_cast<size_t>(k_) * k_, 0.0);
    lu_im_.assign(static_cast<size_t>(k_) * k_, 0.0);
    dinv_re_.assign(k_, 0.0);
    dinv_im_.assign(k_, 0.0);
    perm_.assign(k_, 0);
    rows_.assign(k_, 0);
    z_re_.assign(static_cast<size_t>(m_) * k_, 0.0);
    z_im_.assign(static_cast<size_t>(m_) * k_, 0.0);
    split_.assign(2 * static_cast<size_t>(k_) + 2 * static_cast<size_t>(m_), 0.0);
  }
}

template <typename Scalar>
bool BorderedBandedLUT<Scalar>::factorize(const Eigen::SparseMatrix<Scalar>& A) {
  std::fill(band_.begin(), band_.end(), Scalar(0));
  for (const Cell& w : written_) block(w.block)(w.row, w.col) = Scalar(0);  // C, R, D back to zero
  written_.clear();
  auto put = [this](int b, int i, int j, Scalar v) {
    block(b)(i, j) = v;
    written_.push_back({b, i, j});
  };
  for (int c = 0; c < A.outerSize(); ++c)
    for (typename Eigen::SparseMatrix<Scalar>::InnerIterator it(A, c); it; ++it) {
      const int r = static_cast<int>(it.row());
      const Scalar v = it.value();
      if (pos_[r] >= 0 && pos_[c] >= 0) band(pos_[r], pos_[c]) = v;
      else if (pos_[r] >= 0) put(0, pos_[r], bpos_[c], v);
      else if (pos_[c] >= 0) put(1, bpos_[r], pos_[c], v);
      else put(2, bpos_[r], bpos_[c], v);
    }
  // band LU without pivoting (the beam blocks are I - dt/2 [[0, I], [-K, 0]]: pivots 1 and 1 + dt^2/4 k)
  double scale = 0.0;
  for (const Scalar& v : band_) scale = std::max(scale, magnitude(v));
  for (int k = 0; k < m_; ++k) {
    const Scalar piv = band(k, k);
    if (!(magnitude(piv) > 1e-12 * scale)) return false;
    const int last = std::min(m_ - 1, k + bw_);
    for (int i = k + 1; i <= last; ++i) {
      Scalar& lik = band(i, k);
      if (lik == Scalar(0)) continue;
      lik /= piv;
      for (int j = k + 1; j <= last; ++j) band(i, j) -= lik * band(k, j);
    }
  }
  // factors in fixed-width rows (zero padded), U divided by its pivots, rows with an empty L flagged
  for (int i = 0; i < m_; ++i) {
    bool empty = true;
    for (int t = 0; t < bw_; ++t) {
      const int j = i - bw_ + t;
      const Scalar v = j >= 0 ? band(i, j) : Scalar(0);
      lower_[static_cast<size_t>(i) * bw_ + t] = v;
      empty = empty && v == Scalar(0);
    }
    lower_empty_[i] = empty;
    const Scalar inv = Scalar(1) / band(i, i);
    upper_[static_cast<size_t>(i) * (bw_ + 1)] = inv;
    for (int t = 1; t <= bw_; ++t) {
      const int j = i + t;
      upper_[static_cast<size_t>(i) * (bw_ + 1) + t] = j < m_ ? Scalar(band(i, j) * inv) : Scalar(0);
    }
  }
  // Z = B^-1 C, kept for the border columns C reaches (the others, e.g. controller states that only
  // the border rows read, give zero columns of Z and are skipped in solve())
  int kz = 0;
  for (int j = 0; j < k_; ++j) {
    if (C_.col(j).isZero(0.0)) continue;
    work_.segment(bw_, m_) = C_.col(j);
    band_solve();
    Z_.col(kz) = work_.segment(bw_, m_);
    zcols_[kz++] = j;
  }
  kz_ = kz;
  // R is sparse (the border rows read few band unknowns): keep its nonzeros only
  r_entries_.clear();
  for (int i = 0; i < k_; ++i)
    for (int j = 0; j < m_; ++j)
      if (R_(i, j) != Scalar(0)) r_entries_.push_back({i, j, R_(i, j)});
  if (k_ > 0) {
    Smat_ = D_;
    for (int q = 0; q < kz_; ++q)
      for (const auto& e : r_entries_) Smat_(e.row, zcols_[q]) -= e.value * Z_(e.col, q);
    if constexpr (std::is_same_v<Scalar, double>) {
      S_.compute(Smat_);
      const auto diag = S_.matrixLU().diagonal().cwiseAbs();
      if (!(diag.minCoeff() > 1e-14 * diag.maxCoeff())) return false;
      const auto& perm = S_.permutationP().indices();
      // S^-1 in place (P, then the two triangular factors): the border solve becomes a product
      Sinv_.setZero();
      for (int i = 0; i < k_; ++i) Sinv_(perm[i], i) = Scalar(1);  // P (without Eigen's in-place permutation mask)
      S_.matrixLU().template triangularView<Eigen::UnitLower>().solveInPlace(Sinv_);
      S_.matrixLU().template triangularView<Eigen::Upper>().solveInPlace(Sinv_);
    } else {
      // complex: S = P^T L U by an unblocked LU with partial pivoting, in place in Smat_ (Eigen's
      // blocked one pays its block overhead at the border's size, about 20, on every refactorisation
      // of this scheme); its factors kept in split form (real and imaginary parts apart) for the two
      // substitutions of each solve (forming S^-1 would cost k^3 per factorisation, as much as some
      // twenty solves)
      Matrix& lu = Smat_;
      for (int i = 0; i < k_; ++i) rows_[i] = i;
      double dmax = 0.0, dmin = std::numeric_limits<double>::infinity();
      for (int c = 0; c < k_; ++c) {
        int p = c;
        double best = std::norm(lu(c, c));
        for (int r = c + 1; r < k_; ++r)
          if (std::norm(lu(r, c)) > best) {
            best = std::norm(lu(r, c));
            p = r;
          }
        if (p != c) {
          lu.row(p).swap(lu.row(c));
          std::swap(rows_[p], rows_[c]);
        }
        const Scalar piv = lu(c, c);
        dmax = std::max(dmax, std::abs(piv));
        dmin = std::min(dmin, std::abs(piv));
        if (!(std::abs(piv) > 0)) return false;
        for (int r = c + 1; r < k_; ++r) lu(r, c) /= piv;
        for (int j = c + 1; j < k_; ++j) {
          const Scalar u = lu(c, j);
          if (u == Scalar(0)) continue;
          for (int r = c + 1; r < k_; ++r) lu(r, j) -= lu(r, c) * u;
        }
      }
      if (!(dmin > 1e-14 * dmax)) return false;
      for (int j = 0; j < k_; ++j) {
        for (int i = 0; i < k_; ++i) {
          lu_re_[static_cast<size_t>(j) * k_ + i] = lu(i, j).real();
          lu_im_[static_cast<size_t>(j) * k_ + i] = lu(i, j).imag();
        }
        const Scalar inv = Scalar(1) / lu(j, j);
        dinv_re_[j] = inv.real();
        dinv_im_[j] = inv.imag();
        perm_[rows_[j]] = j;  // row j of L U is row rows_[j] of S: x[perm_[i]] = b[i] applies P
      }
    }
  }
  if constexpr (!std::is_same_v<Scalar, double>) {
    // the complex border's products in split form: plain real loops over contiguous columns, which
    // vectorise; interleaved complex products do not
    for (int q = 0; q < kz_; ++q)
      for (int i = 0; i < m_; ++i) {
        z_re_[static_cast<size_t>(q) * m_ + i] = Z_(i, q).real();
        z_im_[static_cast<size_t>(q) * m_ + i] = Z_(i, q).imag();
      }
  }
  return true;
}

namespace {

// L y = b (unit lower), then U x = y, on x[0..m) with zeros at x[-w..0); W = 0 reads the width at run
// time; the width 5 (the beam's interleaved stencil, the common case) has its own version below.
//
// Substitution is a chain: row i needs x[i-1] (x[i+1] going back). The time per row is the latency of
// that chain, not the count of multiply-adds, so each row sums its older terms first, as a tree, and
// subtracts the two newest last: about one multiply and one subtraction of latency per row instead of
// w. Rows whose L part is empty (the rows u_j' = v_j of the beam, whose pivot is 1) are skipped, which
// cuts the forward chain in two. U is stored scaled by the inverse pivot, u[0] = 1 / U_ii.
template <typename S, int W>
void band_lu_solve(const S* lower, const char* lower_empty, const S* upper, S* x, int m, int w_rt) {
  const int w = W > 0 ? W : w_rt;
  for (int i = 0; i < m; ++i) {
    if (lower_empty[i]) continue;
    const S* l = lower + static_cast<size_t>(i) * w;
    const S* xp = x + i - w;
    S far(0);
    for (int t = 0; t + 2 < w; ++t) far += l[t] * xp[t];
    S s = x[i] - far;
    if (w >= 2) s -= l[w - 2] * xp[w - 2];
    if (w >= 1) s -= l[w - 1] * xp[w - 1];
    x[i] = s;
  }
  for (int i = m - 1; i >= 0; --i) {
    const S* u = upper + static_cast<size_t>(i) * (w + 1);
    const S* xn = x + i;
    S far(0);
    for (int t = w; t >= 3; --t) far += u[t] * xn[t];
    S s = x[i] * u[0] - far;
    if (w >= 2) s -= u[2] * xn[2];
    if (w >= 1) s -= u[1] * xn[1];
    x[i] = s;
  }
}

// The common width 5 (the interleaved beam stencil), with the five newest values kept in registers:
// reading back a value just stored would add a store-to-load forwarding delay to every row's chain.
// (Real and complex alike: the trapezoidal rule's and Radau's systems.)
template <typename S>
void band_lu_solve_5(const S* lower, const char* lower_empty, const S* upper, S* x, int m) {
  S p1(0), p2(0), p3(0), p4(0), p5(0);  // x[i-1] ... x[i-5] (zeros before the start)
  for (int i = 0; i < m; ++i) {
    S s = x[i];
    if (!lower_empty[i]) {
      const S* l = lower + static_cast<size_t>(i) * 5;
      s = ((s - ((l[0] * p5 + l[1] * p4) + l[2] * p3)) - l[3] * p2) - l[4] * p1;
      x[i] = s;
    }
    p5 = p4; p4 = p3; p3 = p2; p2 = p1; p1 = s;
  }
  S n1(0), n2(0), n3(0), n4(0), n5(0);  // x[i+1] ... x[i+5] (zeros past the end)
  for (int i = m - 1; i >= 0; --i) {
    const S* u = upper + static_cast<size_t>(i) * 6;
    const S s = ((x[i] * u[0] - ((u[5] * n5 + u[4] * n4) + u[3] * n3)) - u[2] * n2) - u[1] * n1;
    x[i] = s;
    n5 = n4; n4 = n3; n3 = n2; n2 = n1; n1 = s;
  }
}

}  // namespace

template <typename Scalar>
void BorderedBandedLUT<Scalar>::band_solve() const {
  // work_ holds the right-hand side at [bw, bw + m), zeros around it
  Scalar* x = work_.data() + bw_;
  switch (bw_) {
    case 5: band_lu_solve_5<Scalar>(lower_.data(), lower_empty_.data(), upper_.data(), x, m_); break;
    default: band_lu_solve<Scalar, 0>(lower_.data(), lower_empty_.data(), upper_.data(), x, m_, bw_); break;
  }
}

template <typename Scalar>
void BorderedBandedLUT<Scalar>::solve(const Scalar* b, Scalar* x) const {
  Scalar* y1 = work_.data() + bw_;
  for (int p = 0; p < m_; ++p) y1[p] = b[band_idx_[p]];
  band_solve();
  if (k_ > 0) {
    for (int p = 0; p < k_; ++p) r2_[p] = b[border_idx_[p]];
    for (const auto& e : r_entries_) r2_[e.row] -= e.value * y1[e.col];
    if constexpr (std::is_same_v<Scalar, double>) {
      x2_.noalias() = Sinv_ * r2_;
      for (int q = 0; q < kz_; ++q) xz_[q] = x2_[zcols_[q]];
      work_.segment(bw_, m_).noalias() -= Z_.leftCols(kz_) * xz_.head(kz_);
    } else {
      // complex: x2 = S^-1 r2 and y1 -= Z x2 in split form (see factorize)
      double* xr = split_.data();
      double* xi = xr + k_;
      double* tr = xi + k_;
      double* ti = tr + m_;
      for (int i = 0; i < k_; ++i) {  // P r2
        xr[perm_[i]] = r2_[i].real();
        xi[perm_[i]] = r2_[i].imag();
      }
      for (int j = 0; j < k_; ++j) {  // L (unit lower), by columns
        const double vr = xr[j], vi = xi[j];
        const double* cr = lu_re_.data() + static_cast<size_t>(j) * k_;
        const double* ci = lu_im_.data() + static_cast<size_t>(j) * k_;
        for (int i = j + 1; i < k_; ++i) {
          xr[i] -= cr[i] * vr - ci[i] * vi;
          xi[i] -= cr[i] * vi + ci[i] * vr;
        }
      }
      for (int j = k_ - 1; j >= 0; --j) {  // U, by columns
        const double ar = xr[j], ai = xi[j];
        const double vr = ar * dinv_re_[j] - ai * dinv_im_[j], vi = ar * dinv_im_[j] + ai * dinv_re_[j];
        xr[j] = vr;
        xi[j] = vi;
        const double* cr = lu_re_.data() + static_cast<size_t>(j) * k_;
        const double* ci = lu_im_.data() + static_cast<size_t>(j) * k_;
        for (int i = 0; i < j; ++i) {
          xr[i] -= cr[i] * vr - ci[i] * vi;
          xi[i] -= cr[i] * vi + ci[i] * vr;
        }
      }
      for (int i = 0; i < k_; ++i) x2_[i] = Scalar(xr[i], xi[i]);
      for (int i = 0; i < m_; ++i) tr[i] = ti[i] = 0.0;
      for (int q = 0; q < kz_; ++q) {
        const double vr = xr[zcols_[q]], vi = xi[zcols_[q]];
        const double* cr = z_re_.data() + static_cast<size_t>(q) * m_;
        const double* ci = z_im_.data() + static_cast<size_t>(q) * m_;
        for (int i = 0; i < m_; ++i) {
          tr[i] += cr[i] * vr - ci[i] * vi;
          ti[i] += cr[i] * vi + ci[i] * vr;
        }
      }
      for (int i = 0; i < m_; ++i) y1[i] -= Scalar(tr[i], ti[i]);
    }
    for (int p = 0; p < k_; ++p) x[border_idx_[p]] = x2_[p];
  }
  for (int p = 0; p < m_; ++p) x[band_idx_[p]] = y1[p];
}

template class BorderedBandedLUT<double>;
template class BorderedBandedLUT<std::complex<double>>;

}  // namespace flexarm
