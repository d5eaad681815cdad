#include "flexarm/integrator.hpp"

namespace flexarm {

ExplicitIntegrator::ExplicitIntegrator(const System& sys) : f_(sys.size()) {}

void ExplicitIntegrator::step(System& sys, Eigen::VectorXd& y, double dt, double t, long) {
  const Layout& L = sys.layout();
  sys.rhs(t, y.data(), f_.data());
  for (int i = 0; i < L.npos; ++i) y[L.rate + i] += dt * f_[L.rate + i];  // rates first
  for (int i = 0; i < L.npos; ++i) y[i] += dt * y[L.rate + i];            // positions with the new rates
  for (int i = L.integ; i < L.n; ++i) y[i] += dt * f_[i];                // I, controller state
  ++stats_.accepted;
}

}  // namespace flexarm
