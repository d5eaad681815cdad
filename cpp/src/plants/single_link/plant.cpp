// The single flexible link on the finite-difference grid: docs/plants.md.
#include "flexarm/plants/single_link/plant.hpp"

#include <algorithm>
#include <cmath>

#include "flexarm/core/errors.hpp"

namespace flexarm {
namespace single_link {

const PlantSchema& schema() {
  static const PlantSchema sch = [] {
    PlantSchema s;
    s.signals = {
        {"theta", "rad", "hub angle", false},
        {"dtheta", "rad/s", "hub rate", false},
        {"e", "rad", "tracking error theta - theta_d(t)", false},
        {"de", "rad/s", "its rate dtheta - dtheta_d(t)", false},
        {"wL", "m", "tip deflection w(L)", false},
        {"yL_dot", "m/s", "absolute tip velocity L dtheta + dw(L)/dt", false},
        {"wpp0", "1/m", "root curvature w''(0) (moment / EI)", false},
        {"wppL", "1/m", "tip curvature w''(L) (moment / EI)", false},
        {"wpppL", "1/m^2", "tip shear / EI, w'''(L)", false},
    };
    s.internal_signals = S::count - S::published;
    s.estimate = "m_hat";
    s.inputs = {
        {"tau", "N m", "hub torque", Limit::Torque},
        {"f", "N", "tip force", Limit::Force},
    };
    s.channels = {{"tau", "N m", false}, {"f", "N", false}, {"q", "N/m", false}};
    using R = RecordSource;
    s.records = {
        {"t", "1", true, "s", "time", R::Time},
        {"theta", "1", true, "rad", "hub angle theta", R::Plant},
        {"dtheta", "1", true, "rad/s", "hub rate", R::Plant},
        {"w", "N+1", false, "m", "deflection w(x, t) on all nodes", R::Plant},
        {"tip", "1", true, "m", "tip deflection w(L)", R::Plant},
        {"tip_velocity", "1", true, "m/s", "absolute tip velocity L dtheta + dw(L)/dt", R::Plant},
        {"tau", "1", true, "N m", "hub torque applied", R::Plant},
        {"f", "1", true, "N", "tip force applied", R::Plant},
        {"payload", "1", true, "kg", "the payload mass in effect (plant.mt, or its schedule)", R::Plant},
        {"E", "1", true, "J", "energy of the hub, link and payload (docs/plants.md)", R::Plant},
        {"m_hat", "1", true, "kg", "the law's estimate of the payload (0 for laws without one)", R::Estimate},
        {"W", "nc", false, "-", "the law's state", R::LawState},
        {"V", "1", true, "J", "Lyapunov function E + kp e^2 / 2", R::Lyapunov},
        {"dissipation", "1", true, "W", "power the structural damping takes out of E", R::Dissipation},
        {"disturbance_power", "1", true, "W", "power the disturbances put into E", R::DisturbancePower},
    };
    s.record_groups = {{"inputs", {"tau", "f"}}};
    return s;
  }();
  return sch;
}

int cells(const Config& cfg) { return cells_for(sections(cfg).plant.L, cfg.grid.dx); }

namespace {
int width_of(const RecordFieldInfo& f, int N, int nc) {
  const std::string w = f.width;
  return w == "N+1" ? N + 1 : w == "nc" ? nc : std::stoi(w);
}
// The trapezoid rule's weight of node j of 0..N (the lumped masses over rho, the strain weights).
inline double trapezoid_weight(int j, int N, double h) { return (j == 0 || j == N) ? 0.5 * h : h; }
}  // namespace

std::vector<int> record_widths(const Config& cfg, int nc) {
  std::vector<int> widths;
  for (const RecordFieldInfo& f : schema().records) widths.push_back(width_of(f, cells(cfg), nc));
  return widths;
}

int Plant::record_width(int k) const { return width_of(schema().records[k], N_, lay_.nc); }

Plant::Plant(const Config& cfg, int nc)
    : p_(sections(cfg).plant), theta_d_(sections(cfg).target.theta_d), N_(cells(cfg)),
      kp_(sections(cfg).controller.kp) {
  h_ = p_.L / N_;
  rotary_ = p_.Jt > 0.0;
  psi_ = rotary_ ? 1 + N_ : -1;
  lay_ = Layout(1 + N_ + (rotary_ ? 1 : 0), 0, nc);
  damped_ = p_.kv != 0.0 || p_.cv != 0.0;
  const DisturbanceParams& d = sections(cfg).disturbance;
  channels_ = {d.tau, d.f, d.q};
  x_.resize(N_ + 1);
  for (int j = 0; j <= N_; ++j) x_[j] = j * h_;
  const std::vector<double> shape = load_shape(d.q.shape, N_);  // the load's shape
  shape_ = Eigen::Map<const Eigen::VectorXd>(shape.data(), N_ + 1);
  payload_ = {p_.mt, p_.mt_schedule};
  c_ = p_.EI / (p_.rho * h_ * h_);
  g_ = p_.cv / p_.rho;
  half_rho_h_ = 0.5 * p_.rho * h_;
  half_cv_h_ = 0.5 * p_.cv * h_;
}

std::vector<StateBlock> Plant::blocks() const {
  const Layout& L = lay_;
  std::vector<StateBlock> b = {{"theta", 0, 1}, {"w", 1, N_}};
  if (rotary_) b.insert(b.end(), {{"psi", psi_, 1}, {"dpsi", L.rate + psi_, 1}});
  b.insert(b.end(), {{"q", 0, L.npos}, {"rates", L.rate, L.npos}, {"dtheta", L.rate, 1}, {"v", L.rate + 1, N_},
                     {"W", L.ctrl, L.nc}});
  return b;
}

std::string Plant::component_name(int i) const {
  const Layout& L = lay_;
  if (i < 0 || i >= L.n) return "?";
  if (i >= L.ctrl) return "W[" + std::to_string(i - L.ctrl) + "]";
  const bool is_rate = i >= L.rate;
  const int q = is_rate ? i - L.rate : i;
  const std::string d = is_rate ? "d" : "";
  if (q == 0) return d + "theta";
  if (q <= N_) return d + "w[" + std::to_string(q) + "]";
  return d + "psi";
}

std::vector<std::pair<std::string, std::vector<double>>> Plant::grids() const {
  return {{"x", std::vector<double>(x_.data(), x_.data() + x_.size())}};
}

void Plant::curvature(const double* y, double* k) const {
  // w at nodes 1..N is y[1..N]; the clamp: w_0 = 0, ghost w_{-1} = w_1; the tip ghost w_{N+1}:
  // free (Jt = 0) 2 w_N - w_{N-1} (w''(L) = 0), rotary w_{N-1} + 2 h psi (psi = w'(L))
  const double* __restrict w = y;  // w[j] = node j
  const int N = N_;
  const double h2 = h_ * h_;
  k[0] = (w[1] + w[1]) / h2;
  k[1] = (w[2] - 2.0 * w[1]) / h2;
  for (int j = 2; j < N; ++j) k[j] = (w[j + 1] - 2.0 * w[j] + w[j - 1]) / h2;
  const double ghost = rotary_ ? w[N - 1] + 2.0 * h_ * y[psi_] : 2.0 * w[N] - w[N - 1];
  k[N] = (ghost - 2.0 * w[N] + w[N - 1]) / h2;
}

void Plant::moment_curvature(const double* y, double* out) const {
  curvature(y, out);
  if (p_.kv == 0.0) return;
  const int N = N_;
  const double* w = y + lay_.rate;  // the rates, with the same stencil and ghosts
  const double h2 = h_ * h_, kv = p_.kv;
  out[0] += kv * (w[1] + w[1]) / h2;
  out[1] += kv * (w[2] - 2.0 * w[1]) / h2;
  for (int j = 2; j < N; ++j) out[j] += kv * (w[j + 1] - 2.0 * w[j] + w[j - 1]) / h2;
  const double ghost = rotary_ ? w[N - 1] + 2.0 * h_ * w[psi_] : 2.0 * w[N] - w[N - 1];
  out[N] += kv * (ghost - 2.0 * w[N] + w[N - 1]) / h2;
}

void Plant::signals(const double* y, double mt, Signals& s, double* kappa) const {
  const double* v = y + lay_.rate;
  s[S::theta] = y[0];
  s[S::dtheta] = v[0];
  s[S::wL] = y[N_];
  s[S::yL_dot] = p_.L * v[0] + v[N_];
  moment_curvature(y, kappa);
  s[S::wpp0] = kappa[0];
  s[S::wppL] = kappa[N_];
  s[S::wpppL] = (kappa[N_] - kappa[N_ - 1]) / h_;  // the shear on the tip's half cell
  s[S::mt] = mt;
}

void Plant::accelerations(const double* y, const Signals& s, const Inputs& law, const Loads* loads, double* acc,
                          double*, const double* kappa) const {
  static const Loads none;
  const Loads& d = loads ? *loads : none;
  const double tau = law[U::tau] + d.value[D::tau], F = law[U::f] + d.value[D::f], q = d.value[D::q];
  const double EI = p_.EI;
  // hub: Jh theta'' = EI (w'' + kv w_t'')(0) + tau
  const double ddth = (EI * s[S::wpp0] + tau) / p_.Jh;
  acc[0] = ddth;
  // interior: rho (x theta'' + w'') = -EI (w'''' + kv w_t'''') - cv y_t + q
  const double* __restrict k = kappa;
  const double* __restrict x = x_.data();
  double* __restrict a = acc;  // a[j] = node j
  const double c = c_;
  for (int j = 1; j < N_; ++j) a[j] = -c * (k[j + 1] - 2.0 * k[j] + k[j - 1]) - x[j] * ddth;
  const double* v = y + lay_.rate;
  if (g_ != 0.0)
    for (int j = 1; j < N_; ++j) a[j] -= g_ * ydot(v, j);
  if (q != 0.0)
    for (int j = 1; j < N_; ++j) a[j] += q * shape_[j] / p_.rho;
  // tip: (mt + rho h/2) y''(L) = EI w'''(L) + F on the half cell, with its drag and load
  const double yL_ddot = (EI * s[S::wpppL] + F - half_cv_h_ * s[S::yL_dot] + 0.5 * q * h_ * shape_[N_]) /
                         (s[S::mt] + half_rho_h_);
  a[N_] = yL_ddot - p_.L * ddth;
  // rotary payload: Jt (theta'' + psi'') = -EI (w'' + kv w_t'')(L)
  if (rotary_) acc[psi_] = -EI * k[N_] / p_.Jt - ddth;
}

void Plant::signals_tangent(const double*, const Signals& s, const double* dy, Signals& ds, double* dkappa) const {
  signals(dy, s[S::mt], ds, dkappa);  // linear in y
  ds[S::mt] = 0.0;
}

void Plant::accelerations_tangent(const double*, const Signals& s, const Inputs&, const Loads*, const double* dy,
                                  const Signals& ds, const Inputs& din, const Loads* dloads, double* dacc,
                                  double* dfirst, const double*, const double* dkappa) const {
  Signals at = ds;
  at[S::mt] = s[S::mt];  // the tip's mass is the payload in effect, not a direction
  accelerations(dy, at, din, dloads, dacc, dfirst, dkappa);  // linear in (y, inputs, loads)
}

double Plant::energy(const double* y, const Signals& s) const {
  const double* v = y + lay_.rate;
  double E = 0.0;
  // the curvatures themselves (signals() leaves kv's share in the scratch): formed here
  const int N = N_;
  const double h2 = h_ * h_;
  for (int j = 0; j <= N; ++j) {
    const double wjm = j == 0 ? y[1] : (j == 1 ? 0.0 : y[j - 1]);
    const double wj = j == 0 ? 0.0 : y[j];
    const double wjp = j < N ? y[j + 1] : (rotary_ ? y[N - 1] + 2.0 * h_ * y[psi_] : 2.0 * y[N] - y[N - 1]);
    const double kappa_j = (wjp - 2.0 * wj + wjm) / h2;
    const double yd = ydot(v, j), wt = trapezoid_weight(j, N, h_);
    E += wt * 0.5 * p_.rho * yd * yd + wt * 0.5 * p_.EI * kappa_j * kappa_j;
  }
  E += 0.5 * p_.Jh * v[0] * v[0] + 0.5 * s[S::mt] * s[S::yL_dot] * s[S::yL_dot];
  if (rotary_) {
    const double om = v[0] + v[psi_];
    E += 0.5 * p_.Jt * om * om;
  }
  return E;
}

double Plant::lyapunov(const double* y, const Signals& s, double*) const {
  return energy(y, s) + 0.5 * kp_ * s[S::e] * s[S::e];
}

double Plant::dissipation(const double* y, const Signals&) const {
  const double* v = y + lay_.rate;
  const int N = N_;
  double out = 0.0;
  if (p_.kv != 0.0) {
    const double h2 = h_ * h_;
    double sum = 0.0;
    for (int j = 0; j <= N; ++j) {
      const double wjm = j == 0 ? v[1] : (j == 1 ? 0.0 : v[j - 1]);
      const double wj = j == 0 ? 0.0 : v[j];
      const double wjp = j < N ? v[j + 1] : (rotary_ ? v[N - 1] + 2.0 * h_ * v[psi_] : 2.0 * v[N] - v[N - 1]);
      const double kt = (wjp - 2.0 * wj + wjm) / h2;
      sum += trapezoid_weight(j, N, h_) * kt * kt;
    }
    out += p_.kv * p_.EI * sum;
  }
  if (p_.cv != 0.0) {
    double sum = 0.0;
    for (int j = 0; j <= N; ++j) {
      const double yd = ydot(v, j);
      sum += trapezoid_weight(j, N, h_) * yd * yd;
    }
    out += p_.cv * sum;
  }
  return out;
}

double Plant::disturbance_power(const double* y, const Signals& s, const Loads& d) const {
  const double* v = y + lay_.rate;
  double P = d.value[D::tau] * s[S::dtheta] + d.value[D::f] * s[S::yL_dot];
  if (d.value[D::q] != 0.0) {
    double sum = 0.0;
    for (int j = 0; j <= N_; ++j) sum += trapezoid_weight(j, N_, h_) * shape_[j] * ydot(v, j);
    P += d.value[D::q] * sum;
  }
  return P;
}

double Plant::payload_at(double t) const { return payload_.at(t); }
std::vector<double> Plant::payloads() const { return payload_.payloads(); }
std::vector<double> Plant::change_times() const { return payload_.times(); }

std::vector<Measured> Plant::measured_positions() const {
  return {{S::theta, Noise::Angle},     {S::wL, Noise::Deflection}, {S::wpp0, Noise::Curvature},
          {S::wppL, Noise::Curvature},  {S::wpppL, Noise::Shear}};
}

std::vector<Measured> Plant::measured_rates() const { return {{S::dtheta, Noise::Rate}, {S::yL_dot, Noise::Velocity}}; }

int Plant::difference_positions(const Signals& m, double* z) const {
  z[0] = m[S::theta];
  z[1] = p_.L * m[S::theta] + m[S::wL];  // the tip's transverse position y(L)
  return 2;
}

void Plant::rates_from_differences(Signals& m, const double* z, const double* zprev, double T) const {
  m[S::dtheta] = (z[0] - zprev[0]) / T;
  m[S::yL_dot] = (z[1] - zprev[1]) / T;
}

std::vector<int> Plant::band_order() const {
  std::vector<int> order;
  for (int j = 1; j <= N_; ++j) {
    order.push_back(j);
    order.push_back(lay_.rate + j);
  }
  return order;
}

std::vector<int> Plant::border_positions(int nodes) const {
  std::vector<int> q = {0};
  for (int j = 1; j <= N_; ++j)
    if (j - 1 < nodes || j - 1 >= N_ - nodes) q.push_back(j);
  if (rotary_) q.push_back(psi_);
  return q;
}

double Plant::stencil_limit() const {
  // the stencil's highest mode, omega = 4/h^2 sqrt(EI/rho), with its damping c = kv omega^2 + cv/rho:
  // symplectic Euler on q'' = -omega^2 q - c q' is stable for dt^2 omega^2 + 2 dt c <= 4
  const double w2 = 16.0 * p_.EI / (p_.rho * h_ * h_ * h_ * h_), c = p_.kv * w2 + p_.cv / p_.rho;
  return (-c + std::sqrt(c * c + 4.0 * w2)) / w2;
}

double Plant::probe_scale(int i) const {
  const Layout& L = lay_;
  const bool angle = i == 0 || i == L.rate;
  const bool beam = (i > 0 && i < L.npos) || (i > L.rate && i < L.integ);
  return angle ? 1.0 : beam ? 0.01 : 0.1;
}

void Plant::record(const double* y, const Signals& s, const Inputs& in, double* const* rows) const {
  auto put = [&](int k, double v) {
    if (rows[k]) rows[k][0] = v;
  };
  put(1, s[S::theta]);
  put(2, s[S::dtheta]);
  if (rows[3]) {
    rows[3][0] = 0.0;  // the clamp
    std::copy(y + 1, y + 1 + N_, rows[3] + 1);
  }
  put(4, s[S::wL]);
  put(5, s[S::yL_dot]);
  put(6, in[U::tau]);
  put(7, in[U::f]);
  put(8, s[S::mt]);
  if (rows[9]) rows[9][0] = energy(y, s);
}

}  // namespace single_link
}  // namespace flexarm
