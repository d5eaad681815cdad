#include "flexarm/system.hpp"

namespace flexarm {

namespace {
const Config& validated(const Config& cfg) {
  cfg.validate();
  return cfg;
}
}  // namespace

System::System(const Config& cfg) : System(cfg, make_controller(validated(cfg))) {}

System::System(const Config& cfg, std::unique_ptr<Controller> controller)
    : ctrl_(std::move(controller)), model_(cfg, ctrl_->state_size()) {
  const Layout& L = model_.layout();
  kappa_.assign(L.N1 + L.N2 + 2, 0.0);
  dxc_.assign(L.nc, 0.0);
}

Eigen::VectorXd System::initial_state() const {
  Eigen::VectorXd y = Eigen::VectorXd::Zero(size());
  ctrl_->initial_state(y.data() + layout().ctrl);
  return y;
}

void System::rhs(const double* y, double* ydot) {
  const Layout& L = layout();
  Signals s;
  model_.signals(y, s);
  const Inputs in = ctrl_->compute(s, y + L.ctrl, ydot + L.ctrl);
  for (int i = 0; i < L.npos; ++i) ydot[i] = y[L.rate + i];
  model_.accelerations(y, s, in, ydot + L.rate, ydot + L.integ, kappa_.data());
}

Inputs System::inputs(const double* y, Signals& s) {
  model_.signals(y, s);
  return ctrl_->compute(s, y + layout().ctrl, dxc_.data());
}

double System::lyapunov(const double* y) {
  Signals s;
  model_.signals(y, s);
  return model_.lyapunov(y, s, kappa_.data());
}

}  // namespace flexarm
