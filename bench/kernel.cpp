// The reference kernel of kernel.hpp. The arithmetic follows cpp/src/plants/two_link/plant.cpp, laws.cpp and
// explicit.cpp term by term, so that the two agree to round-off; what it leaves out is generality:
// ghosts by case, the other laws and tip conditions, damping, loads, the payload schedule, sampling,
// the blow-up check and the other record fields.
#include "kernel.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

#include "flexarm/plants/two_link/config.hpp"

namespace flexarm_bench {

KernelRecords run_reference_kernel(const flexarm::Config& cfg, long steps, long stride) {
  cfg.validate();
  if (std::string(cfg.kind()) != "two_link") throw std::invalid_argument("the reference kernel runs the two-link arm only");
  const flexarm::two_link::Sections& s = flexarm::two_link::sections(cfg);
  const flexarm::two_link::PlantParams& p = s.plant;
  const flexarm::two_link::ControllerParams& g = s.controller;
  if (p.tip_moment != "free" || p.kv1 != 0 || p.kv2 != 0 || p.cv1 != 0 || p.cv2 != 0 || !p.mt_schedule.empty() ||
      s.disturbance.any() || cfg.control.sampled() || cfg.law != "rbf" || cfg.target.profile != "step" ||
      cfg.time.integrator != "explicit")
    throw std::invalid_argument("the reference kernel runs the nominal explicit rbf case only");
  if (!(stride > 0)) throw std::invalid_argument("stride must be positive");
  const int N1 = flexarm::two_link::cells1(cfg), N2 = flexarm::two_link::cells2(cfg), K = static_cast<int>(g.centers.size());
  const double h1 = p.L1 / N1, h2 = p.L2 / N2, dt = cfg.time.dt;
  // state: node j of link i at u_i[j] (u_i[0] = 0, the clamp); velocities v_i
  std::vector<double> u1(N1 + 2, 0.0), u2(N2 + 2, 0.0), v1(N1 + 1, 0.0), v2(N2 + 1, 0.0);
  std::vector<double> k1(N1 + 1), k2(N2 + 1), W(g.W0), dW(K), phi(K), inv2s2(K), ctr(6 * K);
  for (int j = 0; j < K; ++j) {
    inv2s2[j] = 1.0 / (2.0 * g.sigma[j] * g.sigma[j]);
    for (int i = 0; i < 6; ++i) ctr[6 * j + i] = g.centers[j][i];
  }
  double th1 = 0, th2 = 0, w1 = 0, w2 = 0, I1 = 0, I2 = 0;
  const double c1 = p.EI1 / (p.rho1 * h1 * h1), cc2 = p.EI2 / (p.rho2 * h2 * h2);
  const double hh1 = h1 * h1, hh2 = h2 * h2, J = p.Jt1 + p.Jm2;
  KernelRecords rec;
  auto record = [&](long k) {
    rec.t.push_back(k * dt);
    rec.theta1.push_back(th1);
    rec.theta2.push_back(th2);
    rec.u1E.push_back(u1[N1]);
    rec.u2E.push_back(u2[N2]);
  };
  record(0);
  for (long k = 1; k <= steps; ++k) {
    // curvatures: clamp ghost u_{-1} = u_1; the free tip's ghost 2 u_N - u_{N-1} makes kappa_N zero
    k1[0] = (u1[1] + u1[1]) / hh1;
    for (int j = 1; j < N1; ++j) k1[j] = (u1[j + 1] - 2.0 * u1[j] + u1[j - 1]) / hh1;
    k1[N1] = ((2.0 * u1[N1] - u1[N1 - 1]) - 2.0 * u1[N1] + u1[N1 - 1]) / hh1;
    k2[0] = (u2[1] + u2[1]) / hh2;
    for (int j = 1; j < N2; ++j) k2[j] = (u2[j + 1] - 2.0 * u2[j] + u2[j - 1]) / hh2;
    k2[N2] = ((2.0 * u2[N2] - u2[N2 - 1]) - 2.0 * u2[N2] + u2[N2 - 1]) / hh2;
    // boundary signals
    const double cs = std::cos(th2), sn = std::sin(th2);
    const double z1 = p.L1 * w1 + v1[N1];
    const double z2 = p.L2 * (w1 + w2) + v2[N2] + z1 * cs;
    const double u1pp0 = k1[0], u1ppL = k1[N1], u1pppL = (k1[N1] - k1[N1 - 1]) / h1;
    const double u2pp0 = k2[0], u2ppL = k2[N2], u2pppL = (k2[N2] - k2[N2 - 1]) / h2, u2ppp0 = (k2[1] - k2[0]) / h2;
    const double a = p.rho2 * p.L2 * sn * sn + p.m2 + p.mt * sn * sn;
    const double a_dot = (p.rho2 * p.L2 + p.mt) * 2.0 * sn * cs * w2;
    const double e1 = th1 - s.target.theta1d, e2 = th2 - s.target.theta2d;
    // the network (35)-(41)
    const double in6[6] = {e1, e2, w1, w2, u1[N1], u2[N2]};
    double a_hat = 0.0;
    for (int j = 0; j < K; ++j) {
      double r2 = 0.0;
      for (int i = 0; i < 6; ++i) {
        const double d = in6[i] - ctr[6 * j + i];
        r2 += d * d;
      }
      phi[j] = std::exp(-r2 * inv2s2[j]);
      a_hat += W[j] * phi[j];
    }
    const double rate = g.alpha * (a - a_hat) + g.beta * g.k5 * z1 * z1;
    for (int j = 0; j < K; ++j) dW[j] = rate * phi[j];
    // the boundary law (31)-(34)
    const double f2 = -g.k6 * z2 - p.EI2 / p.L2 * u2ppL;
    const double C = cs * (p.EI2 * u2ppp0 + f2) - sn * w2 * (p.EI2 * I1 + I2);
    const double f1 = -g.k5 * a_hat * z1 + C - p.EI1 / p.L1 * u1ppL + p.EI2 / p.L2 * u2ppL * cs - p.EI2 * u2ppp0 * cs;
    const double tau1 = -g.k1 * e1 - g.k2 * w1 + p.EI2 * u2pp0;
    const double tau2 = -g.k3 * e2 - g.k4 * w2 - p.Jm2 * p.EI1 / J * u1ppL - p.Jt1 * p.EI2 / J * u2ppL +
                        p.Jt1 * p.L1 / J * f1 + p.EI2 * u2pp0;
    // the plant (7)-(16)
    const double ddth1 = (p.EI1 * u1pp0 + tau1) / p.Jm1;
    const double ddth2 = (p.Jm2 * p.EI1 * u1ppL + p.Jt1 * p.EI2 * u2ppL - p.Jt1 * p.L1 * f1 + (p.Jt1 + p.Jm2) * tau2) /
                         (p.Jt1 * p.Jm2);
    const double mu = 0.5 * p.rho2 * h2 * cs * cs, mu_dot = -p.rho2 * h2 * cs * sn * w2;
    const double z1dd = (p.EI1 * u1pppL + f1 - C - (a_dot + mu_dot) * z1) / (a + 0.5 * p.rho1 * h1 + mu);
    const double G3 = z1dd * cs - z1 * w2 * sn, ddth12 = ddth1 + ddth2;
    const double z2dd = (p.EI2 * u2pppL + f2) / (p.mt + 0.5 * p.rho2 * h2);
    // symplectic Euler: rates first, positions with the new rates, then I and W
    for (int j = 1; j < N1; ++j) v1[j] += dt * (-c1 * (k1[j + 1] - 2.0 * k1[j] + k1[j - 1]) - (j * h1) * ddth1);
    v1[N1] += dt * (z1dd - p.L1 * ddth1);
    for (int j = 1; j < N2; ++j) v2[j] += dt * (-cc2 * (k2[j + 1] - 2.0 * k2[j] + k2[j - 1]) - (j * h2) * ddth12 - G3);
    v2[N2] += dt * (z2dd - p.L2 * ddth12 - G3);
    w1 += dt * ddth1;
    w2 += dt * ddth2;
    th1 += dt * w1;
    th2 += dt * w2;
    for (int j = 1; j <= N1; ++j) u1[j] += dt * v1[j];
    for (int j = 1; j <= N2; ++j) u2[j] += dt * v2[j];
    I1 += dt * u2ppp0;
    I2 += dt * f2;
    for (int j = 0; j < K; ++j) W[j] += dt * dW[j];
    if (k % stride == 0) record(k);
  }
  return rec;
}

}  // namespace flexarm_bench
