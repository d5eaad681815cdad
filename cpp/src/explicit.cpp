#include "flexarm/integrator.hpp"

#include <cstdint>
#include <cstring>

namespace flexarm {

ExplicitIntegrator::ExplicitIntegrator(const System& sys) : f_(sys.size()) {}

bool ExplicitIntegrator::evaluate(System& sys, const Eigen::VectorXd& y, double t) {
  valid_ = false;
  sys.rhs(t, y.data(), f_.data());
  valid_ = true;
  t_ = t;
  gen_ = sys.generation();
  return true;
}

namespace {
// For doubles >= 0 the order of the bit patterns is that of the values, with inf and NaN above every
// finite one: |x| <= limit iff (limit's bits - |x|'s bits) is not negative (both are below 2^63). OR-ing
// these over a vector tests it in one vectorised pass.
inline uint64_t over_limit(double x, uint64_t limit_bits) {
  uint64_t bits;
  std::memcpy(&bits, &x, sizeof bits);
  return limit_bits - (bits & 0x7FFFFFFFFFFFFFFFULL);
}
}  // namespace

void ExplicitIntegrator::step(System& sys, Eigen::VectorXd& y, double dt, double t, long) {
  const Layout& L = sys.layout();
  // a record's evaluation at this (t, y) serves, unless the inputs or the payload changed since (the
  // step's payload scope bumps the generation when its payload differs from that at t)
  if (!(valid_ && t_ == t && gen_ == sys.generation())) sys.rhs(t, y.data(), f_.data());
  valid_ = false;
  const int np = L.npos, integ = L.integ, n = L.n;
  double* __restrict q = y.data();
  double* __restrict v = y.data() + np;
  const double* __restrict f = f_.data();
  const double limit = kBlowUpLimit;
  uint64_t limit_bits, negative = 0;
  std::memcpy(&limit_bits, &limit, sizeof limit);
  for (int i = 0; i < np; ++i) {  // rates first, then positions with the new rates
    v[i] += dt * f[np + i];
    q[i] += dt * v[i];
    negative |= over_limit(v[i], limit_bits) | over_limit(q[i], limit_bits);
  }
  for (int i = integ; i < n; ++i) {  // I, controller state
    q[i] += dt * f[i];
    negative |= over_limit(q[i], limit_bits);
  }
  fine_ = (negative >> 63) == 0;
  ++stats_.accepted;
}

}  // namespace flexarm
