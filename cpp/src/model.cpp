// Plant model on the finite-difference grid: docs/model.md §2, §3, §5.
#include "flexarm/model.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>

#include "flexarm/errors.hpp"

namespace flexarm {

Layout::Layout(int N1_, int N2_, bool rotary_, int nc_) : N1(N1_), N2(N2_), rotary(rotary_), nc(nc_) {
  theta = 0;
  u1 = 2;
  u2 = 2 + N1;
  psi = rotary ? 2 + N1 + N2 : -1;
  npos = 2 + N1 + N2 + (rotary ? 2 : 0);
  rate = npos;
  integ = 2 * npos;
  ctrl = 2 * npos + 2;
  n = ctrl + nc;
}

std::string Layout::component_name(int i) const {
  if (i < 0 || i >= n) return "?";
  if (i >= ctrl) return "W[" + std::to_string(i - ctrl) + "]";
  if (i >= integ) return i == integ ? "I1" : "I2";
  const bool is_rate = i >= rate;
  const int q = is_rate ? i - rate : i;
  const std::string d = is_rate ? "d" : "";
  if (q < 2) return d + (q == 0 ? "theta1" : "theta2");
  if (q < u2) return d + "u1[" + std::to_string(q - u1 + 1) + "]";
  if (q < u2 + N2) return d + "u2[" + std::to_string(q - u2 + 1) + "]";
  return d + (q == psi ? "psi1" : "psi2");
}

namespace {

// Deflection of a link at node j = -1 .. N+1 with the clamp ghost u_{-1} = u_1 and the tip ghost
// (free: u_{N+1} = 2u_N - u_{N-1}; rotary: u_{N+1} = u_{N-1} + 2 h psi), docs/model.md §5.
struct LinkView {
  const double* u;  // u[j-1] = node j, j = 1..N
  int N;
  double h;
  bool rotary;
  double psi;
  double node(int j) const {
    if (j == 0) return 0.0;
    if (j == -1) return u[0];
    if (j <= N) return u[j - 1];
    return tip_ghost();
  }
  double tip_ghost() const {  // node N + 1 (N >= 2)
    const double um = u[N - 2];
    return rotary ? um + 2.0 * h * psi : 2.0 * u[N - 1] - um;
  }
  double kappa(int j) const { return (node(j + 1) - 2.0 * node(j) + node(j - 1)) / (h * h); }
};

// The trapezoid rule's weight of node j of 0..N: V's strain weights and the lumped masses over rho (rho h
// inside, rho h/2 at both ends: link 2's root half cell rides on link 1's tip, docs/model.md §5).
inline double trapezoid_weight(int j, int N, double h) { return (j == 0 || j == N) ? 0.5 * h : h; }

LinkView link_view(const Layout& L, const double* y, int link, double h) {
  const bool rot = L.rotary;
  if (link == 1) return {y + L.u1, L.N1, h, rot, rot ? y[L.psi] : 0.0};
  return {y + L.u2, L.N2, h, rot, rot ? y[L.psi + 1] : 0.0};
}

}  // namespace

Model::Model(const Config& cfg, int nc) : p_(cfg.plant) {
  cfg.validate();
  const int N1 = cfg.N1(), N2 = cfg.N2();
  lay_ = Layout(N1, N2, p_.tip_moment == "rotary", nc);
  h1_ = p_.L1 / N1;
  h2_ = p_.L2 / N2;
  x1_.resize(N1 + 1);
  x2_.resize(N2 + 1);
  for (int j = 0; j <= N1; ++j) x1_[j] = j * h1_;
  for (int j = 0; j <= N2; ++j) x2_[j] = j * h2_;
  // the loads' shapes at the nodes: linear between the [x/L, factor] pairs, the end factors beyond
  auto shape_at = [](const std::vector<std::vector<double>>& sh, double xi) {
    if (sh.empty()) return 1.0;
    if (xi <= sh.front()[0]) return sh.front()[1];
    if (xi >= sh.back()[0]) return sh.back()[1];
    size_t i = 1;
    while (sh[i][0] < xi) ++i;
    const double s = (xi - sh[i - 1][0]) / (sh[i][0] - sh[i - 1][0]);
    return sh[i - 1][1] + s * (sh[i][1] - sh[i - 1][1]);
  };
  shape1_.resize(N1 + 1);
  shape2_.resize(N2 + 1);
  for (int j = 0; j <= N1; ++j) shape1_[j] = shape_at(cfg.disturbance.q1.shape, static_cast<double>(j) / N1);
  for (int j = 0; j <= N2; ++j) shape2_[j] = shape_at(cfg.disturbance.q2.shape, static_cast<double>(j) / N2);
  const PlantParams& p = p_;
  k_.c1 = p.EI1 / (p.rho1 * h1_ * h1_);
  k_.g1 = p.cv1 / p.rho1;
  k_.c2 = p.EI2 / (p.rho2 * h2_ * h2_);
  k_.g2 = p.cv2 / p.rho2;
  k_.Jm2EI1 = p.Jm2 * p.EI1;
  k_.Jt1EI2 = p.Jt1 * p.EI2;
  k_.Jt1L1 = p.Jt1 * p.L1;
  k_.J = p.Jt1 + p.Jm2;
  k_.Jt1Jm2 = p.Jt1 * p.Jm2;
  k_.half_rho1h1 = 0.5 * p.rho1 * h1_;
  k_.half_rho2h2 = 0.5 * p.rho2 * h2_;
  k_.neg_rho2h2 = -p.rho2 * h2_;
  k_.half_cv1h1 = 0.5 * p.cv1 * h1_;
  k_.half_cv2h2 = 0.5 * p.cv2 * h2_;
  k_.rho2L2 = p.rho2 * p.L2;
  loaded2_ = p_.L2 - 0.5 * h2_;  // uniform: link 2's nodes 1..N carry L2 - h2/2
  if (!cfg.disturbance.q2.shape.empty()) {
    loaded2_ = 0.0;
    for (int j = 1; j <= N2; ++j) loaded2_ += trapezoid_weight(j, N2, h2_) * shape2_[j];
  }
}

namespace {
// splitmix64: the noise phases, reproducible from the seed (the twin draws the same numbers)
uint64_t splitmix(uint64_t& s) {
  uint64_t z = (s += 0x9E3779B97F4A7C15ULL);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}
}  // namespace

DisturbanceCourse::DisturbanceCourse(const DisturbanceChannel& c)
    : kind_(!c.active()             ? Kind::None
            : c.kind == "constant" ? Kind::Constant
            : c.kind == "step"     ? Kind::Step
            : c.kind == "sine"     ? Kind::Sine
            : c.kind == "noise"    ? Kind::Noise
                                   : Kind::Series),
      amplitude_(c.amplitude), w_(2.0 * M_PI * c.frequency), phase_(c.phase), start_(c.time) {
  if (kind_ == Kind::Noise) {
    uint64_t state = static_cast<uint64_t>(c.seed);
    namp_ = amplitude_ * std::sqrt(2.0 / kNoiseComponents);
    for (int k = 1; k <= kNoiseComponents; ++k) {
      nw_.push_back(w_ * k / kNoiseComponents);
      nphase_.push_back(2.0 * M_PI * ((splitmix(state) >> 11) * (1.0 / 9007199254740992.0)));
    }
  } else if (kind_ == Kind::Series) {
    double cum = 0.0;
    for (size_t k = 0; k < c.series.size(); ++k) {
      if (k > 0) cum += 0.5 * (c.series[k][1] + c.series[k - 1][1]) * (c.series[k][0] - c.series[k - 1][0]);
      st_.push_back(c.series[k][0]);
      sv_.push_back(c.series[k][1]);
      scum_.push_back(cum);
    }
  }
}

double DisturbanceCourse::value(double t) const {
  switch (kind_) {
    case Kind::None: return 0.0;
    case Kind::Constant: return amplitude_;
    case Kind::Step: return t < start_ ? 0.0 : amplitude_;
    case Kind::Sine: return t < start_ ? 0.0 : amplitude_ * std::sin(w_ * (t - start_) + phase_);
    case Kind::Noise: {
      if (t < start_) return 0.0;
      double v = 0.0;
      for (int k = 0; k < kNoiseComponents; ++k) v += std::sin(nw_[k] * (t - start_) + nphase_[k]);
      return namp_ * v;
    }
    case Kind::Series: {
      if (t < st_.front() || t > st_.back()) return 0.0;
      const size_t i = std::min(st_.size() - 2, static_cast<size_t>(std::upper_bound(st_.begin(), st_.end(), t) - st_.begin()) - 1);
      const double s = (t - st_[i]) / (st_[i + 1] - st_[i]);
      return amplitude_ * (sv_[i] + s * (sv_[i + 1] - sv_[i]));
    }
  }
  return 0.0;
}

double DisturbanceCourse::integral(double t) const {
  switch (kind_) {
    case Kind::None: return 0.0;
    case Kind::Constant: return amplitude_ * t;
    case Kind::Step: return t <= start_ ? 0.0 : amplitude_ * (t - start_);
    case Kind::Sine:
      if (t <= start_) return 0.0;
      if (w_ == 0.0) return amplitude_ * std::sin(phase_) * (t - start_);
      return amplitude_ * (std::cos(phase_) - std::cos(w_ * (t - start_) + phase_)) / w_;
    case Kind::Noise: {
      if (t <= start_) return 0.0;
      double v = 0.0;
      for (int k = 0; k < kNoiseComponents; ++k)
        v += (std::cos(nphase_[k]) - std::cos(nw_[k] * (t - start_) + nphase_[k])) / nw_[k];
      return namp_ * v;
    }
    case Kind::Series: {
      if (t <= st_.front()) return 0.0;
      if (t >= st_.back()) return amplitude_ * scum_.back();
      const size_t i = static_cast<size_t>(std::upper_bound(st_.begin(), st_.end(), t) - st_.begin()) - 1;
      const double dt = t - st_[i], slope = (sv_[i + 1] - sv_[i]) / (st_[i + 1] - st_[i]);
      return amplitude_ * (scum_[i] + sv_[i] * dt + 0.5 * slope * dt * dt);
    }
  }
  return 0.0;
}

std::vector<double> DisturbanceCourse::breaks() const {
  std::vector<double> out;
  if (kind_ == Kind::Step || kind_ == Kind::Sine || kind_ == Kind::Noise) out.push_back(start_);
  if (kind_ == Kind::Series) out = {st_.front(), st_.back()};
  out.erase(std::remove_if(out.begin(), out.end(), [](double t) { return !(t > 0.0); }), out.end());
  return out;
}

double Model::payload_at(double t) const {
  double mt = p_.mt;
  for (const auto& change : p_.mt_schedule)
    if (t >= change[0] * (1.0 - 1e-12)) mt = change[1];  // on the step grid: a change at t applies from t on
  return mt;
}

void Model::moment_curvature(const double* y, int link, double* out) const {
  curvature(y, link, out);
  const double kv = link == 1 ? p_.kv1 : p_.kv2;
  if (kv == 0.0) return;
  // plus kv times the curvature of the rates, from the same stencil and ghosts (no scratch)
  const LinkView r = link_view(lay_, y + lay_.rate, link, link == 1 ? h1_ : h2_);
  for (int j = 0; j <= r.N; ++j) out[j] += kv * r.kappa(j);
}

void Model::curvature(const double* y, int link, double* out) const {
  const LinkView v = link_view(lay_, y, link, link == 1 ? h1_ : h2_);
  const double* __restrict u = v.u;  // u[j - 1] = node j
  double* __restrict k = out;
  const int N = v.N;
  const double h2 = v.h * v.h;  // divided by, as LinkView::kappa() and the twin do
  k[0] = (u[0] + u[0]) / h2;    // clamp ghost u_{-1} = u_1, u_0 = 0
  k[1] = (u[1] - 2.0 * u[0]) / h2;
  for (int j = 2; j < N; ++j) k[j] = (u[j] - 2.0 * u[j - 1] + u[j - 2]) / h2;
  k[N] = (v.tip_ghost() - 2.0 * u[N - 1] + u[N - 2]) / h2;
}

void Model::deflection(const double* y, int link, double* out) const {
  const int N = link == 1 ? lay_.N1 : lay_.N2;
  const double* u = y + (link == 1 ? lay_.u1 : lay_.u2);
  out[0] = 0.0;  // the clamp
  std::copy(u, u + N, out + 1);
}

void Model::signals(const double* y, double mt, Signals& s, double* kappa) const {
  const PlantParams& p = p_;
  const int N1 = lay_.N1, N2 = lay_.N2;
  const double* v = y + lay_.rate;
  s.theta1 = y[0];
  s.theta2 = y[1];
  s.dtheta1 = v[0];
  s.dtheta2 = v[1];
  s.u1E = y[lay_.u1 + N1 - 1];
  s.u2E = y[lay_.u2 + N2 - 1];
  const double v1E = v[lay_.u1 + N1 - 1];
  const double v2E = v[lay_.u2 + N2 - 1];
  const double c2 = std::cos(s.theta2), s2 = std::sin(s.theta2);
  s.cos2 = c2;
  s.sin2 = s2;
  s.z1E_dot = p.L1 * s.dtheta1 + v1E;                                     // (5)
  s.z2E_dot = p.L2 * (s.dtheta1 + s.dtheta2) + v2E + s.z1E_dot * c2;     // (6), (26)
  // boundary signals on the grid (docs/model.md §5): moments / EI, i.e. kappa + kv kappa_t with
  // Kelvin-Voigt damping, at the roots and tips
  double* k1 = kappa;
  double* k2 = kappa + N1 + 1;
  moment_curvature(y, 1, k1);
  moment_curvature(y, 2, k2);
  s.u1pp0 = k1[0];
  s.u1ppL = k1[N1];
  s.u1pppL = (k1[N1] - k1[N1 - 1]) / h1_;
  s.u2pp0 = k2[0];
  s.u2ppL = k2[N2];
  s.u2pppL = (k2[N2] - k2[N2 - 1]) / h2_;
  s.u2ppp0 = (k2[1] - k2[0]) / h2_;  // half-cell form: EI2 I1 + I2 = discrete P2
  s.I1 = y[lay_.integ];
  s.I2 = y[lay_.integ + 1];
  s.b1 = c2 * s.I1;  // (18)
  s.b2 = c2 * s.I2;  // (19)
  // (17) with the true masses; a payload change is exchanged at the tip's own velocity (no impulse), so
  // a jumps and a_dot is the rate at fixed mass (docs/model.md §3)
  s.mt = mt;
  s.a = k_.rho2L2 * s2 * s2 + p.m2 + s.mt * s2 * s2;
  s.a_dot = (k_.rho2L2 + s.mt) * 2.0 * s2 * c2 * s.dtheta2;  // d/dt of (17): sin(2 theta2) = 2 s c
}

void Model::accelerations(const double* y, const Signals& s, const Inputs& law, double* acc, double* dI,
                          const double* kappa, const Loads* loads) const {
  const PlantParams& p = p_;
  const int N1 = lay_.N1, N2 = lay_.N2;
  const Loads none;
  const Loads& d = loads ? *loads : none;
  Inputs in = law;  // what acts: the law's inputs and the disturbances (which no law sees)
  in.tau1 += d.tau1;
  in.tau2 += d.tau2;
  in.f1 += d.f1;
  in.f2 += d.f2;
  // link 2's momentum EI2 I1 + I2 + D2 changes at EI2 u2'''(0) + f2 + Q2, Q2 the load on its nodes 1..N
  // (its root half cell rides on link 1's tip, below)
  const double Q2 = d.q2 * loaded2_, D2 = d.f2_integral + d.q2_integral * loaded2_;
  const double C = coupling_force(p.EI2, s, in.f2) + s.cos2 * Q2 - s.sin2 * s.dtheta2 * D2;
  // joints (9), (10)
  const Coefficients& k = k_;
  const double ddth1 = (p.EI1 * s.u1pp0 + in.tau1) / p.Jm1;
  const double ddth2 = (k.Jm2EI1 * s.u1ppL + k.Jt1EI2 * s.u2ppL - k.Jt1L1 * in.f1 + k.J * in.tau2) / k.Jt1Jm2;
  acc[0] = ddth1;
  acc[1] = ddth2;
  // tip of link 1, shear condition (12) on its half cell, which also carries link 2's root half cell:
  // that mass rho2 h2/2 moves across link 2 at z1E_dot cos(theta2), so link 1's tip feels mu z1E_ddot +
  // mu_dot z1E_dot with mu = rho2 h2/2 cos^2(theta2) (docs/model.md §5)
  const double mu = k.half_rho2h2 * s.cos2 * s.cos2;
  const double mu_dot = k.neg_rho2h2 * s.cos2 * s.sin2 * s.dtheta2;
  // viscous damping on the absolute transverse velocities (docs/model.md §3): the tip-1 half cells (link
  // 1's and link 2's root cell, with the same projection as its mass) and the nodes below
  const double drag1 = (k.half_cv1h1 + k.half_cv2h2 * s.cos2 * s.cos2) * s.z1E_dot -
                       0.5 * d.q1 * h1_ * shape1_[N1] - 0.5 * d.q2 * h2_ * shape2_[0] * s.cos2;  // and the loads on the two half cells
  const double z1E_ddot = (p.EI1 * s.u1pppL + in.f1 - C - (s.a_dot + mu_dot) * s.z1E_dot - drag1) /
                          (s.a + k.half_rho1h1 + mu);
  const double* v = y + lay_.rate;
  // link 1 interior (7): rho1 (x theta1'' + u1'') = -EI1 u1''''
  const double* __restrict k1 = kappa;  // moments / EI, with Kelvin-Voigt damping (the drag cv1 z1_t is below)
  double* __restrict a1 = acc + lay_.u1;
  const double* __restrict x1 = x1_.data();
  const double c1 = k.c1, g1 = k.g1;
  for (int j = 1; j < N1; ++j) a1[j - 1] = -c1 * (k1[j + 1] - 2.0 * k1[j] + k1[j - 1]) - x1[j] * ddth1;
  if (g1 != 0.0)
    for (int j = 1; j < N1; ++j) a1[j - 1] -= g1 * (x1_[j] * s.dtheta1 + v[lay_.u1 + j - 1]);
  if (d.q1 != 0.0)
    for (int j = 1; j < N1; ++j) a1[j - 1] += d.q1 * shape1_[j] / p.rho1;
  a1[N1 - 1] = z1E_ddot - p.L1 * ddth1;
  // link 2 interior (8): rho2 (x (theta1'' + theta2'') + u2'' + G3) = -EI2 u2''''
  const double c2 = s.cos2, s2 = s.sin2;
  const double G3 = z1E_ddot * c2 - s.z1E_dot * s.dtheta2 * s2;  // transverse acceleration of joint 2
  const double ddth12 = ddth1 + ddth2;
  const double* __restrict k2 = kappa + N1 + 1;
  double* __restrict a2 = acc + lay_.u2;
  const double* __restrict x2 = x2_.data();
  const double cc2 = k.c2, g2 = k.g2;
  for (int j = 1; j < N2; ++j) a2[j - 1] = -cc2 * (k2[j + 1] - 2.0 * k2[j] + k2[j - 1]) - x2[j] * ddth12 - G3;
  if (g2 != 0.0)
    for (int j = 1; j < N2; ++j)
      a2[j - 1] -= g2 * (x2_[j] * (s.dtheta1 + s.dtheta2) + v[lay_.u2 + j - 1] + s.z1E_dot * c2);
  if (d.q2 != 0.0)
    for (int j = 1; j < N2; ++j) a2[j - 1] += d.q2 * shape2_[j] / p.rho2;
  // tip of link 2, shear condition (15) on the half cell, with its drag
  const double z2E_ddot = (p.EI2 * s.u2pppL + in.f2 - k.half_cv2h2 * s.z2E_dot + 0.5 * d.q2 * h2_ * shape2_[N2]) /
                          (s.mt + k.half_rho2h2);
  a2[N2 - 1] = z2E_ddot - p.L2 * ddth12 - G3;
  if (lay_.rotary) {  // (16) without u1'(L1), and its analogue at the tip of link 1
    acc[lay_.psi] = -p.EI1 * k1[N1] / p.Jt1 - ddth1;
    acc[lay_.psi + 1] = -p.EI2 * k2[N2] / p.Jt2 - ddth12;
  }
  dI[0] = s.u2ppp0;  // (18)
  dI[1] = law.f2;    // (19): the law's own force (a disturbance is in D2, which no law reads)
}

double Model::lyapunov(const double* y, const Signals& s, double gain1, double gain3, double* kappa) const {
  const PlantParams& p = p_;
  const int N1 = lay_.N1, N2 = lay_.N2;
  const double* v = y + lay_.rate;
  double* k1 = kappa;
  double* k2 = kappa + N1 + 1;
  // signals() left the moments / EI there: the curvatures themselves unless Kelvin-Voigt damping adds
  // the rates' curvature
  if (p.kv1 != 0.0) curvature(y, 1, k1);
  if (p.kv2 != 0.0) curvature(y, 2, k2);
  // Strain and kinetic energy: trapezoid rule over nodes 0..N, i.e. the plant's lumped masses. With
  // these weights dV/dt is exactly the discrete form of (70), with a_dot + mu_dot for a_dot (§7).
  double V1 = 0.0;
  for (int j = 0; j <= N1; ++j) {
    const double zd = zdot1(v, s, j), w = trapezoid_weight(j, N1, h1_);
    V1 += w * 0.5 * p.rho1 * zd * zd + w * 0.5 * p.EI1 * k1[j] * k1[j];
  }
  for (int j = 0; j <= N2; ++j) {
    const double zd = zdot2(v, s, j), w = trapezoid_weight(j, N2, h2_);
    V1 += w * 0.5 * p.rho2 * zd * zd + w * 0.5 * p.EI2 * k2[j] * k2[j];
  }
  const double V2 = 0.5 * p.Jm1 * s.de1 * s.de1 + p.Jm2 * p.Jt1 / (2.0 * (p.Jm2 + p.Jt1)) * s.de2 * s.de2 +
                    0.5 * s.mt * s.z2E_dot * s.z2E_dot + 0.5 * s.a * s.z1E_dot * s.z1E_dot;
  return V1 + V2 + 0.5 * gain1 * s.e1 * s.e1 + 0.5 * gain3 * s.e2 * s.e2;  // (65)-(68) without network terms
}

double Model::dissipation(const double* y, const Signals& s) const {
  const PlantParams& p = p_;
  const double* v = y + lay_.rate;
  double out = 0.0;
  for (int link = 1; link <= 2; ++link) {
    const double kv = link == 1 ? p.kv1 : p.kv2;
    if (kv == 0.0) continue;
    const double h = link == 1 ? h1_ : h2_, EI = link == 1 ? p.EI1 : p.EI2;
    const LinkView r = link_view(lay_, y + lay_.rate, link, h);  // the rates, with their ghosts
    double sum = 0.0;
    for (int j = 0; j <= r.N; ++j) {
      const double k = r.kappa(j);
      sum += trapezoid_weight(j, r.N, h) * k * k;
    }
    out += kv * EI * sum;
  }
  for (int link = 1; link <= 2; ++link) {  // the drag on the absolute transverse velocities
    const double cv = link == 1 ? p.cv1 : p.cv2;
    if (cv == 0.0) continue;
    const int N = link == 1 ? lay_.N1 : lay_.N2;
    const double h = link == 1 ? h1_ : h2_;
    double sum = 0.0;
    for (int j = 0; j <= N; ++j) {
      const double zd = link == 1 ? zdot1(v, s, j) : zdot2(v, s, j);
      sum += trapezoid_weight(j, N, h) * zd * zd;
    }
    out += cv * sum;
  }
  return out;
}

double Model::disturbance_power(const double* y, const Signals& s, const Loads& d) const {
  const PlantParams& p = p_;
  const double* v = y + lay_.rate;
  double P = d.tau1 * s.dtheta1 + d.tau2 * s.dtheta2 +
             d.f1 * (s.z1E_dot - p.Jt1 * p.L1 / (p.Jt1 + p.Jm2) * s.dtheta2) + d.f2 * s.z2E_dot;
  if (d.q1 != 0.0) {
    double sum = 0.0;
    for (int j = 0; j <= lay_.N1; ++j) sum += trapezoid_weight(j, lay_.N1, h1_) * shape1_[j] * zdot1(v, s, j);
    P += d.q1 * sum;
  }
  if (d.q2 != 0.0) {
    double sum = 0.0;
    for (int j = 0; j <= lay_.N2; ++j) sum += trapezoid_weight(j, lay_.N2, h2_) * shape2_[j] * zdot2(v, s, j);
    P += d.q2 * sum;
  }
  // what the coupling force C carries of link 2's loads to link 1's tip (as in accelerations())
  const double Q2 = d.q2 * loaded2_, D2 = d.f2_integral + d.q2_integral * loaded2_;
  P -= s.z1E_dot * (s.cos2 * (d.f2 + Q2) - s.sin2 * s.dtheta2 * D2);
  return P;
}

}  // namespace flexarm
