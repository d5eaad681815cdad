// The control stage: law, sampled-data layer, inputs from outside (control_stage.hpp).
#include "flexarm/control_stage.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <sstream>

namespace flexarm {

Reference::Reference(const TargetParams& target) : g_(target), quintic_(target.profile == "quintic") {}

void Reference::at(double t, double th_d[2], double dth_d[2]) const {
  th_d[0] = g_.theta1d;
  th_d[1] = g_.theta2d;
  dth_d[0] = dth_d[1] = 0.0;
  if (!quintic_) return;  // the paper's step (30)
  // from the initial angles (0) to the targets: s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5, tau = t / T
  const double T = g_.ramp_time, tau = std::min(std::max(t / T, 0.0), 1.0);
  const double s = tau * tau * tau * (10.0 + tau * (-15.0 + 6.0 * tau));
  const double ds = tau * tau * (30.0 + tau * (-60.0 + 30.0 * tau)) / T;
  for (int i = 0; i < 2; ++i) {
    dth_d[i] = th_d[i] * ds;
    th_d[i] *= s;
  }
}

ControlStage::ControlStage(const Config& cfg, std::unique_ptr<Controller> law)
    : law_(std::move(law)),
      withhold_(!law_->reads_oracle()),
      ref_(cfg.target),
      ctl_(cfg.control),
      L1_(cfg.plant.L1),
      L2_(cfg.plant.L2),
      nc_(law_->state_size()),
      cstride_(cfg.control_stride()) {}

ControlData ControlStage::make_data() const {
  ControlData d;
  d.rng.seed(static_cast<uint64_t>(ctl_.seed));
  d.dxc.assign(nc_, 0.0);
  return d;
}

Signals ControlStage::withheld(Signals s) {
  s.a = s.a_dot = std::numeric_limits<double>::quiet_NaN();  // not for a law that does not read them
  return s;
}

Inputs ControlStage::saturate(Inputs in) const {
  auto clip = [](double v, double lim) { return std::max(-lim, std::min(lim, v)); };
  in.tau1 = clip(in.tau1, ctl_.tau_max);
  in.tau2 = clip(in.tau2, ctl_.tau_max);
  in.f1 = clip(in.f1, ctl_.f_max);
  in.f2 = clip(in.f2, ctl_.f_max);
  return in;
}

Inputs ControlStage::checked(const Inputs& in, const double* dxc) const {
  // NaN, inf (and overflow) from a law are its own failure, not the solver's: name the output
  // fast path: a NaN or inf anywhere makes the sum non-finite (and so may an overflow, checked below)
  double sum = in.tau1 + in.tau2 + in.f1 + in.f2 + in.a_hat;
  for (int i = 0; i < nc_; ++i) sum += dxc[i];
  if (std::isfinite(sum)) return in;
  const std::pair<const char*, double> out[] = {{"tau1", in.tau1}, {"tau2", in.tau2}, {"f1", in.f1},
                                                {"f2", in.f2}, {"a_hat", in.a_hat}};
  for (const auto& [name, value] : out)
    if (!std::isfinite(value)) {
      std::ostringstream m;
      m << "the controller '" << law_->name() << "' returned " << name << " = " << value;
      throw ControllerOutputError(m.str(), name, value);
    }
  for (int i = 0; i < nc_; ++i)
    if (!std::isfinite(dxc[i])) {
      std::ostringstream m;
      m << "the controller '" << law_->name() << "' returned the state rate dx[" << i << "] = " << dxc[i];
      throw ControllerOutputError(m.str(), "dx[" + std::to_string(i) + "]", dxc[i]);
    }
  // finite one by one, but their sum overflowed: fine
  return in;
}

void ControlStage::track(double t, Signals& s) const {
  double th_d[2], dth_d[2];
  ref_.at(t, th_d, dth_d);
  s.e1 = s.theta1 - th_d[0];
  s.e2 = s.theta2 - th_d[1];
  s.de1 = s.dtheta1 - dth_d[0];
  s.de2 = s.dtheta2 - dth_d[1];
}

Inputs ControlStage::inputs(const ControlData& d, double t, Signals& s, const double* xc, double* dxc) const {
  track(t, s);
  if (d.external == External::Replace || d.holding) {
    for (int i = 0; i < nc_; ++i) dxc[i] = 0.0;  // the law moves at the samples only (or not at all)
    if (d.external == External::Replace) return sampled() ? saturate(d.ext) : d.ext;
  }
  Inputs in;
  if (d.holding) {
    in = d.held;
  } else if (d.checks) {
    in = checked(withhold_ ? law_->compute(withheld(s), xc, dxc) : law_->compute(s, xc, dxc), dxc);
  } else {
    // probing the sparsity of F at arbitrary states: a law that fails there (outside the region it is
    // meant for) depends, conservatively, on everything: NaN differs from every value
    try {
      in = withhold_ ? law_->compute(withheld(s), xc, dxc) : law_->compute(s, xc, dxc);
    } catch (const std::exception&) {
      const double nan = std::numeric_limits<double>::quiet_NaN();
      in.tau1 = in.tau2 = in.f1 = in.f2 = in.a_hat = nan;
      for (int i = 0; i < nc_; ++i) dxc[i] = nan;
    }
  }
  if (d.external == External::Add) {
    in.tau1 += d.ext.tau1;
    in.tau2 += d.ext.tau2;
    in.f1 += d.ext.f1;
    in.f2 += d.ext.f2;
  }
  // the actuator limits act on what is held (a sample, inputs from outside); a law evaluated between
  // samples (before the first one) is not limited, and under continuous control the limits are
  // infinite anyway (configuration rule)
  return (sampled() && (d.holding || d.external != External::None)) ? saturate(in) : in;
}

void ControlStage::set_external(ControlData& d, External mode, const Inputs& u) const {
  // under sampled control, a law that was replaced wakes up at once: it is sampled at the next step
  if (mode == External::Replace) d.force = false;
  else if (sampled() && d.external == External::Replace) d.force = true;
  d.external = mode;
  d.ext = u;
  ++d.generation;
}

Signals ControlStage::measure(ControlData& d, double t, const Signals& s, double T, SampleHistory& next) const {
  const ControlParams& c = ctl_;
  std::normal_distribution<double> normal(0.0, 1.0);
  auto noisy = [&](double v, double sd) { return sd > 0 ? v + sd * normal(d.rng) : v; };
  Signals m = s;
  m.theta1 = noisy(s.theta1, c.noise_angle);
  m.theta2 = noisy(s.theta2, c.noise_angle);
  m.u1E = noisy(s.u1E, c.noise_deflection);
  m.u2E = noisy(s.u2E, c.noise_deflection);
  m.u1pp0 = noisy(s.u1pp0, c.noise_curvature);
  m.u1ppL = noisy(s.u1ppL, c.noise_curvature);
  m.u2pp0 = noisy(s.u2pp0, c.noise_curvature);
  m.u2ppL = noisy(s.u2ppL, c.noise_curvature);
  m.u1pppL = noisy(s.u1pppL, c.noise_shear);
  m.u2pppL = noisy(s.u2pppL, c.noise_shear);
  m.u2ppp0 = noisy(s.u2ppp0, c.noise_shear);
  m.cos2 = std::cos(m.theta2);
  m.sin2 = std::sin(m.theta2);
  next = d.history;
  if (c.velocity == "backward") {  // "measured or calculated by the backward difference"
    const double z1 = L1_ * m.theta1 + m.u1E;               // z1(L1) of (5), up to its rigid offset
    const double w2 = L2_ * (m.theta1 + m.theta2) + m.u2E;  // the local part of z2(L2), (6)
    if (!next.valid) next = {true, {m.theta1, m.theta2}, z1, w2};
    m.dtheta1 = (m.theta1 - next.th[0]) / T;
    m.dtheta2 = (m.theta2 - next.th[1]) / T;
    m.z1E_dot = (z1 - next.z1) / T;
    m.z2E_dot = (w2 - next.w2) / T + m.z1E_dot * m.cos2;
    next = {true, {m.theta1, m.theta2}, z1, w2};
  } else {
    m.dtheta1 = noisy(s.dtheta1, c.noise_rate);
    m.dtheta2 = noisy(s.dtheta2, c.noise_rate);
    m.z1E_dot = noisy(s.z1E_dot, c.noise_velocity);
    m.z2E_dot = noisy(s.z2E_dot, c.noise_velocity);
  }
  track(t, m);  // errors against the reference at this instant, from the measured angles
  return m;     // b1, b2, I and the oracle a(t) stay exact
}

double ControlStage::since_last_measure(const ControlData& d, long steps) const {
  // the period, exactly, between regular instants; the actual time otherwise (a forced sample, or the
  // first instant after one)
  if (d.last_measure < 0 || steps - d.last_measure == cstride_) return ctl_.period;
  return ctl_.period * double(steps - d.last_measure) / double(cstride_);
}

void ControlStage::sample(ControlData& d, double t, long steps, const Signals& s, double* xc) const {
  if (!due(d, steps)) return;
  const long phase = steps % cstride_;
  if (d.external == External::Replace) {  // the law is bypassed; its measurements go on at the instants
    if (phase != 0 || d.last_measure == steps) return;
    SampleHistory next;
    d.measured = measure(d, t, s, since_last_measure(d, steps), next);
    d.history = next;
    d.last_measure = steps;
    return;
  }
  // the law reads this step's measurement if one was taken already (a law released at an instant)
  SampleHistory next = d.history;
  Signals m = d.last_measure == steps ? d.measured : measure(d, t, s, since_last_measure(d, steps), next);
  if (withhold_) m = withheld(m);
  const Inputs in = saturate(checked(law_->compute(m, xc, d.dxc.data()), d.dxc.data()));  // may throw
  d.history = next;  // committed only once the law has answered: a failed sample is taken again
  d.last_measure = d.last_sample = steps;
  d.force = false;
  d.held = in;
  // the controller state advances by forward Euler to the next instant
  const double until = phase == 0 ? ctl_.period : ctl_.period * double(cstride_ - phase) / double(cstride_);
  for (int j = 0; j < nc_; ++j) xc[j] += until * d.dxc[j];
  d.holding = true;
  ++d.generation;
}

}  // namespace flexarm
