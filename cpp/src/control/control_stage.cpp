// The control stage: law, sampled-data layer, inputs from outside (control_stage.hpp).
#include "flexarm/control/control_stage.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <sstream>

namespace flexarm {

Reference::Reference(const TargetProfile& target, const std::vector<double>& targets)
    : n_(static_cast<int>(targets.size())), ramp_time_(target.ramp_time), quintic_(target.profile == "quintic") {
  if (n_ > kMaxJoints) throw std::invalid_argument("Reference: more joints than kMaxJoints");
  std::copy(targets.begin(), targets.end(), targets_);
}

void Reference::at(double t, double* th_d, double* dth_d) const {
  for (int i = 0; i < n_; ++i) {
    th_d[i] = targets_[i];
    dth_d[i] = 0.0;
  }
  if (!quintic_) return;  // the paper's step (30)
  // from the initial angles (0) to the targets: s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5, tau = t / T
  const double T = ramp_time_, tau = std::min(std::max(t / T, 0.0), 1.0);
  const double s = tau * tau * tau * (10.0 + tau * (-15.0 + 6.0 * tau));
  const double ds = tau * tau * (30.0 + tau * (-60.0 + 30.0 * tau)) / T;
  for (int i = 0; i < n_; ++i) {
    dth_d[i] = th_d[i] * ds;
    th_d[i] *= s;
  }
}

ControlStage::ControlStage(const Config& cfg, const Plant& plant, std::unique_ptr<Controller> law)
    : plant_(plant),
      law_(std::move(law)),
      withhold_(!law_->reads_oracle()),
      ref_(cfg.target, plant.targets()),
      ctl_(cfg.control),
      nc_(law_->state_size()),
      cstride_(cfg.control_stride()) {
  const std::vector<Joint> joints = plant.joints();
  if (joints.size() > static_cast<size_t>(kMaxJoints) || joints.size() != static_cast<size_t>(ref_.joints()))
    throw std::invalid_argument("ControlStage: a target for each joint, at most kMaxJoints");
  nj_ = static_cast<int>(joints.size());
  std::copy(joints.begin(), joints.end(), joints_);
  const PlantSchema& sch = plant.schema();
  for (int i = 0; i < static_cast<int>(sch.signals.size()); ++i)
    if (sch.signals[i].oracle) oracle_.push_back(i);
  ni_ = static_cast<int>(sch.inputs.size());
  for (int i = 0; i < ni_; ++i) {
    limit_[i] = sch.inputs[i].limit == Limit::Torque ? ctl_.tau_max : ctl_.f_max;
    input_names_.emplace_back(sch.inputs[i].name);
  }
  for (const SignalInfo& si : sch.signals) signal_names_.emplace_back(si.name);
  estimate_name_ = sch.estimate;
  positions_ = plant.measured_positions();
  rates_ = plant.measured_rates();
  double z[kMaxDifferences];
  if (plant.difference_positions(Signals{}, z) > kMaxDifferences)
    throw std::invalid_argument("ControlStage: more differentiated positions than kMaxDifferences");
}

ControlData ControlStage::make_data() const {
  ControlData d;
  d.rng.seed(static_cast<uint64_t>(ctl_.seed));
  d.dxc.assign(nc_, 0.0);
  return d;
}

Signals ControlStage::withheld(Signals s) const {
  for (int i : oracle_) s[i] = std::numeric_limits<double>::quiet_NaN();  // not for a law that does not read them
  return s;
}

Inputs ControlStage::saturate(Inputs in) const {
  auto clip = [](double v, double lim) { return std::max(-lim, std::min(lim, v)); };
  for (int i = 0; i < ni_; ++i) in[i] = clip(in[i], limit_[i]);
  return in;
}

Inputs ControlStage::checked(const Inputs& in, const double* dxc, const Signals& s) const {
  // NaN, inf (and overflow) from a law are its own failure, not the solver's: name the output
  // fast path: a NaN or inf anywhere makes the sum non-finite (and so may an overflow, checked below)
  double sum = in.estimate;  // the entries past the plant's inputs are zero (or at worst send us below)
  for (int i = 0; i < kMaxInputs; ++i) sum += in[i];
  for (int i = 0; i < nc_; ++i) sum += dxc[i];
  if (std::isfinite(sum)) return in;
  // the law read measurements that had already diverged: the simulation, not the law, went wrong first
  std::string diverged;
  for (size_t i = 0; i < signal_names_.size() && diverged.empty(); ++i) {
    const double v = s[static_cast<int>(i)];
    if (std::find(oracle_.begin(), oracle_.end(), static_cast<int>(i)) == oracle_.end() &&
        !(std::abs(v) <= kBlowUpLimit)) {
      std::ostringstream m;
      m << "the measurements the law read had already diverged (" << signal_names_[i] << " = " << v << ", beyond "
        << kBlowUpLimit << ")";
      diverged = m.str();
    }
  }
  for (int i = 0; i <= ni_; ++i) {
    const double value = i < ni_ ? in[i] : in.estimate;
    const std::string& name = i < ni_ ? input_names_[i] : estimate_name_;
    if (!std::isfinite(value)) {
      std::ostringstream m;
      m << "the controller '" << law_->name() << "' returned " << name << " = " << value;
      throw ControllerOutputError(m.str(), name, value, diverged);
    }
  }
  for (int i = 0; i < nc_; ++i)
    if (!std::isfinite(dxc[i])) {
      std::ostringstream m;
      m << "the controller '" << law_->name() << "' returned the state rate dx[" << i << "] = " << dxc[i];
      throw ControllerOutputError(m.str(), "dx[" + std::to_string(i) + "]", dxc[i], diverged);
    }
  // finite one by one, but their sum overflowed: fine
  return in;
}

void ControlStage::track(double t, Signals& s) const {
  if (ref_.constant()) {  // the set-point: de = dtheta - 0 = dtheta
    for (int i = 0; i < nj_; ++i) {
      const Joint& j = joints_[i];
      s[j.error] = s[j.angle] - ref_.target(i);
      s[j.rate_error] = s[j.rate];
    }
    return;
  }
  double th_d[kMaxJoints], dth_d[kMaxJoints];
  ref_.at(t, th_d, dth_d);
  for (int i = 0; i < nj_; ++i) {
    const Joint& j = joints_[i];
    s[j.error] = s[j.angle] - th_d[i];
    s[j.rate_error] = s[j.rate] - dth_d[i];
  }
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
    in = checked(withhold_ ? law_->compute(withheld(s), xc, dxc) : law_->compute(s, xc, dxc), dxc, s);
  } else {
    // probing the sparsity of F at arbitrary states: a law that fails there (outside the region it is
    // meant for) depends, conservatively, on everything: NaN differs from every value
    try {
      in = withhold_ ? law_->compute(withheld(s), xc, dxc) : law_->compute(s, xc, dxc);
    } catch (const std::exception&) {
      const double nan = std::numeric_limits<double>::quiet_NaN();
      for (int i = 0; i < ni_; ++i) in[i] = nan;
      in.estimate = nan;
      for (int i = 0; i < nc_; ++i) dxc[i] = nan;
    }
  }
  if (d.external == External::Add)
    for (int i = 0; i < ni_; ++i) in[i] += d.ext[i];
  // the actuator limits act on what is held (a sample, inputs from outside); a law evaluated between
  // samples (before the first one) is not limited, and under continuous control the limits are
  // infinite anyway (configuration rule)
  return (sampled() && (d.holding || d.external != External::None)) ? saturate(in) : in;
}

void ControlStage::tangent(const ControlData& d, const Signals& s, const Inputs& in, Signals& ds, const double* xc,
                           const double* dx_dir, Inputs& din, double* d_rates, double* work) const {
  for (int i = 0; i < nj_; ++i) {  // e = theta - theta_d(t), de = dtheta - dtheta_d(t)
    const Joint& j = joints_[i];
    ds[j.error] = ds[j.angle];
    ds[j.rate_error] = ds[j.rate];
  }
  din = Inputs{};
  for (int i = 0; i < nc_; ++i) d_rates[i] = 0.0;
  if (d.external == External::Replace || d.holding) return;  // held inputs do not move with the state
  const Signals m = withhold_ ? withheld(s) : s, dm = withhold_ ? withheld(ds) : ds;
  if (!law_->tangent(m, xc, dm, dx_dir, din, d_rates)) numeric_tangent(m, xc, dm, dx_dir, din, d_rates, work);
  // inputs from outside are constant; the actuator limits (where they act) stop the inputs they clip
  for (int i = 0; i < ni_; ++i)
    if (clipped(d, in, i)) din[i] = 0.0;
}

void ControlStage::numeric_tangent(const Signals& m, const double* xc, const Signals& dm, const double* dx_dir,
                                   Inputs& du, double* d_rates, double* work) const {
  // the step: 2^-10 of the size of what moves (at least 1), over the direction's largest entry
  double size = 1.0, along = 0.0;
  for (int i = 0; i < kMaxSignals; ++i)
    if (std::isfinite(dm[i]) && dm[i] != 0.0) {
      along = std::max(along, std::abs(dm[i]));
      size = std::max(size, std::abs(m[i]));
    }
  for (int i = 0; i < nc_; ++i)
    if (dx_dir[i] != 0.0) {
      along = std::max(along, std::abs(dx_dir[i]));
      size = std::max(size, std::abs(xc[i]));
    }
  du = Inputs{};
  if (along == 0.0) return;
  double* xp = work;
  double* xm = work + nc_;
  double* rp = work + 2 * nc_;
  double* rm = work + 3 * nc_;
  const double h = std::ldexp(size, -10) / along;
  auto central = [&](double e, Inputs& out, double* rates) {
    Signals mp = m, mm = m;
    for (int i = 0; i < kMaxSignals; ++i) {
      mp[i] += e * dm[i];
      mm[i] -= e * dm[i];
    }
    for (int i = 0; i < nc_; ++i) {
      xp[i] = xc[i] + e * dx_dir[i];
      xm[i] = xc[i] - e * dx_dir[i];
    }
    const Inputs up = law_->compute(mp, xp, rp), um = law_->compute(mm, xm, rm);
    for (int i = 0; i < ni_; ++i) out[i] = (up[i] - um[i]) / (2.0 * e);
    out.estimate = (up.estimate - um.estimate) / (2.0 * e);
    for (int i = 0; i < nc_; ++i) rates[i] = (rp[i] - rm[i]) / (2.0 * e);
  };
  Inputs coarse;
  central(h, coarse, d_rates);
  double* fine_rates = work + 4 * nc_;
  central(0.5 * h, du, fine_rates);
  for (int i = 0; i < ni_; ++i) du[i] = (4.0 * du[i] - coarse[i]) / 3.0;
  du.estimate = (4.0 * du.estimate - coarse.estimate) / 3.0;
  for (int i = 0; i < nc_; ++i) d_rates[i] = (4.0 * fine_rates[i] - d_rates[i]) / 3.0;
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
  auto sd = [&c](Noise group) {
    switch (group) {
      case Noise::Angle: return c.noise_angle;
      case Noise::Rate: return c.noise_rate;
      case Noise::Deflection: return c.noise_deflection;
      case Noise::Velocity: return c.noise_velocity;
      case Noise::Curvature: return c.noise_curvature;
      case Noise::Shear: return c.noise_shear;
    }
    return 0.0;
  };
  Signals m = s;
  for (const Measured& x : positions_) m[x.signal] = noisy(s[x.signal], sd(x.noise));
  plant_.derive(m);
  next = d.history;
  if (c.velocity == "backward") {  // "measured or calculated by the backward difference"
    SampleHistory now;
    now.valid = true;
    plant_.difference_positions(m, now.z);
    if (!next.valid) next = now;
    plant_.rates_from_differences(m, now.z, next.z, T);
    next = now;
  } else {
    for (const Measured& x : rates_) m[x.signal] = noisy(s[x.signal], sd(x.noise));
  }
  track(t, m);  // errors against the reference at this instant, from the measured angles
  return m;     // the integral states and the oracle signals stay exact
}

double ControlStage::since_last_measure(const ControlData& d, long steps) const {
  // the period, exactly, between regular instants; the actual time otherwise (a forced sample, or the
  // first instant after one)
  if (d.last_measure < 0 || steps - d.last_measure == cstride_) return ctl_.period;
  return ctl_.period * double(steps - d.last_measure) / double(cstride_);
}

void ControlStage::sample(ControlData& d, double t, long steps, const Signals& s, double* xc) const {
  if (!due(d, steps)) return;
  const long phase = (steps - d.origin) % cstride_;  // (steps >= d.origin: a past count)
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
  const Inputs in = saturate(checked(law_->compute(m, xc, d.dxc.data()), d.dxc.data(), m));  // may throw
  d.history = next;  // committed only once the law has answered: a failed sample is taken again
  d.last_measure = d.last_sample = steps;
  d.force = false;
  d.held = in;
  // the controller state advances by forward Euler to the next instant
  const double until = (phase == 0 || law_->discrete()) ? ctl_.period
                                                        : ctl_.period * double(cstride_ - phase) / double(cstride_);
  for (int j = 0; j < nc_; ++j) xc[j] += until * d.dxc[j];
  d.holding = true;
  ++d.generation;
}

}  // namespace flexarm
