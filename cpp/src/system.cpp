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
    : cfg_(validated(cfg)), stage_(cfg_, std::move(controller)), model_(cfg_, stage_.state_size()) {
  const Layout& L = model_.layout();
  data_.payload = cfg_.plant.mt;
  data_.kappa.assign(L.N1 + L.N2 + 2, 0.0);
  data_.dxc.assign(L.nc, 0.0);
  data_.control = stage_.make_data();
  disturbed_ = cfg_.disturbance.any();
  const PlantParams& p = cfg_.plant;
  damped_ = p.kv1 != 0.0 || p.kv2 != 0.0 || p.cv1 != 0.0 || p.cv2 != 0.0;
  const DisturbanceParams& d = cfg_.disturbance;
  for (const DisturbanceChannel* c : {&d.tau1, &d.tau2, &d.f1, &d.f2, &d.q1, &d.q2}) courses_.emplace_back(*c);
}

Eigen::VectorXd System::initial_state() const {
  Eigen::VectorXd y = Eigen::VectorXd::Zero(size());
  stage_.law().initial_state(y.data() + layout().ctrl);
  return y;
}

void System::use_payload(double mt) {
  if (mt != data_.payload) {
    data_.payload = mt;
    ++data_.payload_generation;  // cached F values were for the other payload
  }
}

void System::payload_for(double t) {
  if (!data_.in_step && !cfg_.plant.mt_schedule.empty()) use_payload(model_.payload_at(t));
}

std::vector<double> System::payloads() const {
  std::vector<double> out = {cfg_.plant.mt};
  for (const auto& change : cfg_.plant.mt_schedule) out.push_back(change[1]);
  return out;
}

System::PayloadScope::PayloadScope(System& sys, double t, double dt) : sys_(sys) {
  if (!sys.cfg_.plant.mt_schedule.empty()) sys.use_payload(sys.model_.payload_at(t + 0.5 * dt));
  sys.data_.in_step = true;
}

System::PayloadScope::PayloadScope(System& sys, double mt) : sys_(sys) {
  sys.use_payload(mt);
  sys.data_.in_step = true;
}

void System::rhs(double t, const double* y, double* ydot) {
  payload_for(t);
  const Layout& L = layout();
  Signals& s = data_.signals;
  model_.signals(y, data_.payload, s, data_.kappa.data());
  const Inputs& in = data_.inputs = stage_.inputs(data_.control, t, s, y + L.ctrl, ydot + L.ctrl);
  std::copy(y + L.rate, y + L.rate + L.npos, ydot);  // q' = v
  if (!disturbed_) {
    model_.accelerations(y, s, in, ydot + L.rate, ydot + L.integ, data_.kappa.data());
    return;
  }
  const Loads loads = loads_at(t);
  model_.accelerations(y, s, in, ydot + L.rate, ydot + L.integ, data_.kappa.data(), &loads);
}

Loads System::loads_at(double t) const {
  Loads loads;
  loads.tau1 = courses_[0].value(t);
  loads.tau2 = courses_[1].value(t);
  loads.f1 = courses_[2].value(t);
  loads.f2 = courses_[3].value(t);
  loads.q1 = courses_[4].value(t);
  loads.q2 = courses_[5].value(t);
  loads.f2_integral = courses_[3].integral(t);
  loads.q2_integral = courses_[5].integral(t);
  return loads;
}

std::vector<double> System::disturbance_breaks() const {
  std::vector<double> out;
  for (const DisturbanceCourse& c : courses_)
    for (double t : c.breaks()) out.push_back(t);
  std::sort(out.begin(), out.end());
  return out;
}

double System::dissipation(double t, const double* y) {
  if (!damped_) return 0.0;
  Signals s;
  signals(t, y, s);
  return model_.dissipation(y, s);
}

double System::dissipation(const double* y, const Signals& s) const {
  return damped_ ? model_.dissipation(y, s) : 0.0;
}

double System::disturbance_power(double t, const double* y) {
  if (!disturbed_) return 0.0;
  Signals s;
  signals(t, y, s);
  return model_.disturbance_power(y, s, loads_at(t));
}

double System::disturbance_power(double t, const double* y, const Signals& s) const {
  return disturbed_ ? model_.disturbance_power(y, s, loads_at(t)) : 0.0;
}

void System::signals(double t, const double* y, Signals& s) {
  payload_for(t);
  model_.signals(y, data_.payload, s, data_.kappa.data());
}

Inputs System::inputs(double t, const double* y, Signals& s) {
  signals(t, y, s);
  return stage_.inputs(data_.control, t, s, y + layout().ctrl, data_.dxc.data());
}

double System::lyapunov(double t, const double* y) {
  Signals s;
  signals(t, y, s);
  stage_.track(t, s);
  return lyapunov(y, s);
}

double System::lyapunov(const double* y, const Signals& s) {
  return model_.lyapunov(y, s, cfg_.controller.k1, cfg_.controller.k3, data_.kappa.data());
}

void System::sample(double t, long steps, double* y) {
  if (!stage_.due(data_.control, steps)) return;
  Signals s;
  signals(t, y, s);
  stage_.sample(data_.control, t, steps, s, y + layout().ctrl);
}

}  // namespace flexarm
