// The single link's built-in laws: docs/plants.md (plants/single_link/laws.hpp).
#include "flexarm/plants/single_link/laws.hpp"

#include <algorithm>
#include <cmath>
#include <memory>

#include "flexarm/plants/single_link/plant.hpp"

namespace flexarm {
namespace single_link {
namespace {

/// 0 at s <= 0, 1 at s >= 1, the smoothstep s^2 (3 - 2 s) between.
double fade(double s) {
  s = std::min(1.0, std::max(0.0, s));
  return s * s * (3.0 - 2.0 * s);
}
/// d fade / ds.
double fade_slope(double s) { return (s <= 0.0 || s >= 1.0) ? 0.0 : 6.0 * s * (1.0 - s); }

/// Hub PD with tip velocity feedback F = -ks y_t(L) (ks = 0: the hub PD alone).
class ClassicalLaw final : public Controller {
 public:
  ClassicalLaw(const Config& cfg, bool tip) : g_(sections(cfg).controller), tip_(tip) {}
  std::string name() const override { return tip_ ? "classical" : "pd"; }
  Inputs compute(const Signals& m, const double*, double*) const override {
    Inputs in;
    in[U::tau] = -g_.kp * m[S::e] - g_.kd * m[S::de];
    in[U::f] = tip_ ? -g_.ks * m[S::yL_dot] : 0.0;
    return in;
  }
  bool tangent(const Signals&, const double*, const Signals& dm, const double*, Inputs& du, double*) const override {
    du = Inputs{};
    du[U::tau] = -g_.kp * dm[S::e] - g_.kd * dm[S::de];
    du[U::f] = tip_ ? -g_.ks * dm[S::yL_dot] : 0.0;
    return true;
  }

 private:
  ControllerParams g_;
  bool tip_;
};

/// The hub PD and the mass-normalised tip damping F = -ka m_hat y_t(L); m_hat from the tip balance
/// (mt + rho h/2) y_tt(L) = EI w'''(L) + F (the tip node carries the payload and half a cell of link, whose
/// mass the law knows) filtered by lam / (s + lam): with vf the filtered tip velocity and zf the filtered
/// force (the force that acts: within control.f_max), phi = lam (y_t(L) - vf) is the filtered acceleration
/// and zf = (mt + rho h/2) phi; the estimate follows m_hat' = -gamma phi ((m_hat + rho h/2) phi - zf) /
/// (mu + phi^2), held in [m_min, m_max] by a smooth projection. State: [vf, zf, m_hat].
class AdaptiveLaw final : public Controller {
 public:
  explicit AdaptiveLaw(const Config& cfg)
      : g_(sections(cfg).controller), EI_(sections(cfg).plant.EI),
        half_cell_(0.5 * sections(cfg).plant.rho * sections(cfg).plant.L / cells(cfg)), f_max_(cfg.control.f_max) {}
  std::string name() const override { return "adaptive"; }
  int state_size() const override { return 3; }
  void initial_state(double* x) const override {
    x[0] = 0.0;
    x[1] = 0.0;
    x[2] = g_.m_hat;
  }
  Inputs compute(const Signals& m, const double* x, double* dx) const override {
    const double m_hat = x[2];
    Inputs in;
    in.estimate = m_hat;
    in[U::tau] = -g_.kp * m[S::e] - g_.kd * m[S::de];
    in[U::f] = -g_.ka * m_hat * m[S::yL_dot];
    const double f_acting = std::min(f_max_, std::max(-f_max_, in[U::f]));  // the actuator's limit
    const double phi = g_.lam * (m[S::yL_dot] - x[0]);
    dx[0] = phi;
    dx[1] = g_.lam * (EI_ * m[S::wpppL] + f_acting - x[1]);
    const double rate = -g_.gamma * phi * ((m_hat + half_cell_) * phi - x[1]) / (g_.mu + phi * phi);
    // a smooth (C1) projection: towards a bound the rate fades out over the last 2 % of the range, so
    // that the estimate reaches a bound without crossing it and the implicit step stays smooth
    const double width = 0.02 * (g_.m_max - g_.m_min);
    dx[2] = rate * (rate < 0.0 ? fade((m_hat - g_.m_min) / width) : fade((g_.m_max - m_hat) / width));
    return in;
  }
  bool tangent(const Signals& m, const double* x, const Signals& dm, const double* dx, Inputs& du,
               double* r) const override {
    const double m_hat = x[2], dm_hat = dx[2];
    du = Inputs{};
    du.estimate = dm_hat;
    du[U::tau] = -g_.kp * dm[S::e] - g_.kd * dm[S::de];
    const double f = -g_.ka * m_hat * m[S::yL_dot];
    du[U::f] = -g_.ka * (dm_hat * m[S::yL_dot] + m_hat * dm[S::yL_dot]);
    const double df_acting = std::abs(f) < f_max_ ? du[U::f] : 0.0;
    const double phi = g_.lam * (m[S::yL_dot] - x[0]), dphi = g_.lam * (dm[S::yL_dot] - dx[0]);
    r[0] = dphi;
    r[1] = g_.lam * (EI_ * dm[S::wpppL] + df_acting - dx[1]);
    const double num = (m_hat + half_cell_) * phi * phi - phi * x[1], den = g_.mu + phi * phi;
    const double dnum = dm_hat * phi * phi + 2.0 * (m_hat + half_cell_) * phi * dphi - dphi * x[1] - phi * dx[1];
    const double rate = -g_.gamma * num / den;
    const double drate = -g_.gamma * (dnum * den - num * 2.0 * phi * dphi) / (den * den);
    const double width = 0.02 * (g_.m_max - g_.m_min);
    if (rate < 0.0) {
      const double s = (m_hat - g_.m_min) / width;
      r[2] = drate * fade(s) + rate * fade_slope(s) * dm_hat / width;
    } else {
      const double s = (g_.m_max - m_hat) / width;
      r[2] = drate * fade(s) - rate * fade_slope(s) * dm_hat / width;
    }
    return true;
  }

 private:
  ControllerParams g_;
  double EI_, half_cell_, f_max_;
};

}  // namespace

std::vector<LawInfo> laws() {
  auto only = [](const char* name, const char* description, auto make) {
    return LawInfo{name, description, {"single_link"}, make};
  };
  return {
      only("classical", "hub PD and tip velocity feedback: tau = -kp e - kd de, f = -ks y_t(L) (energy-based)",
           [](const Config& c) { return std::unique_ptr<Controller>(new ClassicalLaw(c, true)); }),
      only("pd", "hub PD only: tau = -kp e - kd de, f = 0",
           [](const Config& c) { return std::unique_ptr<Controller>(new ClassicalLaw(c, false)); }),
      only("adaptive", "hub PD and f = -ka m_hat y_t(L), m_hat estimated from the tip balance, oracle-free",
           [](const Config& c) { return std::unique_ptr<Controller>(new AdaptiveLaw(c)); }),
  };
}

}  // namespace single_link
}  // namespace flexarm
