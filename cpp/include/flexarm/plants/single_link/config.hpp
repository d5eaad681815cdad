// The single link's own configuration sections (docs/plants.md): [plant], [target], [controller] and
// [disturbance]'s fields of plant.kind = "single_link". The fields every plant shares (plant.kind,
// controller.kind and params, target.profile and ramp_time) are the core's (core/config.hpp).
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "flexarm/core/config.hpp"

namespace flexarm {
namespace single_link {

/// A hub of inertia Jh, one Euler-Bernoulli link, a tip payload of mass mt and rotary inertia Jt.
struct PlantParams {
  double L = 0.8;     ///< link length (m)
  double EI = 4.0;    ///< flexural rigidity (N m^2)
  double rho = 0.2;   ///< linear density (kg/m)
  double Jh = 0.2;    ///< hub inertia (kg m^2)
  double mt = 0.5;    ///< payload mass, true value (kg); unknown to the adaptive law
  double Jt = 0.0;    ///< payload rotary inertia (kg m^2); 0: a point mass, w''(L) = 0
  double kv = 0.0;    ///< Kelvin-Voigt damping (s): moment EI (w'' + kv w_t'')
  double cv = 0.0;    ///< viscous damping (N s/m^2) on the absolute transverse velocity
  /// payload changes {t, mt}: from time t (a multiple of dt, increasing) the payload is mt (kg)
  std::vector<std::vector<double>> mt_schedule;
  template <class V> void visit(V&& v) {
    v("L", L); v("EI", EI); v("rho", rho); v("Jh", Jh); v("mt", mt); v("Jt", Jt); v("kv", kv); v("cv", cv);
    v("mt_schedule", mt_schedule);
  }
};

/// The target hub angle (rad) (the profile is the core's TargetProfile).
struct TargetAngle {
  double theta_d = 0.5;
  template <class V> void visit(V&& v) { v("theta_d", theta_d); }
};

/// The link's built-in laws (laws.hpp): "classical" tau = -kp e - kd de, F = -ks ydot(L); "pd" the hub
/// PD alone; "adaptive" tau as "classical", F = -ka m_hat ydot(L) with m_hat estimated from the tip
/// balance (filter bandwidth lam, gain gamma, normalisation mu, bounds m_min, m_max).
struct ControllerParams {
  double kp = 20.0;    ///< hub position gain (N m/rad)
  double kd = 5.0;     ///< hub rate gain (N m s/rad)
  double ks = 2.0;     ///< tip velocity gain of "classical" (N s/m)
  double ka = 4.0;     ///< mass-normalised tip damping of "adaptive" (1/s)
  double m_hat = 0.2;  ///< initial payload estimate of "adaptive" (kg)
  double m_min = 0.05, m_max = 5.0;  ///< bounds of the estimate (kg)
  double gamma = 5.0;  ///< adaptation rate (1/s)
  double lam = 20.0;   ///< filter bandwidth of the tip balance (1/s)
  double mu = 0.01;    ///< normalisation of the adaptation ((m/s^2)^2)
  template <class V> void visit(V&& v) {
    v("kp", kp); v("kd", kd); v("ks", ks); v("ka", ka); v("m_hat", m_hat); v("m_min", m_min); v("m_max", m_max);
    v("gamma", gamma); v("lam", lam); v("mu", mu);
  }
};

/// Disturbances on the hub torque (tau), on the tip force (f) and along the link (q, per unit length).
struct DisturbanceParams {
  DisturbanceChannel tau, f, q;
  template <class V> void visit(V&& v) { visit_channels(v, {{"tau", &tau}, {"f", &f}, {"q", &q}}); }
};

/// The link's sections, as its registry entry makes them (Config::of("single_link")).
struct Sections final : PlantSectionsOf<Sections> {
  PlantParams plant;
  TargetAngle target;
  ControllerParams controller;
  DisturbanceParams disturbance;

  const char* kind() const override { return "single_link"; }
};

/// The link's sections of cfg (a std::logic_error if cfg is another plant's).
inline const Sections& sections(const Config& cfg) { return cfg.sections<Sections>(); }
inline Sections& sections(Config& cfg) { return cfg.sections<Sections>(); }
const Sections& sections(const Config&& cfg) = delete;  ///< (a temporary's sections would dangle)

}  // namespace single_link
}  // namespace flexarm
