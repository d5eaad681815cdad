// The two-link arm's own configuration sections (docs/model.md §1): [plant], [target], [controller] and
// [disturbance]'s fields of plant.kind = "two_link". Defaults are the paper's nominal case, eq. (80)-(85).
// The fields every plant shares (plant.kind, controller.kind and params, target.profile and ramp_time)
// are the core's (core/config.hpp).
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "flexarm/core/config.hpp"

namespace flexarm {
namespace two_link {

/// Physical parameters of the two flexible links, joints, tips and payload (eq. 80; Tables 1-2).
struct PlantParams {
  double L1 = 0.6, L2 = 0.8;      ///< link lengths (m)
  double EI1 = 3.5, EI2 = 4.0;    ///< flexural rigidities (N m^2)
  double rho1 = 0.2, rho2 = 0.2;  ///< linear densities (kg/m)
  double Jm1 = 0.2, Jm2 = 0.2;    ///< motor (hub) inertias (kg m^2)
  double Jt1 = 0.6, Jt2 = 2.0;    ///< tip rotary inertias (kg m^2); Jt2 includes the payload
  double m1 = 0.55;               ///< motor-1 mass (kg); does not enter the model
  double m2 = 0.65;               ///< joint-2 mass, true value (kg); uncertain to the controller
  double mt = 2.0;                ///< payload mass, true value (kg); uncertain to the controller
  std::string tip_moment = "free";  ///< "free" (u''(L) = 0) or "rotary" (tip inertias Jt1, Jt2)
  double kv1 = 0.0, kv2 = 0.0;    ///< Kelvin-Voigt damping (s): moment EI (u'' + kv u_t'')
  double cv1 = 0.0, cv2 = 0.0;    ///< viscous damping (N s/m^2) on the absolute transverse velocity
  /// payload changes {t, mt}: from time t (a multiple of dt, increasing) the payload is mt (kg)
  std::vector<std::vector<double>> mt_schedule;

  template <class V> void visit(V&& v) {
    v("L1", L1); v("L2", L2); v("EI1", EI1); v("EI2", EI2); v("rho1", rho1); v("rho2", rho2);
    v("Jm1", Jm1); v("Jm2", Jm2); v("Jt1", Jt1); v("Jt2", Jt2); v("m1", m1); v("m2", m2); v("mt", mt);
    v("tip_moment", tip_moment); v("kv1", kv1); v("kv2", kv2); v("cv1", cv1); v("cv2", cv2);
    v("mt_schedule", mt_schedule);
  }
};

/// Desired joint angles (rad); theta2d is relative to link 1 (the profile is the core's TargetProfile).
struct TargetAngles {
  double theta1d = 0.5, theta2d = 1.0;
  template <class V> void visit(V&& v) { v("theta1d", theta1d); v("theta2d", theta2d); }
};

/// Gains (31)-(34) and RBF network (35)-(41), (83)-(85) of the arm's built-in laws (laws.hpp).
struct ControllerParams {
  double k1 = 600, k2 = 350, k3 = 600, k4 = 520, k5 = 10, k6 = 8;
  double alpha = 7.3, beta = 0.21;  ///< adaptation constants of (41)
  std::vector<double> sigma = std::vector<double>(6, 2000.0);  ///< Gaussian width per neuron (84)
  std::vector<std::vector<double>> centers = {{1, 1, 0, 0, 1, 1}, {2, 1, 0, 0, 1, 2}, {1, 1, 0, 0, 3, 2},
                                              {3, 1, 1, 2, 0, 1}, {2, 1, 2, 2, 1, 0}, {1, 1, 0, 0, 2, 1}};
  std::vector<double> W0 = std::vector<double>(6, 0.05);  ///< initial weights (83)
  double m2_hat = 0.58, mt_hat = 2.5;  ///< fixed estimates of the pure boundary controller
  double m2_min = 0.58, mt_max = 2.5;  ///< estimate bounds of the gain condition (72)
  double gamma = 0.21;                 ///< adaptation gain of "adaptive" (kg s^2/m^2)
  double m2_max = 1.0;                 ///< upper bound of the adapted m2_hat of "adaptive" (kg)
  std::string adapt = "both";          ///< "adaptive" adapts "both" (m2_hat, mt_hat) or the "payload" only
  double id_lambda = 0.2;              ///< filter bandwidth of "identifier" (1/s)
  double id_p0 = 1e5;                  ///< initial covariance of "identifier" (s/m^2): the regularisation
  double id_forget = 0.0;              ///< covariance resetting rate of "identifier" (1/s)
  double id_rate = 200.0;              ///< normalisation of "identifier": no estimate moves faster (1/s)

  template <class V> void visit(V&& v) {
    v("k1", k1); v("k2", k2); v("k3", k3); v("k4", k4); v("k5", k5); v("k6", k6);
    v("alpha", alpha); v("beta", beta); v("sigma", sigma); v("centers", centers); v("W0", W0);
    v("m2_hat", m2_hat); v("mt_hat", mt_hat); v("m2_min", m2_min); v("mt_max", mt_max);
    v("gamma", gamma); v("m2_max", m2_max); v("adapt", adapt);
    v("id_lambda", id_lambda); v("id_p0", id_p0); v("id_forget", id_forget); v("id_rate", id_rate);
  }
};

/// Disturbances on each joint torque, each tip force and along each link (per unit length).
struct DisturbanceParams {
  DisturbanceChannel tau1, tau2, f1, f2, q1, q2;
  bool any() const { return tau1.active() || tau2.active() || f1.active() || f2.active() || q1.active() || q2.active(); }
  template <class V> void visit(V&& v) {
    visit_channels(v, {{"tau1", &tau1}, {"tau2", &tau2}, {"f1", &f1}, {"f2", &f2}, {"q1", &q1}, {"q2", &q2}});
  }
};

/// The arm's sections, as its registry entry makes them (Config::of("two_link")).
struct Sections final : PlantSectionsOf<Sections> {
  PlantParams plant;
  TargetAngles target;
  ControllerParams controller;
  DisturbanceParams disturbance;

  const char* kind() const override { return "two_link"; }
};

/// The arm's sections of cfg (a std::logic_error if cfg is another plant's).
inline const Sections& sections(const Config& cfg) { return cfg.sections<Sections>(); }
inline Sections& sections(Config& cfg) { return cfg.sections<Sections>(); }
const Sections& sections(const Config&& cfg) = delete;  ///< (a temporary's sections would dangle)
/// Cells of link 1 and of link 2 on cfg's grid.
int cells1(const Config& cfg);
int cells2(const Config& cfg);
/// The comparison with pure boundary control, Tables 1-2 (a named case of the plant's registry entry).
Config comparison();

}  // namespace two_link
}  // namespace flexarm
