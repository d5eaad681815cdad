// The closed loop y' = F(t, y) on the plant interface (system.hpp).
#include "flexarm/system.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "flexarm/plants/registry.hpp"

namespace flexarm {

namespace {
const Config& validated(const Config& cfg) {
  cfg.validate();
  return cfg;
}
}  // namespace

System::System(const Config& cfg) : System(cfg, make_controller(validated(cfg))) {}

System::System(const Config& cfg, std::unique_ptr<Controller> controller)
    : cfg_(validated(cfg)),
      plant_(make_plant(cfg_, controller->state_size())),
      stage_(cfg_, *plant_, std::move(controller)) {
  const Layout& L = plant_->layout();
  const PlantSchema& sch = plant_->schema();
  if (static_cast<int>(sch.signals.size()) + sch.internal_signals > kMaxSignals ||
      sch.inputs.size() > static_cast<size_t>(kMaxInputs) || sch.channels.size() > static_cast<size_t>(kMaxChannels))
    throw std::logic_error(std::string("the plant '") + plant_->kind() +
                           "' declares more signals, inputs or channels than core/plant.hpp makes room for");
  data_.payload = plant_->payload_at(0.0);
  data_.scratch.assign(plant_->scratch_size(), 0.0);
  data_.dxc.assign(L.nc, 0.0);
  data_.control = stage_.make_data();
  damped_ = plant_->damped();
  const std::vector<ChannelInfo>& channels = plant_->schema().channels;
  const std::vector<DisturbanceChannel> courses = plant_->disturbance_channels();
  margin_ = 1e-9 * cfg.time.dt;
  for (size_t k = 0; k < courses.size(); ++k) {
    courses_.emplace_back(courses[k]);
    jumps_.push_back(courses_.back().breaks());
    integral_.push_back(channels[k].integral);
    disturbed_ = disturbed_ || courses[k].active();
  }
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
  if (!data_.in_step && plant_->scheduled()) use_payload(plant_->payload_at(t));
}

System::PayloadScope::PayloadScope(System& sys, double t, double dt) : sys_(sys) {
  if (sys.plant_->scheduled()) sys.use_payload(sys.plant_->payload_at(t + 0.5 * dt));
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
  double* scratch = data_.scratch.data();
  plant_->signals(y, data_.payload, s, scratch);
  const Inputs& in = data_.inputs = stage_.inputs(data_.control, t, s, y + L.ctrl, ydot + L.ctrl);
  std::copy(y + L.rate, y + L.rate + L.npos, ydot);  // q' = v
  if (!disturbed_) {
    plant_->accelerations(y, s, in, nullptr, ydot + L.rate, ydot + L.integ, scratch);
    return;
  }
  const Loads loads = loads_at(t);
  plant_->accelerations(y, s, in, &loads, ydot + L.rate, ydot + L.integ, scratch);
}

void System::tangent_at(double t, const double* y) {
  payload_for(t);
  const Layout& L = layout();
  TangentPoint& p = data_.tangent;
  p.y.assign(y, y + L.n);
  p.zero.assign(L.n, 0.0);
  p.scratch.assign(plant_->scratch_size(), 0.0);
  p.dscratch.assign(plant_->scratch_size(), 0.0);
  p.rates.assign(L.nc, 0.0);
  p.work.assign(5 * L.nc, 0.0);
  plant_->signals(p.y.data(), data_.payload, p.s, p.scratch.data());
  p.in = stage_.inputs(data_.control, t, p.s, p.y.data() + L.ctrl, p.rates.data());  // tracks p.s
  p.loaded = disturbed_;
  if (disturbed_) p.loads = loads_at(t);
}

void System::tangent(const double* dy, double* dydot, const Inputs* du, const Loads* dloads, Signals* ds_out) {
  const Layout& L = layout();
  TangentPoint& p = data_.tangent;
  if (!dy) dy = p.zero.data();
  Signals ds;
  plant_->signals_tangent(p.y.data(), p.s, dy, ds, p.dscratch.data());
  Inputs din;
  stage_.tangent(data_.control, p.s, p.in, ds, p.y.data() + L.ctrl, dy + L.ctrl, din, dydot + L.ctrl, p.work.data());
  if (du)
    for (int i = 0; i < static_cast<int>(plant_->schema().inputs.size()); ++i)
      if (!stage_.clipped(data_.control, p.in, i)) din[i] += (*du)[i];
  std::copy(dy + L.rate, dy + L.rate + L.npos, dydot);  // q' = v
  plant_->accelerations_tangent(p.y.data(), p.s, p.in, p.loaded ? &p.loads : nullptr, dy, ds, din, dloads,
                                dydot + L.rate, dydot + L.integ, p.scratch.data(), p.dscratch.data());
  if (ds_out) *ds_out = ds;
}

System::JumpScope::JumpScope(System& sys, double t0, double t1) : sys_(sys) {
  sys.data_.jump_sides = true;
  sys.data_.step_start = t0;
  sys.data_.step_end = t1;
}

Loads System::loads_at(double t) const {
  Loads loads;
  for (size_t k = 0; k < courses_.size(); ++k) {
    double at = t;
    // at a jump at the step's end: its left limit; at its start: its right limit, the value at the jump
    // itself (every course is right-continuous; the next double above it would be a denormal at 0)
    if (data_.jump_sides)
      for (double b : jumps_[k])
        if (std::abs(t - b) <= margin_) {
          if (std::abs(t - data_.step_end) <= margin_) at = std::nextafter(b, -std::numeric_limits<double>::infinity());
          else if (std::abs(t - data_.step_start) <= margin_) at = b;
        }
    loads.value[k] = courses_[k].value(at);
    if (integral_[k]) loads.integral[k] = courses_[k].integral(t);
  }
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
  return plant_->dissipation(y, s);
}

double System::dissipation(const double* y, const Signals& s) const {
  return damped_ ? plant_->dissipation(y, s) : 0.0;
}

double System::disturbance_power(double t, const double* y) {
  if (!disturbed_) return 0.0;
  Signals s;
  signals(t, y, s);
  return plant_->disturbance_power(y, s, loads_at(t));
}

double System::disturbance_power(double t, const double* y, const Signals& s) const {
  return disturbed_ ? plant_->disturbance_power(y, s, loads_at(t)) : 0.0;
}

void System::signals(double t, const double* y, Signals& s) {
  payload_for(t);
  plant_->signals(y, data_.payload, s, data_.scratch.data());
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

double System::lyapunov(const double* y, const Signals& s) { return plant_->lyapunov(y, s, data_.scratch.data()); }

void System::sample(double t, long steps, double* y) {
  if (!stage_.due(data_.control, steps)) return;
  Signals s;
  signals(t, y, s);
  stage_.sample(data_.control, t, steps, s, y + layout().ctrl);
}

}  // namespace flexarm
