// The paper's plant, plant.kind = "two_link": two Euler-Bernoulli links on a uniform finite-difference
// grid, their joints and tips (docs/model.md §2, §3, §5). Immutable once built: the payload in effect
// and the scratch memory are the System's Data.
//
// State layout (one contiguous vector, never reallocated):
//   q   = [theta1, theta2, u1[1..N1], u2[1..N2], (psi1, psi2 if rotary)]          npos entries
//   v   = rates of q                                                                npos entries
//   [I1, I2]  integral states, I1 = int u2'''(0) dt, I2 = int f2 dt                 (18), (19)
//   W   = controller state (RBF weights for "rbf"), nc entries
//
// The names of its signals (S), inputs (U) and disturbance channels (D) are this plant's own: only its
// files and its laws (laws.hpp) use them.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "flexarm/core/config.hpp"
#include "flexarm/core/plant.hpp"
#include "flexarm/plants/two_link/config.hpp"

namespace flexarm {
namespace two_link {

/// The signals: the published measurements (the order of MEASUREMENTS), then internal entries.
struct S {
  enum : int {
    theta1, theta2, dtheta1, dtheta2,  ///< joint angles (theta2 relative to link 1) and rates
    e1, e2, de1, de2,                  ///< tracking errors theta_i - theta_id(t) and their rates
    u1E, u2E,                          ///< tip deflections u1(L1), u2(L2)
    z1E_dot, z2E_dot,                  ///< absolute tip velocities (5), (6)
    u1pp0, u1ppL, u1pppL,              ///< u1''(0), u1''(L1), u1'''(L1)
    u2pp0, u2ppL, u2pppL, u2ppp0,      ///< u2''(0), u2''(L2), u2'''(L2), u2'''(0)
    I1, I2,                            ///< integral states
    b1, b2,                            ///< (18), (19): cos(theta2) I1, cos(theta2) I2
    a, a_dot,                          ///< TRUE a(t) (17) and its rate: an oracle input
    published,
    cos2 = published, sin2,            ///< cos(theta2), sin(theta2)
    mt,                                ///< the payload in effect (plant.mt, or its schedule)
    count
  };
};
/// The inputs: joint torques and tip forces.
struct U {
  enum : int { tau1, tau2, f1, f2, count };
};
/// The disturbance channels.
struct D {
  enum : int { tau1, tau2, f1, f2, q1, q2, count };
};

/// The schema of the plant (measurements, inputs, channels, records).
const PlantSchema& schema();
/// Checks the arm's own sections and its links' grid (ConfigError naming the field; config.cpp).
void validate(const Config& cfg);

/// C(t) = EI2 b1' + b2' = cos(theta2) (EI2 u2'''(0) + f2) - sin(theta2) dtheta2 (EI2 I1 + I2) (docs/model.md §2, §8):
/// the rate of link 2's projected transverse momentum, read by the plant (12) and the law (33).
inline double coupling_force(double EI2, const Signals& s, double f2) {
  return s[S::cos2] * (EI2 * s[S::u2ppp0] + f2) - s[S::sin2] * s[S::dtheta2] * (EI2 * s[S::I1] + s[S::I2]);
}

/// The tangent of coupling_force() at (s, f2) in the direction (ds, df2).
inline double coupling_force_tangent(double EI2, const Signals& s, const Signals& ds, double f2, double df2) {
  return ds[S::cos2] * (EI2 * s[S::u2ppp0] + f2) + s[S::cos2] * (EI2 * ds[S::u2ppp0] + df2) -
         (ds[S::sin2] * s[S::dtheta2] + s[S::sin2] * ds[S::dtheta2]) * (EI2 * s[S::I1] + s[S::I2]) -
         s[S::sin2] * s[S::dtheta2] * (EI2 * ds[S::I1] + ds[S::I2]);
}

/// Offsets of the two-link arm's blocks in the state vector.
struct Offsets {
  int N1 = 0, N2 = 0;    ///< cells per link
  bool rotary = false;   ///< tip_moment == "rotary": tip slopes psi1, psi2 are states
  int theta = 0;         ///< theta1, theta2
  int u1 = 2;            ///< u1 at nodes 1..N1
  int u2 = 0;            ///< u2 at nodes 1..N2
  int psi = -1;          ///< psi1, psi2 (rotary tips only), else -1
};

class Plant final : public flexarm::Plant {
 public:
  /// The plant and grid of a validated cfg; nc is the size of the law's state.
  Plant(const Config& cfg, int nc);

  const char* kind() const override { return "two_link"; }
  const PlantSchema& schema() const override { return two_link::schema(); }
  const PlantParams& params() const { return p_; }
  const Offsets& offsets() const { return off_; }
  double h1() const { return h1_; }
  double h2() const { return h2_; }
  const Eigen::VectorXd& x1() const { return x1_; }  ///< node positions of link 1 (N1+1)
  const Eigen::VectorXd& x2() const { return x2_; }  ///< node positions of link 2 (N2+1)

  std::vector<StateBlock> blocks() const override;
  std::string component_name(int i) const override;
  std::vector<std::pair<std::string, std::vector<double>>> grids() const override;

  /// Scratch: the moments / EI of both links (N1 + 1 entries of link 1, then N2 + 1 of link 2).
  int scratch_size() const override { return off_.N1 + off_.N2 + 2; }
  /// Boundary signals, kinematics (5)-(6) and a(t) (17); writes the moments / EI of both links into
  /// the scratch (moment_curvature()), from which the boundary signals are read. O(N).
  void signals(const double* y, double mt, Signals& s, double* kappa) const override;
  /// Accelerations of q from (7)-(10), (12), (15) (and the rotary tips (16)) on the grid; the rates of
  /// I1, I2 into dI. O(N).
  void accelerations(const double* y, const Signals& s, const Inputs& in, const Loads* loads, double* acc, double* dI,
                     const double* kappa) const override;
  /// Their tangents (docs/model.md §5): the moments and boundary signals are linear in y; the joint
  /// geometry (cos theta2, the tip-1 mass a + mu, the coupling force C, G3) is differentiated by hand.
  void signals_tangent(const double* y, const Signals& s, const double* dy, Signals& ds,
                       double* dkappa) const override;
  void accelerations_tangent(const double* y, const Signals& s, const Inputs& in, const Loads* loads, const double* dy,
                             const Signals& ds, const Inputs& din, const Loads* dloads, double* dacc, double* ddI,
                             const double* kappa, const double* dkappa) const override;
  /// Lyapunov function (65)-(68) without the network terms, trapezoid rule on the nodes (docs/model.md
  /// §7), for the joint gains k1, k3 of the law (kappa is overwritten with the curvatures under
  /// Kelvin-Voigt damping).
  double lyapunov(const double* y, const Signals& s, double* kappa) const override;
  bool damped() const override { return damped_; }
  /// Kelvin-Voigt sum_j w_j EI kv (d/dt kappa_j)^2 on V's strain weights, and the drag sum_j cv m_j
  /// zdot_j^2 on its lumped masses (link 2's nodes moving across link 2, its root at z1E_dot cos theta2).
  double dissipation(const double* y, const Signals& s) const override;
  /// Each load times the velocity it works on, and the share of link 2's loads that the coupling force
  /// C carries to link 1's tip, -z1E_dot (cos theta2 (d_f2 + Q2) - sin theta2 theta2_dot D2). O(N).
  double disturbance_power(const double* y, const Signals& s, const Loads& d) const override;

  double payload_at(double t) const override;
  std::vector<double> payloads() const override;
  bool scheduled() const override { return !p_.mt_schedule.empty(); }
  std::vector<double> change_times() const override;
  std::vector<DisturbanceChannel> disturbance_channels() const override;

  std::vector<Joint> joints() const override;
  std::vector<double> targets() const override { return {theta1d_, theta2d_}; }
  std::vector<Measured> measured_positions() const override;
  std::vector<Measured> measured_rates() const override;
  void derive(Signals& m) const override;
  int difference_positions(const Signals& m, double* z) const override;
  void rates_from_differences(Signals& m, const double* z, const double* zprev, double T) const override;

  std::vector<int> band_order() const override;
  int band_width() const override { return 5; }
  std::vector<int> border_positions(int nodes) const override;
  double stencil_limit() const override;
  double probe_scale(int i) const override;

  int record_width(int k) const override;
  void record(const double* y, const Signals& s, const Inputs& in, double* const* rows) const override;

  /// Curvatures kappa_j, j = 0..N, of link (1 or 2) into out (N+1 entries).
  void curvature(const double* y, int link, double* out) const;
  /// Moments / EI, kappa_j + kv kappa_t,j (Kelvin-Voigt damping; = curvature() when kv = 0), into out.
  void moment_curvature(const double* y, int link, double* out) const;
  /// The moments / EI of both links into kappa (scratch_size() entries) and the boundary signals read
  /// from them (u1''(0) ... u2'''(0)) into s: linear in y, so signals_tangent() uses it on a direction.
  void boundary_signals(const double* y, Signals& s, double* kappa) const;
  /// The signals that are entries of the state (angles, rates, tip deflections) into s.
  void state_signals(const double* y, Signals& s) const;
  /// Deflections of link (1 or 2) at all nodes 0..N into out (node 0 is clamped: 0).
  void deflection(const double* y, int link, double* out) const;

 private:
  PlantParams p_;
  Offsets off_;
  double h1_, h2_;
  double theta1d_, theta2d_;
  double k1_, k3_;  // the law's joint gains, in V
  bool damped_;
  std::vector<DisturbanceChannel> channels_;
  PayloadSchedule payload_;
  Eigen::VectorXd x1_, x2_;
  Eigen::VectorXd shape1_, shape2_;  // the loads' shape factors at the nodes (1: uniform)
  double loaded2_ = 0.0;             // sum over link 2's nodes 1..N of (cell) x shape: Q2 = q2 loaded2_
  /// The absolute transverse velocity of node j (0..N) of link 1 and of link 2 (its root moving at
  /// z1E_dot cos theta2), from the rates v = y + rate and the signals s of the same state.
  double zdot1(const double* v, const Signals& s, int j) const {
    return x1_[j] * s[S::dtheta1] + (j == 0 ? 0.0 : v[off_.u1 + j - 1]);
  }
  double zdot2(const double* v, const Signals& s, int j) const {
    return x2_[j] * (s[S::dtheta1] + s[S::dtheta2]) + (j == 0 ? 0.0 : v[off_.u2 + j - 1]) + s[S::z1E_dot] * s[S::cos2];
  }
  // constant coefficients of accelerations() and signals(), formed once (the same products, in the
  // same order, as written out there)
  struct Coefficients {
    double c1, g1, c2, g2;                    // EI/(rho h^2) and cv/rho of the interiors
    double Jm2EI1, Jt1EI2, Jt1L1, J, Jt1Jm2;  // of (10): Jm2 EI1, Jt1 EI2, Jt1 L1, Jt1 + Jm2, Jt1 Jm2
    double half_rho1h1, half_rho2h2, neg_rho2h2, half_cv1h1, half_cv2h2, rho2L2;
  } k_;
};

/// The width of each record field (schema().records) for grid cells N1, N2 and a law state of nc entries.
std::vector<int> record_widths(int N1, int N2, int nc);

}  // namespace two_link
}  // namespace flexarm
