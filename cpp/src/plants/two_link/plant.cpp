// The two-link arm on the finite-difference grid: docs/model.md §2, §3, §5.
// Longer than 600 lines because it is the arm's whole discrete model: its schema, signals, accelerations
// and their exact tangents (which follow the right-hand side line by line, kept beside it), energies,
// sampled measurements and records.
#include "flexarm/plants/two_link/plant.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>

#include "flexarm/core/errors.hpp"

namespace flexarm {
namespace two_link {

const PlantSchema& schema() {
  static const PlantSchema sch = [] {
    PlantSchema s;
    s.signals = {
        {"theta1", "rad", "joint angle 1", false},
        {"theta2", "rad", "joint angle 2, relative to link 1", false},
        {"dtheta1", "rad/s", "joint rate 1", false},
        {"dtheta2", "rad/s", "joint rate 2", false},
        {"e1", "rad", "tracking error theta1 - theta1d(t), (30)", false},
        {"e2", "rad", "tracking error theta2 - theta2d(t), (30)", false},
        {"de1", "rad/s", "its rate dtheta1 - dtheta1d(t)", false},
        {"de2", "rad/s", "its rate dtheta2 - dtheta2d(t)", false},
        {"u1E", "m", "tip deflection u1(L1)", false},
        {"u2E", "m", "tip deflection u2(L2)", false},
        {"z1E_dot", "m/s", "absolute tip velocity of link 1, (5)", false},
        {"z2E_dot", "m/s", "absolute tip velocity of link 2, (6)", false},
        {"u1pp0", "1/m", "curvature u1''(0)", false},
        {"u1ppL", "1/m", "curvature u1''(L1)", false},
        {"u1pppL", "1/m^2", "third derivative u1'''(L1)", false},
        {"u2pp0", "1/m", "curvature u2''(0)", false},
        {"u2ppL", "1/m", "curvature u2''(L2)", false},
        {"u2pppL", "1/m^2", "third derivative u2'''(L2)", false},
        {"u2ppp0", "1/m^2", "third derivative u2'''(0)", false},
        {"I1", "s/m^2", "integral state I1 = int u2'''(0) dt, (18)", false},
        {"I2", "N s", "integral state I2 = int f2 dt, (19)", false},
        {"b1", "s/m^2", "b1 = cos(theta2) I1, (18)", false},
        {"b2", "N s", "b2 = cos(theta2) I2, (19)", false},
        {"a", "kg", "ORACLE: the true a(t) of (17)", true},
        {"a_dot", "kg/s", "ORACLE: the rate of the true a(t)", true},
    };
    s.internal_signals = S::count - S::published;
    s.estimate = "a_hat";
    s.inputs = {
        {"tau1", "N m", "joint torque 1, (31)", Limit::Torque},
        {"tau2", "N m", "joint torque 2, (32)", Limit::Torque},
        {"f1", "N", "tip force of link 1, (33)", Limit::Force},
        {"f2", "N", "tip force of link 2, (34)", Limit::Force},
    };
    s.channels = {{"tau1", "N m", false}, {"tau2", "N m", false}, {"f1", "N", false},
                  {"f2", "N", true},      {"q1", "N/m", false},   {"q2", "N/m", true}};
    using R = RecordSource;
    s.records = {
        {"t", "1", true, "s", "time", R::Time},
        {"theta", "2", false, "rad", "joint angles theta1, theta2 (theta2 relative to link 1)", R::Plant},
        {"dtheta", "2", false, "rad/s", "joint rates", R::Plant},
        {"u1", "N1+1", false, "m", "deflection u1(x, t) of link 1 on all nodes", R::Plant},
        {"u2", "N2+1", false, "m", "deflection u2(x, t) of link 2 on all nodes", R::Plant},
        {"tip", "2", false, "m", "tip deflections u1(L1), u2(L2)", R::Plant},
        {"tip_velocity", "2", false, "m/s", "absolute tip velocities z1E_dot, z2E_dot, (5)-(6)", R::Plant},
        {"tau", "2", false, "N m", "joint torques tau1, tau2 applied, (31)-(32)", R::Plant},
        {"f", "2", false, "N", "tip forces f1, f2 applied, (33)-(34)", R::Plant},
        {"a", "1", true, "kg", "true uncertain function a(t), (17)", R::Plant},
        {"a_hat", "1", true, "kg", "the controller's estimate of a(t), (37)", R::Estimate},
        {"W", "nc", false, "-", "controller state (the RBF weights W, kg, for 'rbf'), (41)", R::LawState},
        {"b", "2", false, "-", "b1 (s/m^2), b2 (N s) of (18)-(19)", R::Plant},
        {"V", "1", true, "J", "Lyapunov function (65)-(68) without its network terms", R::Lyapunov},
        {"dissipation", "1", true, "W", "power the structural damping takes out of V (docs/model.md §7)",
         R::Dissipation},
        {"disturbance_power", "1", true, "W", "power the disturbances put into V (docs/model.md §7)",
         R::DisturbancePower},
        {"root_moment", "2", false, "N m",
         "bending moments at the link roots EI (u'' + kv u_t'')(0): what the joints carry (a root strain gauge)",
         R::Plant},
        {"tip_moment", "2", false, "N m",
         "bending moments at the tips EI (u'' + kv u_t'')(L): what turns the rotary tip inertias (0 at free tips)",
         R::Plant},
        {"tip_rotation_rate", "2", false, "rad/s",
         "absolute rotation rates of the tips theta1_t + psi1_t, theta1_t + theta2_t + psi2_t (psi the discrete tip "
         "slope (u_{N+1} - u_{N-1})/(2h) of the tip ghost node)",
         R::Plant},
    };
    s.record_groups = {{"inputs", {"tau", "f"}}};
    return s;
  }();
  return sch;
}

namespace {
int width_of(const RecordFieldInfo& f, int N1, int N2, int nc) {
  const std::string w = f.width;
  return w == "N1+1" ? N1 + 1 : w == "N2+1" ? N2 + 1 : w == "nc" ? nc : std::stoi(w);
}
}  // namespace

std::vector<int> record_widths(int N1, int N2, int nc) {
  std::vector<int> widths;
  for (const RecordFieldInfo& f : schema().records) widths.push_back(width_of(f, N1, N2, nc));
  return widths;
}

int Plant::record_width(int k) const { return width_of(schema().records[k], off_.N1, off_.N2, lay_.nc); }

std::vector<StateBlock> Plant::blocks() const {
  const Offsets& o = off_;
  const Layout& L = lay_;
  std::vector<StateBlock> b = {{"theta", o.theta, 2}, {"u1", o.u1, o.N1}, {"u2", o.u2, o.N2}};
  if (o.rotary) b.insert(b.end(), {{"psi", o.psi, 2}, {"dpsi", L.rate + o.psi, 2}});
  b.insert(b.end(), {{"q", 0, L.npos}, {"rates", L.rate, L.npos}, {"dtheta", L.rate + o.theta, 2},
                     {"v1", L.rate + o.u1, o.N1}, {"v2", L.rate + o.u2, o.N2}, {"I", L.integ, 2},
                     {"W", L.ctrl, L.nc}});
  return b;
}

std::string Plant::component_name(int i) const {
  const Layout& L = lay_;
  const Offsets& o = off_;
  if (i < 0 || i >= L.n) return "?";
  if (i >= L.ctrl) return "W[" + std::to_string(i - L.ctrl) + "]";
  if (i >= L.integ) return i == L.integ ? "I1" : "I2";
  const bool is_rate = i >= L.rate;
  const int q = is_rate ? i - L.rate : i;
  const std::string d = is_rate ? "d" : "";
  if (q < 2) return d + (q == 0 ? "theta1" : "theta2");
  if (q < o.u2) return d + "u1[" + std::to_string(q - o.u1 + 1) + "]";
  if (q < o.u2 + o.N2) return d + "u2[" + std::to_string(q - o.u2 + 1) + "]";
  return d + (q == o.psi ? "psi1" : "psi2");
}

std::vector<std::pair<std::string, std::vector<double>>> Plant::grids() const {
  return {{"x1", std::vector<double>(x1_.data(), x1_.data() + x1_.size())},
          {"x2", std::vector<double>(x2_.data(), x2_.data() + x2_.size())}};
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
  /// The discrete tip slope (u_{N+1} - u_{N-1})/(2h): psi at a rotary tip, (u_N - u_{N-1})/h at a free one.
  double tip_slope() const { return rotary ? psi : (u[N - 1] - u[N - 2]) / h; }
};

// The trapezoid rule's weight of node j of 0..N: V's strain weights and the lumped masses over rho (rho h
// inside, rho h/2 at both ends: link 2's root half cell rides on link 1's tip, docs/model.md §5).
inline double trapezoid_weight(int j, int N, double h) { return (j == 0 || j == N) ? 0.5 * h : h; }

LinkView link_view(const Offsets& L, const double* y, int link, double h) {
  const bool rot = L.rotary;
  if (link == 1) return {y + L.u1, L.N1, h, rot, rot ? y[L.psi] : 0.0};
  return {y + L.u2, L.N2, h, rot, rot ? y[L.psi + 1] : 0.0};
}

}  // namespace

Plant::Plant(const Config& cfg, int nc)
    : p_(sections(cfg).plant), theta1d_(sections(cfg).target.theta1d), theta2d_(sections(cfg).target.theta2d),
      k1_(sections(cfg).controller.k1), k3_(sections(cfg).controller.k3) {
  const int N1 = cells1(cfg), N2 = cells2(cfg);
  Offsets& o = off_;
  o.N1 = N1;
  o.N2 = N2;
  o.rotary = p_.tip_moment == "rotary";
  o.theta = 0;
  o.u1 = 2;
  o.u2 = 2 + N1;
  o.psi = o.rotary ? 2 + N1 + N2 : -1;
  lay_ = Layout(2 + N1 + N2 + (o.rotary ? 2 : 0), 2, nc);
  damped_ = p_.kv1 != 0.0 || p_.kv2 != 0.0 || p_.cv1 != 0.0 || p_.cv2 != 0.0;
  const DisturbanceParams& d = sections(cfg).disturbance;
  channels_ = {d.tau1, d.tau2, d.f1, d.f2, d.q1, d.q2};
  h1_ = p_.L1 / N1;
  h2_ = p_.L2 / N2;
  x1_.resize(N1 + 1);
  x2_.resize(N2 + 1);
  for (int j = 0; j <= N1; ++j) x1_[j] = j * h1_;
  for (int j = 0; j <= N2; ++j) x2_[j] = j * h2_;
  // the loads' shapes at the nodes: linear between the [x/L, factor] pairs, the end factors beyond
  const std::vector<double> sh1 = load_shape(d.q1.shape, N1), sh2 = load_shape(d.q2.shape, N2);
  shape1_ = Eigen::Map<const Eigen::VectorXd>(sh1.data(), N1 + 1);
  shape2_ = Eigen::Map<const Eigen::VectorXd>(sh2.data(), N2 + 1);
  payload_ = {p_.mt, p_.mt_schedule};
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
  if (!d.q2.shape.empty()) {
    loaded2_ = 0.0;
    for (int j = 1; j <= N2; ++j) loaded2_ += trapezoid_weight(j, N2, h2_) * shape2_[j];
  }
}

double Plant::payload_at(double t) const { return payload_.at(t); }

void Plant::moment_curvature(const double* y, int link, double* out) const {
  curvature(y, link, out);
  const double kv = link == 1 ? p_.kv1 : p_.kv2;
  if (kv == 0.0) return;
  // plus kv times the curvature of the rates, from the same stencil and ghosts (no scratch)
  const LinkView r = link_view(off_, y + lay_.rate, link, link == 1 ? h1_ : h2_);
  for (int j = 0; j <= r.N; ++j) out[j] += kv * r.kappa(j);
}

void Plant::curvature(const double* y, int link, double* out) const {
  const LinkView v = link_view(off_, y, link, link == 1 ? h1_ : h2_);
  const double* __restrict u = v.u;  // u[j - 1] = node j
  double* __restrict k = out;
  const int N = v.N;
  const double h2 = v.h * v.h;  // divided by, as LinkView::kappa() and the twin do
  k[0] = (u[0] + u[0]) / h2;    // clamp ghost u_{-1} = u_1, u_0 = 0
  k[1] = (u[1] - 2.0 * u[0]) / h2;
  for (int j = 2; j < N; ++j) k[j] = (u[j] - 2.0 * u[j - 1] + u[j - 2]) / h2;
  k[N] = (v.tip_ghost() - 2.0 * u[N - 1] + u[N - 2]) / h2;
}

void Plant::deflection(const double* y, int link, double* out) const {
  const int N = link == 1 ? off_.N1 : off_.N2;
  const double* u = y + (link == 1 ? off_.u1 : off_.u2);
  out[0] = 0.0;  // the clamp
  std::copy(u, u + N, out + 1);
}

// (inlined into signals(), the hot path; used in this file only)
__attribute__((always_inline)) inline void Plant::boundary_signals(const double* y, Signals& s, double* kappa) const {
  // moments / EI, i.e. kappa + kv kappa_t with Kelvin-Voigt damping, at the roots and tips, on the grid
  // (docs/model.md §5)
  const int N1 = off_.N1, N2 = off_.N2;
  double* k1 = kappa;
  double* k2 = kappa + N1 + 1;
  moment_curvature(y, 1, k1);
  moment_curvature(y, 2, k2);
  s[S::u1pp0] = k1[0];
  s[S::u1ppL] = k1[N1];
  s[S::u1pppL] = (k1[N1] - k1[N1 - 1]) / h1_;
  s[S::u2pp0] = k2[0];
  s[S::u2ppL] = k2[N2];
  s[S::u2pppL] = (k2[N2] - k2[N2 - 1]) / h2_;
  s[S::u2ppp0] = (k2[1] - k2[0]) / h2_;  // half-cell form: EI2 I1 + I2 = discrete P2
}

// (inlined, as boundary_signals)
__attribute__((always_inline)) inline void Plant::state_signals(const double* y, Signals& s) const {
  const double* v = y + lay_.rate;
  s[S::theta1] = y[0];
  s[S::theta2] = y[1];
  s[S::dtheta1] = v[0];
  s[S::dtheta2] = v[1];
  s[S::u1E] = y[off_.u1 + off_.N1 - 1];
  s[S::u2E] = y[off_.u2 + off_.N2 - 1];
}

void Plant::signals(const double* y, double mt, Signals& s, double* kappa) const {
  const PlantParams& p = p_;
  const int N1 = off_.N1, N2 = off_.N2;
  const double* v = y + lay_.rate;
  state_signals(y, s);
  const double v1E = v[off_.u1 + N1 - 1];
  const double v2E = v[off_.u2 + N2 - 1];
  const double c2 = std::cos(s[S::theta2]), s2 = std::sin(s[S::theta2]);
  s[S::cos2] = c2;
  s[S::sin2] = s2;
  s[S::z1E_dot] = p.L1 * s[S::dtheta1] + v1E;                                     // (5)
  s[S::z2E_dot] = p.L2 * (s[S::dtheta1] + s[S::dtheta2]) + v2E + s[S::z1E_dot] * c2;     // (6), (26)
  boundary_signals(y, s, kappa);
  s[S::I1] = y[lay_.integ];
  s[S::I2] = y[lay_.integ + 1];
  s[S::b1] = c2 * s[S::I1];  // (18)
  s[S::b2] = c2 * s[S::I2];  // (19)
  // (17) with the true masses; a payload change is exchanged at the tip's own velocity (no impulse), so
  // a jumps and a_dot is the rate at fixed mass (docs/model.md §3)
  s[S::mt] = mt;
  s[S::a] = k_.rho2L2 * s2 * s2 + p.m2 + s[S::mt] * s2 * s2;
  s[S::a_dot] = (k_.rho2L2 + s[S::mt]) * 2.0 * s2 * c2 * s[S::dtheta2];  // d/dt of (17): sin(2 theta2) = 2 s c
}

void Plant::accelerations(const double* y, const Signals& s, const Inputs& law, const Loads* loads, double* acc,
                          double* dI, const double* kappa) const {
  const PlantParams& p = p_;
  const int N1 = off_.N1, N2 = off_.N2;
  static const Loads none;
  const Loads& d = loads ? *loads : none;
  Inputs in = law;  // what acts: the law's inputs and the disturbances (which no law sees)
  in[U::tau1] += d.value[D::tau1];
  in[U::tau2] += d.value[D::tau2];
  in[U::f1] += d.value[D::f1];
  in[U::f2] += d.value[D::f2];
  // link 2's momentum EI2 I1 + I2 + D2 changes at EI2 u2'''(0) + f2 + Q2, Q2 the load on its nodes 1..N
  // (its root half cell rides on link 1's tip, below)
  const double Q2 = d.value[D::q2] * loaded2_, D2 = d.integral[D::f2] + d.integral[D::q2] * loaded2_;
  const double C = coupling_force(p.EI2, s, in[U::f2]) + s[S::cos2] * Q2 - s[S::sin2] * s[S::dtheta2] * D2;
  // joints (9), (10)
  const Coefficients& k = k_;
  const double ddth1 = (p.EI1 * s[S::u1pp0] + in[U::tau1]) / p.Jm1;
  const double ddth2 = (k.Jm2EI1 * s[S::u1ppL] + k.Jt1EI2 * s[S::u2ppL] - k.Jt1L1 * in[U::f1] + k.J * in[U::tau2]) / k.Jt1Jm2;
  acc[0] = ddth1;
  acc[1] = ddth2;
  // tip of link 1, shear condition (12) on its half cell, which also carries link 2's root half cell:
  // that mass rho2 h2/2 moves across link 2 at z1E_dot cos(theta2), so link 1's tip feels mu z1E_ddot +
  // mu_dot z1E_dot with mu = rho2 h2/2 cos^2(theta2) (docs/model.md §5)
  const double mu = k.half_rho2h2 * s[S::cos2] * s[S::cos2];
  const double mu_dot = k.neg_rho2h2 * s[S::cos2] * s[S::sin2] * s[S::dtheta2];
  // viscous damping on the absolute transverse velocities (docs/model.md §3): the tip-1 half cells (link
  // 1's and link 2's root cell, with the same projection as its mass) and the nodes below
  const double drag1 = (k.half_cv1h1 + k.half_cv2h2 * s[S::cos2] * s[S::cos2]) * s[S::z1E_dot] -
                       0.5 * d.value[D::q1] * h1_ * shape1_[N1] - 0.5 * d.value[D::q2] * h2_ * shape2_[0] * s[S::cos2];  // and the loads on the two half cells
  const double z1E_ddot = (p.EI1 * s[S::u1pppL] + in[U::f1] - C - (s[S::a_dot] + mu_dot) * s[S::z1E_dot] - drag1) /
                          (s[S::a] + k.half_rho1h1 + mu);
  const double* v = y + lay_.rate;
  // link 1 interior (7): rho1 (x theta1'' + u1'') = -EI1 u1''''
  const double* __restrict k1 = kappa;  // moments / EI, with Kelvin-Voigt damping (the drag cv1 z1_t is below)
  double* __restrict a1 = acc + off_.u1;
  const double* __restrict x1 = x1_.data();
  const double c1 = k.c1, g1 = k.g1;
  for (int j = 1; j < N1; ++j) a1[j - 1] = -c1 * (k1[j + 1] - 2.0 * k1[j] + k1[j - 1]) - x1[j] * ddth1;
  if (g1 != 0.0)
    for (int j = 1; j < N1; ++j) a1[j - 1] -= g1 * (x1_[j] * s[S::dtheta1] + v[off_.u1 + j - 1]);
  if (d.value[D::q1] != 0.0)
    for (int j = 1; j < N1; ++j) a1[j - 1] += d.value[D::q1] * shape1_[j] / p.rho1;
  a1[N1 - 1] = z1E_ddot - p.L1 * ddth1;
  // link 2 interior (8): rho2 (x (theta1'' + theta2'') + u2'' + G3) = -EI2 u2''''
  const double c2 = s[S::cos2], s2 = s[S::sin2];
  const double G3 = z1E_ddot * c2 - s[S::z1E_dot] * s[S::dtheta2] * s2;  // transverse acceleration of joint 2
  const double ddth12 = ddth1 + ddth2;
  const double* __restrict k2 = kappa + N1 + 1;
  double* __restrict a2 = acc + off_.u2;
  const double* __restrict x2 = x2_.data();
  const double cc2 = k.c2, g2 = k.g2;
  for (int j = 1; j < N2; ++j) a2[j - 1] = -cc2 * (k2[j + 1] - 2.0 * k2[j] + k2[j - 1]) - x2[j] * ddth12 - G3;
  if (g2 != 0.0)
    for (int j = 1; j < N2; ++j)
      a2[j - 1] -= g2 * (x2_[j] * (s[S::dtheta1] + s[S::dtheta2]) + v[off_.u2 + j - 1] + s[S::z1E_dot] * c2);
  if (d.value[D::q2] != 0.0)
    for (int j = 1; j < N2; ++j) a2[j - 1] += d.value[D::q2] * shape2_[j] / p.rho2;
  // tip of link 2, shear condition (15) on the half cell, with its drag
  const double z2E_ddot = (p.EI2 * s[S::u2pppL] + in[U::f2] - k.half_cv2h2 * s[S::z2E_dot] + 0.5 * d.value[D::q2] * h2_ * shape2_[N2]) /
                          (s[S::mt] + k.half_rho2h2);
  a2[N2 - 1] = z2E_ddot - p.L2 * ddth12 - G3;
  if (off_.rotary) {  // (16) without u1'(L1), and its analogue at the tip of link 1
    acc[off_.psi] = -p.EI1 * k1[N1] / p.Jt1 - ddth1;
    acc[off_.psi + 1] = -p.EI2 * k2[N2] / p.Jt2 - ddth12;
  }
  dI[0] = s[S::u2ppp0];  // (18)
  dI[1] = law[U::f2];    // (19): the law's own force (a disturbance is in D2, which no law reads)
}

void Plant::signals_tangent(const double*, const Signals& s, const double* dy, Signals& ds, double* dkappa) const {
  const PlantParams& p = p_;
  const int N1 = off_.N1, N2 = off_.N2;
  const double* dv = dy + lay_.rate;
  state_signals(dy, ds);  // copies of the state: their tangents are the direction's
  const double c2 = s[S::cos2], s2 = s[S::sin2];
  const double dc2 = -s2 * ds[S::theta2], ds2 = c2 * ds[S::theta2];
  ds[S::cos2] = dc2;
  ds[S::sin2] = ds2;
  ds[S::z1E_dot] = p.L1 * ds[S::dtheta1] + dv[off_.u1 + N1 - 1];
  ds[S::z2E_dot] = p.L2 * (ds[S::dtheta1] + ds[S::dtheta2]) + dv[off_.u2 + N2 - 1] + ds[S::z1E_dot] * c2 +
                   s[S::z1E_dot] * dc2;
  boundary_signals(dy, ds, dkappa);  // linear in y: the same stencils on the direction
  ds[S::I1] = dy[lay_.integ];
  ds[S::I2] = dy[lay_.integ + 1];
  ds[S::b1] = dc2 * s[S::I1] + c2 * ds[S::I1];
  ds[S::b2] = dc2 * s[S::I2] + c2 * ds[S::I2];
  ds[S::mt] = 0.0;
  const double m = k_.rho2L2 + s[S::mt];
  ds[S::a] = m * 2.0 * s2 * ds2;
  ds[S::a_dot] = m * 2.0 * ((ds2 * c2 + s2 * dc2) * s[S::dtheta2] + s2 * c2 * ds[S::dtheta2]);
}

void Plant::accelerations_tangent(const double*, const Signals& s, const Inputs& law, const Loads* loads,
                                  const double* dy, const Signals& ds, const Inputs& dlaw, const Loads* dloads,
                                  double* dacc, double* ddI, const double*, const double* dkappa) const {
  // the derivative of accelerations(), line by line (the same names, d for the directional derivative)
  const PlantParams& p = p_;
  const int N1 = off_.N1, N2 = off_.N2;
  static const Loads none;
  const Loads& d = loads ? *loads : none;
  const Loads& dd = dloads ? *dloads : none;
  Inputs in = law, din = dlaw;
  const int acting[][2] = {{U::tau1, D::tau1}, {U::tau2, D::tau2}, {U::f1, D::f1}, {U::f2, D::f2}};
  for (const auto& a : acting) {
    in[a[0]] += d.value[a[1]];
    din[a[0]] += dd.value[a[1]];
  }
  const Coefficients& k = k_;
  const double c2 = s[S::cos2], s2 = s[S::sin2], dc2 = ds[S::cos2], ds2 = ds[S::sin2];
  const double w2 = s[S::dtheta2], dw2 = ds[S::dtheta2], z1 = s[S::z1E_dot], dz1 = ds[S::z1E_dot];
  const double Q2 = d.value[D::q2] * loaded2_, D2 = d.integral[D::f2] + d.integral[D::q2] * loaded2_;
  const double dQ2 = dd.value[D::q2] * loaded2_, dD2 = dd.integral[D::f2] + dd.integral[D::q2] * loaded2_;
  const double dC = coupling_force_tangent(p.EI2, s, ds, in[U::f2], din[U::f2]) + dc2 * Q2 + c2 * dQ2 -
                    (ds2 * w2 + s2 * dw2) * D2 - s2 * w2 * dD2;
  const double C = coupling_force(p.EI2, s, in[U::f2]) + c2 * Q2 - s2 * w2 * D2;
  const double dddth1 = (p.EI1 * ds[S::u1pp0] + din[U::tau1]) / p.Jm1;
  const double dddth2 =
      (k.Jm2EI1 * ds[S::u1ppL] + k.Jt1EI2 * ds[S::u2ppL] - k.Jt1L1 * din[U::f1] + k.J * din[U::tau2]) / k.Jt1Jm2;
  dacc[0] = dddth1;
  dacc[1] = dddth2;
  const double mu = k.half_rho2h2 * c2 * c2, dmu = k.half_rho2h2 * 2.0 * c2 * dc2;
  const double mu_dot = k.neg_rho2h2 * c2 * s2 * w2;
  const double dmu_dot = k.neg_rho2h2 * ((dc2 * s2 + c2 * ds2) * w2 + c2 * s2 * dw2);
  const double cvw = k.half_cv1h1 + k.half_cv2h2 * c2 * c2;
  const double drag1 = cvw * z1 - 0.5 * d.value[D::q1] * h1_ * shape1_[N1] - 0.5 * d.value[D::q2] * h2_ * shape2_[0] * c2;
  const double ddrag1 = k.half_cv2h2 * 2.0 * c2 * dc2 * z1 + cvw * dz1 - 0.5 * dd.value[D::q1] * h1_ * shape1_[N1] -
                        0.5 * h2_ * shape2_[0] * (dd.value[D::q2] * c2 + d.value[D::q2] * dc2);
  const double num = p.EI1 * s[S::u1pppL] + in[U::f1] - C - (s[S::a_dot] + mu_dot) * z1 - drag1;
  const double dnum = p.EI1 * ds[S::u1pppL] + din[U::f1] - dC - (ds[S::a_dot] + dmu_dot) * z1 -
                      (s[S::a_dot] + mu_dot) * dz1 - ddrag1;
  const double den = s[S::a] + k.half_rho1h1 + mu, dden = ds[S::a] + dmu;
  const double z1E_ddot = num / den;
  const double dz1E_ddot = (dnum - z1E_ddot * dden) / den;
  const double* dv = dy + lay_.rate;
  // link 1 interior
  const double* __restrict k1 = dkappa;
  double* __restrict a1 = dacc + off_.u1;
  const double* __restrict x1 = x1_.data();
  for (int j = 1; j < N1; ++j) a1[j - 1] = -k.c1 * (k1[j + 1] - 2.0 * k1[j] + k1[j - 1]) - x1[j] * dddth1;
  if (k.g1 != 0.0)
    for (int j = 1; j < N1; ++j) a1[j - 1] -= k.g1 * (x1[j] * ds[S::dtheta1] + dv[off_.u1 + j - 1]);
  if (dd.value[D::q1] != 0.0)
    for (int j = 1; j < N1; ++j) a1[j - 1] += dd.value[D::q1] * shape1_[j] / p.rho1;
  a1[N1 - 1] = dz1E_ddot - p.L1 * dddth1;
  // link 2 interior, with G3 = z1E_ddot c2 - z1E_dot w2 s2
  const double dG3 = dz1E_ddot * c2 + z1E_ddot * dc2 - (dz1 * w2 * s2 + z1 * dw2 * s2 + z1 * w2 * ds2);
  const double dddth12 = dddth1 + dddth2;
  const double* __restrict k2 = dkappa + N1 + 1;
  double* __restrict a2 = dacc + off_.u2;
  const double* __restrict x2 = x2_.data();
  for (int j = 1; j < N2; ++j) a2[j - 1] = -k.c2 * (k2[j + 1] - 2.0 * k2[j] + k2[j - 1]) - x2[j] * dddth12 - dG3;
  if (k.g2 != 0.0)
    for (int j = 1; j < N2; ++j)
      a2[j - 1] -= k.g2 * (x2[j] * (ds[S::dtheta1] + ds[S::dtheta2]) + dv[off_.u2 + j - 1] + dz1 * c2 + z1 * dc2);
  if (dd.value[D::q2] != 0.0)
    for (int j = 1; j < N2; ++j) a2[j - 1] += dd.value[D::q2] * shape2_[j] / p.rho2;
  const double dz2E_ddot = (p.EI2 * ds[S::u2pppL] + din[U::f2] - k.half_cv2h2 * ds[S::z2E_dot] +
                            0.5 * dd.value[D::q2] * h2_ * shape2_[N2]) / (s[S::mt] + k.half_rho2h2);
  a2[N2 - 1] = dz2E_ddot - p.L2 * dddth12 - dG3;
  if (off_.rotary) {
    dacc[off_.psi] = -p.EI1 * k1[N1] / p.Jt1 - dddth1;
    dacc[off_.psi + 1] = -p.EI2 * k2[N2] / p.Jt2 - dddth12;
  }
  ddI[0] = ds[S::u2ppp0];
  ddI[1] = dlaw[U::f2];
}

double Plant::lyapunov(const double* y, const Signals& s, double* kappa) const {
  const PlantParams& p = p_;
  const int N1 = off_.N1, N2 = off_.N2;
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
  const double V2 = 0.5 * p.Jm1 * s[S::de1] * s[S::de1] + p.Jm2 * p.Jt1 / (2.0 * (p.Jm2 + p.Jt1)) * s[S::de2] * s[S::de2] +
                    0.5 * s[S::mt] * s[S::z2E_dot] * s[S::z2E_dot] + 0.5 * s[S::a] * s[S::z1E_dot] * s[S::z1E_dot];
  return V1 + V2 + 0.5 * k1_ * s[S::e1] * s[S::e1] + 0.5 * k3_ * s[S::e2] * s[S::e2];  // (65)-(68) without network terms
}

double Plant::dissipation(const double* y, const Signals& s) const {
  const PlantParams& p = p_;
  const double* v = y + lay_.rate;
  double out = 0.0;
  for (int link = 1; link <= 2; ++link) {
    const double kv = link == 1 ? p.kv1 : p.kv2;
    if (kv == 0.0) continue;
    const double h = link == 1 ? h1_ : h2_, EI = link == 1 ? p.EI1 : p.EI2;
    const LinkView r = link_view(off_, y + lay_.rate, link, h);  // the rates, with their ghosts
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
    const int N = link == 1 ? off_.N1 : off_.N2;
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

double Plant::disturbance_power(const double* y, const Signals& s, const Loads& d) const {
  const PlantParams& p = p_;
  const double* v = y + lay_.rate;
  double P = d.value[D::tau1] * s[S::dtheta1] + d.value[D::tau2] * s[S::dtheta2] +
             d.value[D::f1] * (s[S::z1E_dot] - p.Jt1 * p.L1 / (p.Jt1 + p.Jm2) * s[S::dtheta2]) + d.value[D::f2] * s[S::z2E_dot];
  if (d.value[D::q1] != 0.0) {
    double sum = 0.0;
    for (int j = 0; j <= off_.N1; ++j) sum += trapezoid_weight(j, off_.N1, h1_) * shape1_[j] * zdot1(v, s, j);
    P += d.value[D::q1] * sum;
  }
  if (d.value[D::q2] != 0.0) {
    double sum = 0.0;
    for (int j = 0; j <= off_.N2; ++j) sum += trapezoid_weight(j, off_.N2, h2_) * shape2_[j] * zdot2(v, s, j);
    P += d.value[D::q2] * sum;
  }
  // what the coupling force C carries of link 2's loads to link 1's tip (as in accelerations())
  const double Q2 = d.value[D::q2] * loaded2_, D2 = d.integral[D::f2] + d.integral[D::q2] * loaded2_;
  P -= s[S::z1E_dot] * (s[S::cos2] * (d.value[D::f2] + Q2) - s[S::sin2] * s[S::dtheta2] * D2);
  return P;
}

std::vector<double> Plant::payloads() const { return payload_.payloads(); }
std::vector<double> Plant::change_times() const { return payload_.times(); }

std::vector<DisturbanceChannel> Plant::disturbance_channels() const { return channels_; }

// ------------------------------------------------------------------------------ the control stage
std::vector<Joint> Plant::joints() const {
  return {{S::theta1, S::dtheta1, S::e1, S::de1}, {S::theta2, S::dtheta2, S::e2, S::de2}};
}

std::vector<Measured> Plant::measured_positions() const {
  return {{S::theta1, Noise::Angle},     {S::theta2, Noise::Angle},     {S::u1E, Noise::Deflection},
          {S::u2E, Noise::Deflection},   {S::u1pp0, Noise::Curvature},  {S::u1ppL, Noise::Curvature},
          {S::u2pp0, Noise::Curvature},  {S::u2ppL, Noise::Curvature},  {S::u1pppL, Noise::Shear},
          {S::u2pppL, Noise::Shear},     {S::u2ppp0, Noise::Shear}};
}

std::vector<Measured> Plant::measured_rates() const {
  return {{S::dtheta1, Noise::Rate}, {S::dtheta2, Noise::Rate}, {S::z1E_dot, Noise::Velocity},
          {S::z2E_dot, Noise::Velocity}};
}

void Plant::derive(Signals& m) const {
  m[S::cos2] = std::cos(m[S::theta2]);
  m[S::sin2] = std::sin(m[S::theta2]);
}

int Plant::difference_positions(const Signals& m, double* z) const {
  z[0] = m[S::theta1];
  z[1] = m[S::theta2];
  z[2] = p_.L1 * m[S::theta1] + m[S::u1E];                       // z1(L1) of (5), up to its rigid offset
  z[3] = p_.L2 * (m[S::theta1] + m[S::theta2]) + m[S::u2E];      // the local part of z2(L2), (6)
  return 4;
}

void Plant::rates_from_differences(Signals& m, const double* z, const double* zprev, double T) const {
  m[S::dtheta1] = (z[0] - zprev[0]) / T;
  m[S::dtheta2] = (z[1] - zprev[1]) / T;
  m[S::z1E_dot] = (z[2] - zprev[2]) / T;
  m[S::z2E_dot] = (z[3] - zprev[3]) / T + m[S::z1E_dot] * m[S::cos2];
}

// ----------------------------------------------------------------------- the integrators' structure
std::vector<int> Plant::band_order() const {
  // the beam nodes interleaved, (u_j, v_j), link by link
  const Offsets& o = off_;
  std::vector<int> order;
  for (int j = 0; j < o.N1; ++j) { order.push_back(o.u1 + j); order.push_back(lay_.rate + o.u1 + j); }
  for (int j = 0; j < o.N2; ++j) { order.push_back(o.u2 + j); order.push_back(lay_.rate + o.u2 + j); }
  return order;
}

std::vector<int> Plant::border_positions(int nodes) const {
  const Offsets& o = off_;
  std::vector<int> q = {o.theta, o.theta + 1};
  auto ends = [&q, nodes](int start, int N) {
    for (int j = 0; j < N; ++j)
      if (j < nodes || j >= N - nodes) q.push_back(start + j);
  };
  ends(o.u1, o.N1);
  ends(o.u2, o.N2);
  if (o.psi >= 0) q.insert(q.end(), {o.psi, o.psi + 1});
  return q;
}

double Plant::stencil_limit() const {
  // the stencil's highest mode, omega = 4/h^2 sqrt(EI/rho), with its damping c = kv omega^2 + cv/rho:
  // symplectic Euler on q'' = -omega^2 q - c q' is stable for dt^2 omega^2 + 2 dt c <= 4
  auto limit = [](double h, double EI, double rho, double kv, double cv) {
    const double w2 = 16.0 * EI / (rho * h * h * h * h), c = kv * w2 + cv / rho;
    return (-c + std::sqrt(c * c + 4.0 * w2)) / w2;
  };
  const PlantParams& p = p_;
  return std::min(limit(h1_, p.EI1, p.rho1, p.kv1, p.cv1), limit(h2_, p.EI2, p.rho2, p.kv2, p.cv2));
}

double Plant::probe_scale(int i) const {
  const Layout& L = lay_;
  const bool angle = i < 2 || (i >= L.rate && i < L.rate + 2);
  const bool beam = (i >= 2 && i < L.npos) || (i >= L.rate + 2 && i < L.integ);
  return angle ? 1.0 : beam ? 0.01 : 0.1;
}

// ------------------------------------------------------------------------------------------ records
void Plant::record(const double* y, const Signals& s, const Inputs& in, double* const* rows) const {
  auto put2 = [&](int k, double a, double b) {
    if (!rows[k]) return;
    rows[k][0] = a;
    rows[k][1] = b;
  };
  put2(1, s[S::theta1], s[S::theta2]);
  put2(2, s[S::dtheta1], s[S::dtheta2]);
  if (rows[3]) deflection(y, 1, rows[3]);
  if (rows[4]) deflection(y, 2, rows[4]);
  put2(5, s[S::u1E], s[S::u2E]);
  put2(6, s[S::z1E_dot], s[S::z2E_dot]);
  put2(7, in[U::tau1], in[U::tau2]);
  put2(8, in[U::f1], in[U::f2]);
  if (rows[9]) rows[9][0] = s[S::a];
  put2(12, s[S::b1], s[S::b2]);
  put2(16, p_.EI1 * s[S::u1pp0], p_.EI2 * s[S::u2pp0]);
  put2(17, p_.EI1 * s[S::u1ppL], p_.EI2 * s[S::u2ppL]);
  if (rows[18]) {  // the tips' rotation: the links' angles and the rate of the tip slope (the rates' view)
    const double* v = y + lay_.rate;
    rows[18][0] = s[S::dtheta1] + link_view(off_, v, 1, h1_).tip_slope();
    rows[18][1] = s[S::dtheta1] + s[S::dtheta2] + link_view(off_, v, 2, h2_).tip_slope();
  }
}

}  // namespace two_link
}  // namespace flexarm
