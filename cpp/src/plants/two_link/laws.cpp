// The two-link arm's built-in laws: docs/model.md §4 (plants/two_link/laws.hpp).
#include "flexarm/plants/two_link/laws.hpp"

#include <algorithm>
#include <cmath>

#include "flexarm/control/rbf.hpp"
#include "flexarm/core/errors.hpp"

namespace flexarm {
namespace two_link {

BoundaryLaw::BoundaryLaw(const Config& cfg) {
  const PlantParams& p = sections(cfg).plant;
  const ControllerParams& g = sections(cfg).controller;
  EI1_ = p.EI1;
  EI2_ = p.EI2;
  neg_k1_ = -g.k1;
  k2_ = g.k2;
  neg_k3_ = -g.k3;
  k4_ = g.k4;
  neg_k5_ = -g.k5;
  neg_k6_ = -g.k6;
  EI1_L1_ = p.EI1 / p.L1;
  EI2_L2_ = p.EI2 / p.L2;
  const double J = p.Jt1 + p.Jm2;
  Jm2EI1_J_ = p.Jm2 * p.EI1 / J;
  Jt1EI2_J_ = p.Jt1 * p.EI2 / J;
  Jt1L1_J_ = p.Jt1 * p.L1 / J;
}

Inputs BoundaryLaw::operator()(const Signals& m, double a_hat) const {
  const double c2 = m[S::cos2];
  Inputs in;
  in.estimate = a_hat;
  in[U::f2] = neg_k6_ * m[S::z2E_dot] - EI2_L2_ * m[S::u2ppL];  // (34)
  const double C = coupling_force(EI2_, m, in[U::f2]);  // EI2 b1' + b2', docs/model.md §8
  in[U::f1] = neg_k5_ * a_hat * m[S::z1E_dot] + C - EI1_L1_ * m[S::u1ppL] + EI2_L2_ * m[S::u2ppL] * c2 - EI2_ * m[S::u2ppp0] * c2;  // (33)
  in[U::tau1] = neg_k1_ * m[S::e1] - k2_ * m[S::de1] + EI2_ * m[S::u2pp0];  // (31)
  in[U::tau2] = neg_k3_ * m[S::e2] - k4_ * m[S::de2] - Jm2EI1_J_ * m[S::u1ppL] - Jt1EI2_J_ * m[S::u2ppL] + Jt1L1_J_ * in[U::f1] +
            EI2_ * m[S::u2pp0];  // (32)
  return in;
}

Inputs BoundaryLaw::tangent(const Signals& m, double a_hat, const Signals& dm, double da_hat) const {
  const double c2 = m[S::cos2], dc2 = dm[S::cos2];
  const double f2 = neg_k6_ * m[S::z2E_dot] - EI2_L2_ * m[S::u2ppL];
  Inputs d;
  d.estimate = da_hat;
  d[U::f2] = neg_k6_ * dm[S::z2E_dot] - EI2_L2_ * dm[S::u2ppL];
  const double dC = coupling_force_tangent(EI2_, m, dm, f2, d[U::f2]);
  d[U::f1] = neg_k5_ * (da_hat * m[S::z1E_dot] + a_hat * dm[S::z1E_dot]) + dC - EI1_L1_ * dm[S::u1ppL] +
             EI2_L2_ * (dm[S::u2ppL] * c2 + m[S::u2ppL] * dc2) - EI2_ * (dm[S::u2ppp0] * c2 + m[S::u2ppp0] * dc2);
  d[U::tau1] = neg_k1_ * dm[S::e1] - k2_ * dm[S::de1] + EI2_ * dm[S::u2pp0];
  d[U::tau2] = neg_k3_ * dm[S::e2] - k4_ * dm[S::de2] - Jm2EI1_J_ * dm[S::u1ppL] - Jt1EI2_J_ * dm[S::u2ppL] +
               Jt1L1_J_ * d[U::f1] + EI2_ * dm[S::u2pp0];
  return d;
}

namespace {


class RbfController final : public Controller {
 public:
  explicit RbfController(const Config& cfg)
      : s_(sections(cfg)), law_(cfg), net_(sections(cfg).controller.centers, sections(cfg).controller.sigma), phi_(net_.neurons()) {}
  std::string name() const override { return "rbf"; }
  bool reads_oracle() const override { return true; }  // (41) reads the true a(t)
  int state_size() const override { return net_.neurons(); }
  void initial_state(double* xc) const override {
    const auto& W0 = s_.controller.W0;
    for (int j = 0; j < net_.neurons(); ++j) xc[j] = W0[j];  // (83)
  }
  Inputs compute(const Signals& m, const double* W, double* dW) const override {
    const ControllerParams& g = s_.controller;
    const double p[6] = {m[S::e1], m[S::e2], m[S::de1], m[S::de2], m[S::u1E], m[S::u2E]};  // network input, (40)
    double* phi = phi_.data();
    const int K = net_.neurons();
    net_.basis(p, phi);
    double a_hat = 0.0;
    for (int j = 0; j < K; ++j) a_hat += W[j] * phi[j];  // (37)
    const double rate = g.alpha * (m[S::a] - a_hat) + g.beta * g.k5 * m[S::z1E_dot] * m[S::z1E_dot];  // (41), a_tilde = a - a_hat
    for (int j = 0; j < K; ++j) dW[j] = rate * phi[j];
    return law_(m, a_hat);
  }
  bool tangent(const Signals& m, const double* W, const Signals& dm, const double* dWdir, Inputs& du,
               double* d_rates) const override {
    const ControllerParams& g = s_.controller;
    const double p[6] = {m[S::e1], m[S::e2], m[S::de1], m[S::de2], m[S::u1E], m[S::u2E]};
    const double dp[6] = {dm[S::e1], dm[S::e2], dm[S::de1], dm[S::de2], dm[S::u1E], dm[S::u2E]};
    const int K = net_.neurons();
    double* phi = phi_.data();
    double* dphi = dphi_.data();
    net_.basis(p, phi);
    net_.basis_tangent(p, phi, dp, dphi);
    double a_hat = 0.0, da_hat = 0.0;
    for (int j = 0; j < K; ++j) {
      a_hat += W[j] * phi[j];
      da_hat += dWdir[j] * phi[j] + W[j] * dphi[j];
    }
    const double rate = g.alpha * (m[S::a] - a_hat) + g.beta * g.k5 * m[S::z1E_dot] * m[S::z1E_dot];
    const double drate = g.alpha * (dm[S::a] - da_hat) + g.beta * g.k5 * 2.0 * m[S::z1E_dot] * dm[S::z1E_dot];
    for (int j = 0; j < K; ++j) d_rates[j] = drate * phi[j] + rate * dphi[j];
    du = law_.tangent(m, a_hat, dm, da_hat);
    return true;
  }

 private:
  Sections s_;
  BoundaryLaw law_;
  RbfNetwork net_;
  mutable std::vector<double> phi_;  // scratch: one controller per simulator
  mutable std::vector<double> dphi_ = std::vector<double>(phi_.size());
};

class FixedEstimateController final : public Controller {
 public:
  explicit FixedEstimateController(const Config& cfg) : s_(sections(cfg)), law_(cfg) {}
  std::string name() const override { return "boundary"; }
  Inputs compute(const Signals& m, const double*, double*) const override {
    const PlantParams& p = s_.plant;
    const ControllerParams& g = s_.controller;
    const double s2 = m[S::sin2];
    const double a_hat = p.rho2 * p.L2 * s2 * s2 + g.m2_hat + g.mt_hat * s2 * s2;  // (17) with estimates
    return law_(m, a_hat);
  }
  bool tangent(const Signals& m, const double*, const Signals& dm, const double*, Inputs& du, double*) const override {
    const PlantParams& p = s_.plant;
    const ControllerParams& g = s_.controller;
    const double s2 = m[S::sin2];
    const double a_hat = p.rho2 * p.L2 * s2 * s2 + g.m2_hat + g.mt_hat * s2 * s2;
    du = law_.tangent(m, a_hat, dm, (p.rho2 * p.L2 + g.mt_hat) * 2.0 * s2 * dm[S::sin2]);
    return true;
  }

 private:
  Sections s_;
  BoundaryLaw law_;
};

// The boundary law with the structure of (17) and adapted masses, oracle-free (docs/model.md §4):
//   a_hat = rho2 L2 s^2 + m2_hat + mt_hat s^2,  s = sin(theta2),
//   d m2_hat/dt = gamma k5 z1E_dot^2 g(m2_hat; m2_max),  d mt_hat/dt = gamma k5 z1E_dot^2 s^2 g(mt_hat; mt_max),
// the gradient that cancels the a - a_hat terms of dV/dt for V + (m2 - m2_hat)^2/(2 gamma) +
// (mt - mt_hat)^2/(2 gamma); g is a smooth (C1) projection onto the upper bound over its last 2 %.
// adapt = "payload" adapts mt_hat only (m2_hat stays at controller.m2_hat).
double upper_projection(double m, double bound) {
  const double width = 0.02 * bound;
  const double s = std::min(1.0, std::max(0.0, (bound - m) / width));
  return s * s * (3.0 - 2.0 * s);
}
/// d upper_projection / dm.
double upper_projection_slope(double m, double bound) {
  const double width = 0.02 * bound, s = (bound - m) / width;
  return (s <= 0.0 || s >= 1.0) ? 0.0 : -6.0 * s * (1.0 - s) / width;
}

class AdaptiveController final : public Controller {
 public:
  explicit AdaptiveController(const Config& cfg) : s_(sections(cfg)), law_(cfg), both_(sections(cfg).controller.adapt == "both") {}
  std::string name() const override { return "adaptive"; }
  int state_size() const override { return both_ ? 2 : 1; }
  void initial_state(double* xc) const override {
    const ControllerParams& g = s_.controller;
    if (both_) {
      xc[0] = g.m2_hat;
      xc[1] = g.mt_hat;
    } else {
      xc[0] = g.mt_hat;
    }
  }
  Inputs compute(const Signals& m, const double* x, double* dx) const override {
    const PlantParams& p = s_.plant;
    const ControllerParams& g = s_.controller;
    const double s2 = m[S::sin2] * m[S::sin2];
    const double m2_hat = both_ ? x[0] : g.m2_hat, mt_hat = both_ ? x[1] : x[0];
    const double a_hat = p.rho2 * p.L2 * s2 + m2_hat + mt_hat * s2;
    const double drive = g.gamma * g.k5 * m[S::z1E_dot] * m[S::z1E_dot];
    if (both_) {
      dx[0] = drive * upper_projection(m2_hat, g.m2_max);
      dx[1] = drive * s2 * upper_projection(mt_hat, g.mt_max);
    } else {
      dx[0] = drive * s2 * upper_projection(mt_hat, g.mt_max);
    }
    return law_(m, a_hat);
  }
  bool tangent(const Signals& m, const double* x, const Signals& dm, const double* dx, Inputs& du,
               double* d_rates) const override {
    const PlantParams& p = s_.plant;
    const ControllerParams& g = s_.controller;
    const double s2 = m[S::sin2] * m[S::sin2], ds2 = 2.0 * m[S::sin2] * dm[S::sin2];
    const double m2_hat = both_ ? x[0] : g.m2_hat, mt_hat = both_ ? x[1] : x[0];
    const double dm2 = both_ ? dx[0] : 0.0, dmt = both_ ? dx[1] : dx[0];
    const double a_hat = p.rho2 * p.L2 * s2 + m2_hat + mt_hat * s2;
    const double da_hat = p.rho2 * p.L2 * ds2 + dm2 + dmt * s2 + mt_hat * ds2;
    const double drive = g.gamma * g.k5 * m[S::z1E_dot] * m[S::z1E_dot];
    const double ddrive = g.gamma * g.k5 * 2.0 * m[S::z1E_dot] * dm[S::z1E_dot];
    const double gt = upper_projection(mt_hat, g.mt_max), dgt = upper_projection_slope(mt_hat, g.mt_max) * dmt;
    const double rt = (ddrive * s2 + drive * ds2) * gt + drive * s2 * dgt;
    if (both_) {
      d_rates[0] = ddrive * upper_projection(m2_hat, g.m2_max) + drive * upper_projection_slope(m2_hat, g.m2_max) * dm2;
      d_rates[1] = rt;
    } else {
      d_rates[0] = rt;
    }
    du = law_.tangent(m, a_hat, dm, da_hat);
    return true;
  }

 private:
  Sections s_;
  BoundaryLaw law_;
  bool both_;
};

// The boundary law with a_hat from an online least-squares identification of (m2, mt), oracle-free
// (docs/model.md §4). The tip-1 balance of the plant, (12) on its half cell,
//   d/dt[(a + M + mu) z1E_dot] = F,   F = EI1 u1'''(L1) + f1 - C,   a = rho2 L2 s^2 + m2 + mt s^2,
// with M = rho1 h1/2 and mu = rho2 h2/2 cos^2(theta2) the known masses of the tip cells, is linear in
// theta = (m2, mt): y = (phi.theta + a0) z1E_dot, phi = (1, s^2), a0 = rho2 L2 s^2 + M + mu.
// Filtered by lambda/(s + lambda) it needs no acceleration: with q = phi z1E_dot, r = a0 z1E_dot,
//   q_f' = lambda (q - q_f),  r_f' = lambda (r - r_f),  G' = F - lambda G,
// the regression psi.theta = z with psi = q - q_f, z = G - (r - r_f) holds exactly from a start at rest
// (all filter states zero). Least squares with covariance P, normalised so that no estimate moves
// faster than nu (id_rate), with covariance resetting at rate kappa (id_forget):
//   theta_hat' = P psi eps / n^2,  P' = kappa (p0 I - P) - P psi psi^T P / n^2,
//   eps = z - psi.theta_hat,  n^2 = 1 + psi^T P psi / nu.
// State (9): q_f (2), r_f, G, theta_hat (2), P / p0 (entries 00, 01, 11; it starts at the identity).
// The estimates enter a_hat through a C1 clamp to [m2_min, m2_max] and [0, mt_max], so a_hat stays
// positive whatever the transient.
double smooth_clamp(double x, double lo, double hi) {
  const double w = 0.02 * (hi - lo);
  if (x <= lo - w) return lo;
  if (x < lo + w) return lo + (x - lo + w) * (x - lo + w) / (4.0 * w);
  if (x <= hi - w) return x;
  if (x < hi + w) return hi - (hi + w - x) * (hi + w - x) / (4.0 * w);
  return hi;
}
/// d smooth_clamp / dx.
double smooth_clamp_slope(double x, double lo, double hi) {
  const double w = 0.02 * (hi - lo);
  if (x <= lo - w) return 0.0;
  if (x < lo + w) return (x - lo + w) / (2.0 * w);
  if (x <= hi - w) return 1.0;
  if (x < hi + w) return (hi + w - x) / (2.0 * w);
  return 0.0;
}

class IdentifierController final : public Controller {
 public:
  explicit IdentifierController(const Config& cfg)
      : s_(sections(cfg)), law_(cfg), M1_(0.5 * sections(cfg).plant.rho1 * sections(cfg).plant.L1 / cells1(cfg)),
        h2_(sections(cfg).plant.L2 / cells2(cfg)) {}
  std::string name() const override { return "identifier"; }
  int state_size() const override { return 9; }
  void initial_state(double* x) const override {
    const ControllerParams& g = s_.controller;
    for (int i = 0; i < 4; ++i) x[i] = 0.0;  // filters: a start at rest
    x[4] = g.m2_hat;
    x[5] = g.mt_hat;
    x[6] = 1.0;  // P / p0
    x[7] = 0.0;
    x[8] = 1.0;
  }
  Inputs compute(const Signals& m, const double* x, double* dx) const override {
    const PlantParams& p = s_.plant;
    const ControllerParams& g = s_.controller;
    const double s2 = m[S::sin2] * m[S::sin2], v = m[S::z1E_dot], lam = g.id_lambda;
    const double m2_hat = smooth_clamp(x[4], g.m2_min, g.m2_max);
    const double mt_hat = smooth_clamp(x[5], 0.0, g.mt_max);
    const Inputs in = law_(m, p.rho2 * p.L2 * s2 + m2_hat + mt_hat * s2);
    const double F = p.EI1 * m[S::u1pppL] + in[U::f1] - coupling_force(p.EI2, m, in[U::f2]);
    const double a0 = p.rho2 * p.L2 * s2 + M1_ + 0.5 * p.rho2 * h2_ * m[S::cos2] * m[S::cos2];
    const double psi0 = v - x[0], psi1 = s2 * v - x[1];
    const double z = x[3] - (a0 * v - x[2]);
    const double p0 = g.id_p0, P00 = p0 * x[6], P01 = p0 * x[7], P11 = p0 * x[8];
    const double Pp0 = P00 * psi0 + P01 * psi1, Pp1 = P01 * psi0 + P11 * psi1;  // P psi
    const double inv_n2 = 1.0 / (1.0 + (psi0 * Pp0 + psi1 * Pp1) / g.id_rate);
    const double eps = z - psi0 * x[4] - psi1 * x[5];
    dx[0] = lam * (v - x[0]);
    dx[1] = lam * (s2 * v - x[1]);
    dx[2] = lam * (a0 * v - x[2]);
    dx[3] = F - lam * x[3];
    dx[4] = Pp0 * eps * inv_n2;
    dx[5] = Pp1 * eps * inv_n2;
    const double k = g.id_forget;
    dx[6] = k * (1.0 - x[6]) - Pp0 * Pp0 * inv_n2 / p0;
    dx[7] = -k * x[7] - Pp0 * Pp1 * inv_n2 / p0;
    dx[8] = k * (1.0 - x[8]) - Pp1 * Pp1 * inv_n2 / p0;
    return in;
  }
  bool tangent(const Signals& m, const double* x, const Signals& dm, const double* dx, Inputs& du,
               double* r) const override {
    // compute(), line by line, with d for the directional derivative
    const PlantParams& p = s_.plant;
    const ControllerParams& g = s_.controller;
    const double s2 = m[S::sin2] * m[S::sin2], v = m[S::z1E_dot], lam = g.id_lambda;
    const double ds2 = 2.0 * m[S::sin2] * dm[S::sin2], dv = dm[S::z1E_dot];
    const double m2_hat = smooth_clamp(x[4], g.m2_min, g.m2_max), mt_hat = smooth_clamp(x[5], 0.0, g.mt_max);
    const double dm2 = smooth_clamp_slope(x[4], g.m2_min, g.m2_max) * dx[4];
    const double dmt = smooth_clamp_slope(x[5], 0.0, g.mt_max) * dx[5];
    const double a_hat = p.rho2 * p.L2 * s2 + m2_hat + mt_hat * s2;
    const Inputs in = law_(m, a_hat);
    du = law_.tangent(m, a_hat, dm, p.rho2 * p.L2 * ds2 + dm2 + dmt * s2 + mt_hat * ds2);
    const double dF = p.EI1 * dm[S::u1pppL] + du[U::f1] - coupling_force_tangent(p.EI2, m, dm, in[U::f2], du[U::f2]);
    const double a0 = p.rho2 * p.L2 * s2 + M1_ + 0.5 * p.rho2 * h2_ * m[S::cos2] * m[S::cos2];
    const double da0 = p.rho2 * p.L2 * ds2 + p.rho2 * h2_ * m[S::cos2] * dm[S::cos2];
    const double psi0 = v - x[0], psi1 = s2 * v - x[1];
    const double dpsi0 = dv - dx[0], dpsi1 = ds2 * v + s2 * dv - dx[1];
    const double z = x[3] - (a0 * v - x[2]), dz = dx[3] - (da0 * v + a0 * dv - dx[2]);
    const double p0 = g.id_p0, P00 = p0 * x[6], P01 = p0 * x[7], P11 = p0 * x[8];
    const double dP00 = p0 * dx[6], dP01 = p0 * dx[7], dP11 = p0 * dx[8];
    const double Pp0 = P00 * psi0 + P01 * psi1, Pp1 = P01 * psi0 + P11 * psi1;
    const double dPp0 = dP00 * psi0 + P00 * dpsi0 + dP01 * psi1 + P01 * dpsi1;
    const double dPp1 = dP01 * psi0 + P01 * dpsi0 + dP11 * psi1 + P11 * dpsi1;
    const double inv_n2 = 1.0 / (1.0 + (psi0 * Pp0 + psi1 * Pp1) / g.id_rate);
    const double dinv_n2 = -inv_n2 * inv_n2 * (dpsi0 * Pp0 + psi0 * dPp0 + dpsi1 * Pp1 + psi1 * dPp1) / g.id_rate;
    const double eps = z - psi0 * x[4] - psi1 * x[5];
    const double deps = dz - dpsi0 * x[4] - psi0 * dx[4] - dpsi1 * x[5] - psi1 * dx[5];
    r[0] = lam * (dv - dx[0]);
    r[1] = lam * (ds2 * v + s2 * dv - dx[1]);
    r[2] = lam * (da0 * v + a0 * dv - dx[2]);
    r[3] = dF - lam * dx[3];
    r[4] = (dPp0 * eps + Pp0 * deps) * inv_n2 + Pp0 * eps * dinv_n2;
    r[5] = (dPp1 * eps + Pp1 * deps) * inv_n2 + Pp1 * eps * dinv_n2;
    const double k = g.id_forget;
    r[6] = -k * dx[6] - (2.0 * Pp0 * dPp0 * inv_n2 + Pp0 * Pp0 * dinv_n2) / p0;
    r[7] = -k * dx[7] - ((dPp0 * Pp1 + Pp0 * dPp1) * inv_n2 + Pp0 * Pp1 * dinv_n2) / p0;
    r[8] = -k * dx[8] - (2.0 * Pp1 * dPp1 * inv_n2 + Pp1 * Pp1 * dinv_n2) / p0;
    return true;
  }

 private:
  Sections s_;
  BoundaryLaw law_;
  double M1_, h2_;  // link 1's tip half cell, link 2's cell width
};

class PdController final : public Controller {
 public:
  explicit PdController(const Config& cfg) : s_(sections(cfg)) {}
  std::string name() const override { return "pd"; }
  Inputs compute(const Signals& m, const double*, double*) const override {
    const ControllerParams& g = s_.controller;
    Inputs in;
    in[U::tau1] = -g.k1 * m[S::e1] - g.k2 * m[S::de1];
    in[U::tau2] = -g.k3 * m[S::e2] - g.k4 * m[S::de2];
    return in;
  }
  bool tangent(const Signals&, const double*, const Signals& dm, const double*, Inputs& du, double*) const override {
    const ControllerParams& g = s_.controller;
    du = Inputs{};
    du[U::tau1] = -g.k1 * dm[S::e1] - g.k2 * dm[S::de1];
    du[U::tau2] = -g.k3 * dm[S::e2] - g.k4 * dm[S::de2];
    return true;
  }

 private:
  Sections s_;
};


}  // namespace

std::vector<LawInfo> laws() {
  auto only = [](const char* name, const char* description, auto make) {
    return LawInfo{name, description, {"two_link"}, make};
  };
  return {
      only("rbf", "boundary law (31)-(34) with the RBF estimate (35)-(41), which reads the true a(t)",
           [](const Config& c) { return std::unique_ptr<Controller>(new RbfController(c)); }),
      only("boundary", "boundary law (31)-(34) with the fixed estimate of (17) from m2_hat, mt_hat",
           [](const Config& c) { return std::unique_ptr<Controller>(new FixedEstimateController(c)); }),
      only("adaptive", "boundary law (31)-(34) with m2_hat, mt_hat adapted by the Lyapunov gradient, oracle-free",
           [](const Config& c) { return std::unique_ptr<Controller>(new AdaptiveController(c)); }),
      only("identifier", "boundary law (31)-(34) with m2_hat, mt_hat from least squares on the tip-1 balance, oracle-free",
           [](const Config& c) { return std::unique_ptr<Controller>(new IdentifierController(c)); }),
      only("pd", "joint PD only: tau_i = -k e_i - k de_i, f1 = f2 = 0",
           [](const Config& c) { return std::unique_ptr<Controller>(new PdController(c)); }),
  };
}

}  // namespace two_link
}  // namespace flexarm
