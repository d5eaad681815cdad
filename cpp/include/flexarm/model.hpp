// The plant: two Euler-Bernoulli links on a uniform finite-difference grid, their joints and tips
// (docs/model.md §2, §3, §5). A Model is immutable once built, and knows the plant and its grid only: the
// target, the gains and the law belong to the control stage (control_stage.hpp).
//
// State layout (one contiguous vector, never reallocated):
//   q   = [theta1, theta2, u1[1..N1], u2[1..N2], (psi1, psi2 if rotary)]          npos entries
//   v   = rates of q                                                                npos entries
//   [I1, I2]  integral states, I1 = int u2'''(0) dt, I2 = int f2 dt                 (18), (19)
//   W   = controller state (RBF weights for "rbf"), K entries
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "flexarm/config.hpp"

namespace flexarm {

/// Offsets of the named segments of the state vector.
struct Layout {
  int N1 = 0, N2 = 0;    ///< cells per link
  bool rotary = false;   ///< tip_moment == "rotary": tip slopes psi1, psi2 are states
  int nc = 0;            ///< controller state size
  int npos = 0;          ///< number of generalised coordinates q
  int n = 0;             ///< total state size
  int theta = 0;         ///< theta1, theta2
  int u1 = 2;            ///< u1 at nodes 1..N1
  int u2 = 0;            ///< u2 at nodes 1..N2
  int psi = -1;          ///< psi1, psi2 (rotary tips only), else -1
  int rate = 0;          ///< start of the rates (= npos)
  int integ = 0;         ///< I1, I2
  int ctrl = 0;          ///< controller state

  Layout() = default;
  Layout(int N1, int N2, bool rotary, int nc);
  /// Name of state component i, e.g. "theta1", "u2[13]", "du1[4]", "I2", "W[0]".
  std::string component_name(int i) const;
};

/// Boundary measurements of the state (the signals the paper's law reads; "measured or calculated by
/// the backward difference"), the kinematic quantities (5), (6) and the true uncertain function (17).
struct Signals {
  double theta1 = 0, theta2 = 0, dtheta1 = 0, dtheta2 = 0;
  double cos2 = 1, sin2 = 0;             ///< cos(theta2), sin(theta2)
  double e1 = 0, e2 = 0;                 ///< tracking errors theta_i - theta_id(t)
  double de1 = 0, de2 = 0;               ///< their rates dtheta_i - dtheta_id(t)
  double u1E = 0, u2E = 0;               ///< tip deflections u1(L1), u2(L2)
  double z1E_dot = 0, z2E_dot = 0;       ///< absolute tip velocities (5), (6)
  double u1pp0 = 0, u1ppL = 0, u1pppL = 0;           ///< u1''(0), u1''(L1), u1'''(L1)
  double u2pp0 = 0, u2ppL = 0, u2pppL = 0, u2ppp0 = 0;  ///< u2''(0), u2''(L2), u2'''(L2), u2'''(0)
  double I1 = 0, I2 = 0;                 ///< integral states
  double b1 = 0, b2 = 0;                 ///< (18), (19): cos(theta2) I1, cos(theta2) I2
  double a = 0, a_dot = 0;               ///< TRUE a(t) (17) and its rate: an oracle input
  double mt = 0;                         ///< the payload in effect (plant.mt, or its schedule)
};

/// Joint torques and tip forces, plus the controller's estimate of a(t) (for recording).
struct Inputs {
  double tau1 = 0, tau2 = 0, f1 = 0, f2 = 0;
  double a_hat = 0;
};

/// Disturbances acting on the plant at one time (docs/model.md §3): added to the joint torques and tip
/// forces, uniform loads q along the links, and the integrals of f2 and q2 since t = 0, from which the
/// model forms D2, the impulse given to link 2 (its momentum is EI2 I1 + I2 + D2: the integral states
/// I1, I2 hold what the law knows).
struct Loads {
  double tau1 = 0, tau2 = 0, f1 = 0, f2 = 0, q1 = 0, q2 = 0;
  double f2_integral = 0, q2_integral = 0;
};

/// One channel's time course, parsed once from its configuration (no string work when evaluated).
class DisturbanceCourse {
 public:
  explicit DisturbanceCourse(const DisturbanceChannel& c);
  double value(double t) const;     ///< the disturbance at t
  double integral(double t) const;  ///< its integral from 0 to t (closed form)
  /// The times at which the course is not smooth (a start, a series' first and last point) after 0.
  std::vector<double> breaks() const;

 private:
  enum class Kind { None, Constant, Step, Sine, Noise, Series } kind_;
  double amplitude_, w_, phase_, start_;
  std::vector<double> nw_, nphase_;            // noise: angular frequencies and phases, each amplitude
  double namp_ = 0.0;                          //   amplitude sqrt(2/K) (std = amplitude)
  std::vector<double> st_, sv_, scum_;         // series: times, values, integral up to each time
};

/// C(t) = EI2 b1' + b2' = cos(theta2) (EI2 u2'''(0) + f2) - sin(theta2) dtheta2 (EI2 I1 + I2) (docs/model.md §2, §8):
/// the rate of link 2's projected transverse momentum, read by the plant (12) and the law (33).
inline double coupling_force(double EI2, const Signals& s, double f2) {
  return s.cos2 * (EI2 * s.u2ppp0 + f2) - s.sin2 * s.dtheta2 * (EI2 * s.I1 + s.I2);
}

/// The plant on its grid and nothing else: immutable after construction (what changes along a run,
/// the payload in effect and the scratch memory, is the System's Data).
class Model {
 public:
  /// Validates cfg (throws ConfigError) and keeps its plant and grid; nc is the size of the
  /// controller's state.
  Model(const Config& cfg, int nc);

  const PlantParams& plant() const { return p_; }
  /// The payload of plant.mt_schedule at time t (right-continuous: a change at t applies from t on).
  double payload_at(double t) const;
  const Layout& layout() const { return lay_; }
  double h1() const { return h1_; }
  double h2() const { return h2_; }
  const Eigen::VectorXd& x1() const { return x1_; }  ///< node positions of link 1 (N1+1)
  const Eigen::VectorXd& x2() const { return x2_; }  ///< node positions of link 2 (N2+1)

  /// Boundary signals, kinematics (5)-(6) and a(t) (17) of state y with the payload mt in effect (the
  /// tracking errors are left 0). Writes the moments / EI of both links into kappa (N1 + 1 entries of
  /// link 1, then N2 + 1 of link 2: moment_curvature()), from which the boundary signals are read. O(N).
  void signals(const double* y, double mt, Signals& s, double* kappa) const;

  /// Accelerations of q from (7)-(10), (12), (15) (and the rotary tips (16)) on the grid; writes npos
  /// entries into acc and the rates of I1, I2 into dI. s and kappa are what signals() gave for the same
  /// y. O(N).
  void accelerations(const double* y, const Signals& s, const Inputs& in, double* acc, double* dI,
                     const double* kappa, const Loads* loads = nullptr) const;

  /// Lyapunov function (65)-(68) without the network terms, trapezoid rule on the nodes (docs/model.md §7), for
  /// the joint gains k1, k3 of the law; s and kappa as signals() left them at the same state, s with its
  /// tracking errors (kappa is overwritten with the curvatures under Kelvin-Voigt damping).
  double lyapunov(const double* y, const Signals& s, double k1, double k3, double* kappa) const;

  /// The power the structural damping takes out of V at y (W, >= 0; docs/model.md §7): Kelvin-Voigt
  /// sum_j w_j EI kv (d/dt kappa_j)^2 on V's strain weights, and the drag sum_j cv m_j zdot_j^2 on its
  /// lumped masses (link 2's nodes moving across link 2, its root at z1E_dot cos theta2). O(N).
  double dissipation(const double* y, const Signals& s) const;
  /// The power the disturbances d put into V at y (W; docs/model.md §7): each load times the velocity
  /// it works on, and the share of link 2's loads that the coupling force C carries to link 1's tip,
  /// -z1E_dot (cos theta2 (d_f2 + Q2) - sin theta2 theta2_dot D2). O(N).
  double disturbance_power(const double* y, const Signals& s, const Loads& d) const;

  /// Curvatures kappa_j, j = 0..N, of link (1 or 2) into out (N+1 entries).
  void curvature(const double* y, int link, double* out) const;
  /// Moments / EI, kappa_j + kv kappa_t,j (Kelvin-Voigt damping; = curvature() when kv = 0), into out.
  void moment_curvature(const double* y, int link, double* out) const;

  /// Deflections of link (1 or 2) at all nodes 0..N into out (node 0 is clamped: 0).
  void deflection(const double* y, int link, double* out) const;

 private:
  PlantParams p_;
  Layout lay_;
  double h1_, h2_;
  Eigen::VectorXd x1_, x2_;
  Eigen::VectorXd shape1_, shape2_;  // the loads' shape factors at the nodes (1: uniform)
  double loaded2_ = 0.0;             // sum over link 2's nodes 1..N of (cell) x shape: Q2 = q2 loaded2_
  /// The absolute transverse velocity of node j (0..N) of link 1 and of link 2 (its root moving at
  /// z1E_dot cos theta2), from the rates v = y + rate and the signals s of the same state.
  double zdot1(const double* v, const Signals& s, int j) const {
    return x1_[j] * s.dtheta1 + (j == 0 ? 0.0 : v[lay_.u1 + j - 1]);
  }
  double zdot2(const double* v, const Signals& s, int j) const {
    return x2_[j] * (s.dtheta1 + s.dtheta2) + (j == 0 ? 0.0 : v[lay_.u2 + j - 1]) + s.z1E_dot * s.cos2;
  }
  // constant coefficients of accelerations() and signals(), formed once (the same products, in the
  // same order, as written out there)
  struct Coefficients {
    double c1, g1, c2, g2;                    // EI/(rho h^2) and cv/rho of the interiors
    double Jm2EI1, Jt1EI2, Jt1L1, J, Jt1Jm2;  // of (10): Jm2 EI1, Jt1 EI2, Jt1 L1, Jt1 + Jm2, Jt1 Jm2
    double half_rho1h1, half_rho2h2, neg_rho2h2, half_cv1h1, half_cv2h2, rho2L2;
  } k_;
};

}  // namespace flexarm
