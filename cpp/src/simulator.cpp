#include "flexarm/simulator.hpp"

#include <chrono>
#include <cmath>
#include <sstream>

#include "flexarm/errors.hpp"

namespace flexarm {

Simulator::Simulator(const Config& cfg, bool check_stability, NewtonSolver solver)
    : sys_(cfg), dt_(cfg.time.dt), stride_(cfg.record_stride()), y_(sys_.initial_state()) {
  setup(check_stability, solver);
}

Simulator::Simulator(const Config& cfg, std::unique_ptr<Controller> controller, bool check_stability,
                     NewtonSolver solver)
    : sys_(cfg, std::move(controller)), dt_(cfg.time.dt), stride_(cfg.record_stride()), y_(sys_.initial_state()) {
  setup(check_stability, solver);
}

void Simulator::setup(bool check_stability, NewtonSolver solver) {
  const Config& cfg = config();
  cstride_ = cfg.control_stride();
  rng_.seed(static_cast<uint64_t>(cfg.control.seed));
  dxc_.assign(layout().nc, 0.0);
  if (cfg.time.integrator == "explicit") {
    if (check_stability) {
      // the step itself is tested (one eigensolve); the limit is computed only for the message
      ExplicitStability st(sys_, sys_.initial_state());
      if (!st.stable(dt_)) {
        const double lim = limit_ = st.limit();
        std::ostringstream m;
        m.precision(4);
        if (dt_ > lim)
          m << "time.dt = " << dt_ << " s is above the explicit scheme's stability limit " << lim
            << " s for this grid and these gains: use time.dt <= " << lim
            << " s, or time.integrator = 'trapezoidal' (no step-size limit)";
        else  // an unstable step below the bracketed limit: the stable set is not an interval here
          m << "time.dt = " << dt_ << " s is unstable for the explicit scheme (spectral radius "
            << st.radius(dt_) << " of its one-step amplification matrix), although dt = " << lim
            << " s is stable: use another time.dt, or time.integrator = 'trapezoidal'";
        throw ConfigError(m.str());
      }
    }
    integ_ = std::make_unique<ExplicitIntegrator>(sys_);
  } else {
    integ_ = std::make_unique<TrapezoidalIntegrator>(sys_, cfg.time.newton_tol, solver);
  }
}

double Simulator::stability_limit() {
  if (limit_ < 0) limit_ = explicit_stability_limit(sys_, sys_.initial_state());
  return limit_;
}

long Simulator::steps_for(double duration) const {
  if (!(duration >= 0) || !std::isfinite(duration))
    throw ConfigError("duration = " + std::to_string(duration) + " is out of range: expected a finite number >= 0 s");
  return static_cast<long>(std::ceil(duration / dt_ - 1e-9));
}

long Simulator::records_for(long n) const {
  return (steps_ + n) / stride_ - steps_ / stride_ + (steps_ == 0 ? 1 : 0);
}

Recording Simulator::make_recording(long rows) const {
  const Layout& L = layout();
  Recording r;
  r.capacity = rows;
  for (auto [name, width] : {std::pair<const char*, int>{"t", 1}, {"theta", 2}, {"dtheta", 2}, {"u1", L.N1 + 1},
                             {"u2", L.N2 + 1}, {"tip", 2}, {"tip_velocity", 2}, {"tau", 2}, {"f", 2}, {"a", 1},
                             {"a_hat", 1}, {"W", L.nc}, {"b", 2}, {"V", 1}}) {
    r.fields.push_back({name, width, std::vector<double>(static_cast<size_t>(rows) * width, 0.0)});
  }
  return r;
}

void Simulator::record(Recording& out) {
  if (out.rows >= out.capacity) throw std::length_error("recording is full");
  const Layout& L = layout();
  Signals s;
  const Inputs in = sys_.inputs(time(), y_.data(), s);
  const long r = out.rows;
  auto put = [&](size_t k, std::initializer_list<double> vals) {
    auto& f = out.fields[k];
    int i = 0;
    for (double v : vals) f.data[r * f.width + i++] = v;
  };
  put(0, {time()});
  put(1, {s.theta1, s.theta2});
  put(2, {s.dtheta1, s.dtheta2});
  sys_.model().deflection(y_.data(), 1, out.fields[3].data.data() + r * (L.N1 + 1));
  sys_.model().deflection(y_.data(), 2, out.fields[4].data.data() + r * (L.N2 + 1));
  put(5, {s.u1E, s.u2E});
  put(6, {s.z1E_dot, s.z2E_dot});
  put(7, {in.tau1, in.tau2});
  put(8, {in.f1, in.f2});
  put(9, {s.a});
  put(10, {in.a_hat});
  for (int j = 0; j < L.nc; ++j) out.fields[11].data[r * L.nc + j] = y_[L.ctrl + j];
  put(12, {s.b1, s.b2});
  put(13, {sys_.lyapunov(time(), y_.data())});
  ++out.rows;
}

Signals Simulator::measure(const Signals& s) {
  const ControlParams& c = config().control;
  const PlantParams& p = config().plant;
  std::normal_distribution<double> normal(0.0, 1.0);
  auto noisy = [&](double v, double sd) { return sd > 0 ? v + sd * normal(rng_) : v; };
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
  if (c.velocity == "backward") {  // "measured or calculated by the backward difference"
    const double T = c.period;
    const double z1 = p.L1 * m.theta1 + m.u1E;               // z1(L1) of (5), up to its rigid offset
    const double w2 = p.L2 * (m.theta1 + m.theta2) + m.u2E;  // the local part of z2(L2), (6)
    if (!have_prev_) { prev_th_[0] = m.theta1; prev_th_[1] = m.theta2; prev_z1_ = z1; prev_w2_ = w2; have_prev_ = true; }
    m.dtheta1 = (m.theta1 - prev_th_[0]) / T;
    m.dtheta2 = (m.theta2 - prev_th_[1]) / T;
    m.z1E_dot = (z1 - prev_z1_) / T;
    m.z2E_dot = (w2 - prev_w2_) / T + m.z1E_dot * m.cos2;
    prev_th_[0] = m.theta1; prev_th_[1] = m.theta2; prev_z1_ = z1; prev_w2_ = w2;
  } else {
    m.dtheta1 = noisy(s.dtheta1, c.noise_rate);
    m.dtheta2 = noisy(s.dtheta2, c.noise_rate);
    m.z1E_dot = noisy(s.z1E_dot, c.noise_velocity);
    m.z2E_dot = noisy(s.z2E_dot, c.noise_velocity);
  }
  // errors against the reference at this instant
  double th_d[2], dth_d[2];
  sys_.model().reference(time(), th_d, dth_d);
  m.e1 = m.theta1 - th_d[0];
  m.e2 = m.theta2 - th_d[1];
  m.de1 = m.dtheta1 - dth_d[0];
  m.de2 = m.dtheta2 - dth_d[1];
  return m;  // b1, b2, I and the oracle a(t) stay exact
}

void Simulator::sample() {
  if (cstride_ <= 0 || steps_ % cstride_ != 0 || last_sample_ == steps_) return;
  const Layout& L = layout();
  Signals s;
  sys_.model().signals(time(), y_.data(), s);
  const Signals m = measure(s);
  const Inputs in = sys_.saturate(sys_.controller_mut().compute(m, y_.data() + L.ctrl, dxc_.data()));
  const double T = config().control.period;
  for (int j = 0; j < L.nc; ++j) y_[L.ctrl + j] += T * dxc_[j];  // the controller state, sampled
  sys_.hold(in);
  last_sample_ = steps_;
}

void Simulator::check_state() {
  // fast path, vectorised: a NaN propagates to the maximum and fails the comparison, as inf does
  if (y_.size() == 0 || y_.cwiseAbs().maxCoeff<Eigen::PropagateNaN>() <= kBlowUpLimit) return;
  for (int i = 0; i < y_.size(); ++i) {
    const double v = y_[i];
    if (!std::isfinite(v) || std::abs(v) > kBlowUpLimit) {
      std::ostringstream m;
      m << "state " << (std::isfinite(v) ? "exploded" : "became non-finite") << " at t = " << time()
        << " s (step " << steps_ << "): component " << layout().component_name(i) << " = " << v;
      if (std::isfinite(v)) m << " (|value| > " << kBlowUpLimit << ")";
      throw NumericalInstability(m.str(), time(), steps_, layout().component_name(i), v);
    }
  }
}

void Simulator::advance(long n, const RunHooks& hooks, Recording* rec) {
  using clock = std::chrono::steady_clock;
  auto last_poll = clock::now();
  const bool poll = hooks.interrupted || hooks.progress;
  if (n > 0) check_state();  // a state written from outside is reported as itself, not as a solver failure
  for (long k = 0; k < n; ++k) {
    sample();  // due at the first step of a call (e.g. after set_state), else done at the end of the last step
    integ_->step(sys_, y_, dt_, time(), steps_);
    ++steps_;
    check_state();
    sample();  // at a sample instant, the new inputs are held (and recorded) from now on
    if (rec && steps_ % stride_ == 0) record(*rec);
    if (poll && (k & 63) == 63) {
      const auto now = clock::now();
      if (std::chrono::duration<double>(now - last_poll).count() >= hooks.poll_seconds) {
        last_poll = now;
        if (hooks.progress) hooks.progress(double(k + 1) / double(n));
        if (hooks.interrupted && hooks.interrupted()) throw Interrupted();
      }
    }
  }
  if (hooks.progress) hooks.progress(1.0);
}

void Simulator::step(long n, const RunHooks& hooks) { advance(n, hooks, nullptr); }

void Simulator::run(double duration, Recording& out, const RunHooks& hooks) {
  const long n = steps_for(duration);
  if (out.capacity - out.rows < records_for(n)) throw std::length_error("recording too small for this run");
  check_state();
  sample();  // the inputs recorded at the start are the held ones
  if (steps_ == 0) record(out);
  advance(n, hooks, &out);
}

}  // namespace flexarm
