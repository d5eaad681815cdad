// The built-in linear law (control/linear_law.hpp).
#include "flexarm/control/linear_law.hpp"

#include <utility>

namespace flexarm {
namespace {
/// rows x cols row-major, zeros if `m` is empty (validation has checked the shape otherwise).
std::vector<double> flat(const std::vector<std::vector<double>>& m, int rows, int cols) {
  std::vector<double> out(static_cast<size_t>(rows) * cols, 0.0);
  for (int i = 0; i < rows && i < static_cast<int>(m.size()); ++i)
    for (int j = 0; j < cols && j < static_cast<int>(m[i].size()); ++j) out[static_cast<size_t>(i) * cols + j] = m[i][j];
  return out;
}
std::vector<double> padded(const std::vector<double>& v, int n) {
  std::vector<double> out(n, 0.0);
  for (int i = 0; i < n && i < static_cast<int>(v.size()); ++i) out[i] = v[i];
  return out;
}
}  // namespace

LinearLaw::LinearLaw(const LinearParams& p, std::vector<int> signals, int inputs)
    : dt_(p.dt),
      nx_(static_cast<int>(p.A.size())),
      nm_(static_cast<int>(signals.size())),
      nu_(inputs),
      idx_(std::move(signals)),
      A_(flat(p.A, nx_, nx_)),
      B_(flat(p.B, nx_, nm_)),
      C_(flat(p.C, nu_, nx_)),
      D_(flat(p.D, nu_, nm_)),
      x0_(padded(p.x0, nx_)),
      m_op_(padded(p.m_op, nm_)),
      u_op_(padded(p.u_op, nu_)) {}

void LinearLaw::initial_state(double* xc) const {
  for (int i = 0; i < nx_; ++i) xc[i] = x0_[i];
}

Inputs LinearLaw::compute(const Signals& m, const double* xc, double* dxc) const { return apply(m, xc, dxc, true); }

bool LinearLaw::tangent(const Signals&, const double*, const Signals& dm, const double* dxc, Inputs& du,
                        double* d_rates) const {
  du = apply(dm, dxc, d_rates, false);
  return true;
}

Inputs LinearLaw::apply(const Signals& m, const double* xc, double* dxc, bool operating_point) const {
  double dm[kMaxSignals];
  for (int j = 0; j < nm_; ++j) dm[j] = m[idx_[j]] - (operating_point ? m_op_[j] : 0.0);
  Inputs in;
  for (int i = 0; i < nu_; ++i) {
    double u = operating_point ? u_op_[i] : 0.0;
    const double* c = C_.data() + static_cast<size_t>(i) * nx_;
    for (int k = 0; k < nx_; ++k) u += c[k] * xc[k];
    const double* d = D_.data() + static_cast<size_t>(i) * nm_;
    for (int j = 0; j < nm_; ++j) u += d[j] * dm[j];
    in[i] = u;
  }
  for (int i = 0; i < nx_; ++i) {
    double r = 0.0;
    const double* a = A_.data() + static_cast<size_t>(i) * nx_;
    for (int k = 0; k < nx_; ++k) r += a[k] * xc[k];
    const double* b = B_.data() + static_cast<size_t>(i) * nm_;
    for (int j = 0; j < nm_; ++j) r += b[j] * dm[j];
    dxc[i] = dt_ > 0 ? (r - xc[i]) / dt_ : r;  // discrete: the rate that carries xc to A xc + B dm in dt
  }
  in.estimate = 0.0;
  return in;
}

}  // namespace flexarm
