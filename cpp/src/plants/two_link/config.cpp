// The two-link arm's checks of its own sections ([plant], [target], [controller], [disturbance]) and of
// the grid on its links; core/config.cpp checks the sections every plant shares.
#include <cmath>
#include <utility>

#include "flexarm/core/errors.hpp"
#include "flexarm/plants/two_link/plant.hpp"

namespace flexarm {
namespace two_link {

void validate(const Config& cfg) {
  using namespace check;
  const Sections& s = sections(cfg);
  const PlantParams& p = s.plant;
  for (auto [name, value] : {std::pair{"plant.L1", p.L1}, {"plant.L2", p.L2}, {"plant.EI1", p.EI1},
                             {"plant.EI2", p.EI2}, {"plant.rho1", p.rho1}, {"plant.rho2", p.rho2},
                             {"plant.Jm1", p.Jm1}, {"plant.Jm2", p.Jm2}, {"plant.Jt1", p.Jt1},
                             {"plant.Jt2", p.Jt2}, {"plant.m1", p.m1}, {"plant.m2", p.m2}, {"plant.mt", p.mt}})
    positive(name, value);
  one_of("plant.tip_moment", p.tip_moment, {"free", "rotary"});
  for (auto [name, value] : {std::pair{"plant.kv1", p.kv1}, {"plant.kv2", p.kv2}, {"plant.cv1", p.cv1},
                             {"plant.cv2", p.cv2}})
    nonnegative(name, value);
  finite("target.theta1d", s.target.theta1d);
  finite("target.theta2d", s.target.theta2d);
  target(cfg.target);

  const ControllerParams& c = s.controller;
  for (auto [name, value] : {std::pair{"controller.k1", c.k1}, {"controller.k2", c.k2}, {"controller.k3", c.k3},
                             {"controller.k4", c.k4}, {"controller.k5", c.k5}, {"controller.k6", c.k6},
                             {"controller.m2_hat", c.m2_hat}, {"controller.mt_hat", c.mt_hat},
                             {"controller.m2_min", c.m2_min}, {"controller.mt_max", c.mt_max}})
    positive(name, value);
  nonnegative("controller.alpha", c.alpha);
  nonnegative("controller.gamma", c.gamma);
  positive("controller.m2_max", c.m2_max);
  one_of("controller.adapt", c.adapt, {"both", "payload"});
  positive("controller.id_lambda", c.id_lambda);
  if (!(c.id_p0 > 0 && c.id_p0 <= 1e12)) fail("controller.id_p0", "0 < id_p0 <= 1e12", fmt(c.id_p0));
  positive("controller.id_rate", c.id_rate);
  nonnegative("controller.id_forget", c.id_forget);
  if (cfg.law == "identifier" && !(c.m2_max > c.m2_min))
    fail("controller.m2_max", "greater than controller.m2_min = " + fmt(c.m2_min) + " (the identifier's range of m2_hat)",
         fmt(c.m2_max));
  if (!(c.beta > 0 && c.beta < 1)) fail("controller.beta", "0 < beta < 1", fmt(c.beta));
  const size_t K = c.W0.size();
  if (K < 1) fail("controller.W0", "at least one neuron", "[]");
  if (c.sigma.size() != K)
    fail("controller.sigma", std::to_string(K) + " widths (one per neuron, as W0)", std::to_string(c.sigma.size()) + " values");
  if (c.centers.size() != K)
    fail("controller.centers", std::to_string(K) + " rows (one per neuron, as W0)", std::to_string(c.centers.size()) + " rows");
  for (size_t j = 0; j < K; ++j) {
    const std::string idx = "[" + std::to_string(j) + "]";
    positive("controller.sigma" + idx, c.sigma[j]);
    finite("controller.W0" + idx, c.W0[j]);
    if (c.centers[j].size() != 6)
      fail("controller.centers" + idx, "6 entries (e1, e2, de1, de2, u1(L1), u2(L2))", std::to_string(c.centers[j].size()) + " entries");
    for (size_t i = 0; i < 6; ++i) finite("controller.centers" + idx + "[" + std::to_string(i) + "]", c.centers[j][i]);
  }

  cells("grid.dx (link 1)", p.L1, cfg.grid.dx);
  cells("grid.dx (link 2)", p.L2, cfg.grid.dx);
  const DisturbanceParams& d = s.disturbance;
  for (const auto& [name, ch] : {std::pair{"tau1", &d.tau1}, {"tau2", &d.tau2}, {"f1", &d.f1}, {"f2", &d.f2},
                                 {"q1", &d.q1}, {"q2", &d.q2}})
    channel(name, *ch, cfg.time.dt);
  schedule("plant.mt_schedule", p.mt_schedule, cfg.time.dt);
}

int cells1(const Config& cfg) { return cells_for(sections(cfg).plant.L1, cfg.grid.dx); }
int cells2(const Config& cfg) { return cells_for(sections(cfg).plant.L2, cfg.grid.dx); }

Config comparison() {
  Config c = Config::of("two_link");
  PlantParams& p = sections(c).plant;
  p.L1 = 0.6; p.L2 = 0.6; p.EI1 = 2; p.EI2 = 4; p.rho1 = 0.2; p.rho2 = 0.2;
  p.Jm1 = 0.05; p.Jm2 = 0.06; p.Jt1 = 0.1; p.Jt2 = 2; p.m1 = 0.6; p.m2 = 0.7; p.mt = 2;
  return c;
}

}  // namespace two_link
}  // namespace flexarm
