// Controllers: MODEL.md §4.
#include "flexarm/controller.hpp"

#include <cmath>

#include "flexarm/errors.hpp"

namespace flexarm {

RbfNetwork::RbfNetwork(const std::vector<std::vector<double>>& centers, const std::vector<double>& sigma) {
  const int K = static_cast<int>(centers.size());
  const int d = K ? static_cast<int>(centers[0].size()) : 0;
  if (K == 0 || static_cast<int>(sigma.size()) != K) throw ConfigError("RbfNetwork: expected one width per center");
  centers_.resize(K, d);
  inv_two_sigma2_.resize(K);
  for (int j = 0; j < K; ++j) {
    if (static_cast<int>(centers[j].size()) != d) throw ConfigError("RbfNetwork: all centers need the same dimension");
    for (int i = 0; i < d; ++i) centers_(j, i) = centers[j][i];
    inv_two_sigma2_[j] = 1.0 / (2.0 * sigma[j] * sigma[j]);
  }
}

void RbfNetwork::basis(const double* p, double* phi) const {
  const int K = neurons(), d = inputs();
  for (int j = 0; j < K; ++j) {
    double r2 = 0.0;
    for (int i = 0; i < d; ++i) {
      const double diff = p[i] - centers_(j, i);
      r2 += diff * diff;
    }
    phi[j] = std::exp(-r2 * inv_two_sigma2_[j]);  // Gaussian of (35)-(36)
  }
}

Inputs boundary_law(const Config& cfg, const Signals& m, double a_hat) {
  const PlantParams& p = cfg.plant;
  const ControllerParams& g = cfg.controller;
  const double c2 = m.cos2;
  Inputs in;
  in.a_hat = a_hat;
  in.f2 = -g.k6 * m.z2E_dot - p.EI2 / p.L2 * m.u2ppL;  // (34)
  const double C = coupling_force(p, m, in.f2);      // EI2 b1' + b2', MODEL §8
  in.f1 = -g.k5 * a_hat * m.z1E_dot + C - p.EI1 / p.L1 * m.u1ppL + p.EI2 / p.L2 * m.u2ppL * c2 -
          p.EI2 * m.u2ppp0 * c2;  // (33)
  in.tau1 = -g.k1 * m.e1 - g.k2 * m.de1 + p.EI2 * m.u2pp0;  // (31)
  const double J = p.Jt1 + p.Jm2;
  in.tau2 = -g.k3 * m.e2 - g.k4 * m.de2 - p.Jm2 * p.EI1 / J * m.u1ppL - p.Jt1 * p.EI2 / J * m.u2ppL +
            p.Jt1 * p.L1 / J * in.f1 + p.EI2 * m.u2pp0;  // (32)
  return in;
}

namespace {

class RbfController final : public Controller {
 public:
  explicit RbfController(const Config& cfg)
      : cfg_(cfg), net_(cfg.controller.centers, cfg.controller.sigma), phi_(net_.neurons()) {}
  std::string name() const override { return "rbf"; }
  int state_size() const override { return net_.neurons(); }
  void initial_state(double* xc) const override {
    const auto& W0 = cfg_.controller.W0;
    for (int j = 0; j < net_.neurons(); ++j) xc[j] = W0[j];  // (83)
  }
  Inputs compute(const Signals& m, const double* W, double* dW) const override {
    const ControllerParams& g = cfg_.controller;
    const double p[6] = {m.e1, m.e2, m.de1, m.de2, m.u1E, m.u2E};  // network input, (40)
    net_.basis(p, phi_.data());
    double a_hat = 0.0;
    for (int j = 0; j < net_.neurons(); ++j) a_hat += W[j] * phi_[j];  // (37)
    const double rate = g.alpha * (m.a - a_hat) + g.beta * g.k5 * m.z1E_dot * m.z1E_dot;  // (41), a_tilde = a - a_hat
    for (int j = 0; j < net_.neurons(); ++j) dW[j] = rate * phi_[j];
    return boundary_law(cfg_, m, a_hat);
  }

 private:
  Config cfg_;
  RbfNetwork net_;
  mutable std::vector<double> phi_;  // scratch: one controller per simulator
};

class FixedEstimateController final : public Controller {
 public:
  explicit FixedEstimateController(const Config& cfg) : cfg_(cfg) {}
  std::string name() const override { return "boundary"; }
  Inputs compute(const Signals& m, const double*, double*) const override {
    const PlantParams& p = cfg_.plant;
    const ControllerParams& g = cfg_.controller;
    const double s2 = m.sin2;
    const double a_hat = p.rho2 * p.L2 * s2 * s2 + g.m2_hat + g.mt_hat * s2 * s2;  // (17) with estimates
    return boundary_law(cfg_, m, a_hat);
  }

 private:
  Config cfg_;
};

class PdController final : public Controller {
 public:
  explicit PdController(const Config& cfg) : cfg_(cfg) {}
  std::string name() const override { return "pd"; }
  Inputs compute(const Signals& m, const double*, double*) const override {
    const ControllerParams& g = cfg_.controller;
    Inputs in;
    in.tau1 = -g.k1 * m.e1 - g.k2 * m.de1;
    in.tau2 = -g.k3 * m.e2 - g.k4 * m.de2;
    return in;
  }

 private:
  Config cfg_;
};

class NoController final : public Controller {
 public:
  std::string name() const override { return "none"; }
  Inputs compute(const Signals&, const double*, double*) const override { return Inputs{}; }
};

}  // namespace

std::unique_ptr<Controller> make_controller(const Config& cfg) {
  const std::string& kind = cfg.controller.kind;
  if (kind == "rbf") return std::make_unique<RbfController>(cfg);
  if (kind == "boundary") return std::make_unique<FixedEstimateController>(cfg);
  if (kind == "pd") return std::make_unique<PdController>(cfg);
  if (kind == "none") return std::make_unique<NoController>();
  throw ConfigError("controller.kind = '" + kind + "' is not valid: expected one of 'rbf', 'boundary', 'pd', 'none'");
}

}  // namespace flexarm
