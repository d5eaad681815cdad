#include "flexarm/system.hpp"

#include <algorithm>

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

Inputs System::saturate(Inputs in) const {
  const ControlParams& c = model_.config().control;
  auto clip = [](double v, double lim) { return std::max(-lim, std::min(lim, v)); };
  in.tau1 = clip(in.tau1, c.tau_max);
  in.tau2 = clip(in.tau2, c.tau_max);
  in.f1 = clip(in.f1, c.f_max);
  in.f2 = clip(in.f2, c.f_max);
  return in;
}

void System::rhs(double t, const double* y, double* ydot) {
  const Layout& L = layout();
  Signals s;
  model_.signals(t, y, s);
  Inputs in;
  if (holding_) {
    in = held_;
    for (int i = 0; i < L.nc; ++i) ydot[L.ctrl + i] = 0.0;  // the controller moves at the samples only
  } else {
    in = ctrl_->compute(s, y + L.ctrl, ydot + L.ctrl);  // continuous control: no limits (config rule)
  }
  for (int i = 0; i < L.npos; ++i) ydot[i] = y[L.rate + i];
  model_.accelerations(y, s, in, ydot + L.rate, ydot + L.integ, kappa_.data());
}

Inputs System::inputs(double t, const double* y, Signals& s) {
  model_.signals(t, y, s);
  if (holding_) return held_;
  return ctrl_->compute(s, y + layout().ctrl, dxc_.data());
}

double System::lyapunov(double t, const double* y) {
  Signals s;
  model_.signals(t, y, s);
  return model_.lyapunov(y, s, kappa_.data());
}

}  // namespace flexarm
