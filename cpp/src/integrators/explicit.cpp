#include "flexarm/integrators/integrator.hpp"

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

void ExplicitIntegrator::step(System& sys, Eigen::VectorXd& y, double dt, double t, long) {
  const Layout& L = sys.layout();
  // a record's evaluation at this (t, y) serves, unless the inputs or the payload changed since (the
  // step's payload scope bumps the generation when its payload differs from that at t) or the run's
  // hooks ran in between (they invalidate it)
  if (!(valid_ && t_ == t && gen_ == sys.generation())) sys.rhs(t, y.data(), f_.data());
  valid_ = false;
  const int np = L.npos, integ = L.integ, n = L.n;
  double* __restrict q = y.data();
  double* __restrict v = y.data() + np;
  const double* __restrict f = f_.data();
  uint64_t over = 0;  // the blow-up test, as the state is written
  for (int i = 0; i < np; ++i) {  // rates first, then positions with the new rates
    v[i] += dt * f[np + i];
    q[i] += dt * v[i];
    over |= over_blow_up_limit(v[i]) | over_blow_up_limit(q[i]);
  }
  for (int i = integ; i < n; ++i) {  // I, controller state
    q[i] += dt * f[i];
    over |= over_blow_up_limit(q[i]);
  }
  fine_ = !blown_up(over);
  ++stats_.accepted;
}

}  // namespace flexarm
