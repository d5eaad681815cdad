// The single link's checks of its own sections and of the grid on its link; core/config.cpp checks the
// sections every plant shares.
#include <utility>

#include "flexarm/core/errors.hpp"
#include "flexarm/plants/single_link/plant.hpp"

namespace flexarm {
namespace single_link {

void validate(const Config& cfg) {
  using namespace check;
  const Sections& s = sections(cfg);
  const PlantParams& p = s.plant;
  for (auto [name, value] : {std::pair{"plant.L", p.L}, {"plant.EI", p.EI}, {"plant.rho", p.rho}, {"plant.Jh", p.Jh}})
    positive(name, value);
  for (auto [name, value] : {std::pair{"plant.mt", p.mt}, {"plant.Jt", p.Jt}, {"plant.kv", p.kv}, {"plant.cv", p.cv}})
    nonnegative(name, value);
  finite("target.theta_d", s.target.theta_d);
  target(cfg.target);
  const ControllerParams& c = s.controller;
  for (auto [name, value] : {std::pair{"controller.kp", c.kp}, {"controller.kd", c.kd}, {"controller.m_hat", c.m_hat},
                             {"controller.m_min", c.m_min}, {"controller.m_max", c.m_max}, {"controller.lam", c.lam},
                             {"controller.mu", c.mu}})
    positive(name, value);
  for (auto [name, value] : {std::pair{"controller.ks", c.ks}, {"controller.ka", c.ka}, {"controller.gamma", c.gamma}})
    nonnegative(name, value);
  if (!(c.m_max > c.m_min))
    fail("controller.m_max", "greater than controller.m_min = " + fmt(c.m_min) + " (the estimate's range)", fmt(c.m_max));
  if (c.m_hat < c.m_min || c.m_hat > c.m_max)
    fail("controller.m_hat", "within [m_min, m_max] = [" + fmt(c.m_min) + ", " + fmt(c.m_max) + "] kg", fmt(c.m_hat));
  check::cells("grid.dx", p.L, cfg.grid.dx);
  const DisturbanceParams& d = s.disturbance;
  for (const auto& [name, ch] : {std::pair{"tau", &d.tau}, {"f", &d.f}, {"q", &d.q}}) channel(name, *ch, cfg.time.dt);
  schedule("plant.mt_schedule", p.mt_schedule, cfg.time.dt);
}

}  // namespace single_link
}  // namespace flexarm
