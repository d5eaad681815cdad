// The single flexible link with a tip payload, plant.kind = "single_link" (docs/plants.md): a hub of
// inertia Jh, one Euler-Bernoulli link of length L clamped to it, a payload of mass mt (and rotary
// inertia Jt) at the tip, a hub torque and a tip force, on the same finite-difference grid as the
// two-link arm's links. Immutable once built.
//
// State layout:
//   q = [theta, w[1..N], (psi if Jt > 0)]      npos entries (psi: the tip slope w'(L))
//   v = rates of q                             npos entries
//   W = the law's state, nc entries            (no first-order states of the plant's own)
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "flexarm/core/config.hpp"
#include "flexarm/plants/single_link/config.hpp"
#include "flexarm/core/plant.hpp"

namespace flexarm {
namespace single_link {

/// The signals: the published measurements, then internal entries.
struct S {
  enum : int {
    theta, dtheta,  ///< hub angle and rate
    e, de,          ///< tracking error theta - theta_d(t) and its rate
    wL,             ///< tip deflection w(L)
    yL_dot,         ///< absolute tip velocity L theta' + w'(L) (transverse)
    wpp0, wppL,     ///< moments / EI at the root and the tip: w''(0), w''(L) (with Kelvin-Voigt: + kv w_t'')
    wpppL,          ///< shear / EI at the tip: w'''(L)
    published,
    mt = published,  ///< the payload in effect
    count
  };
};
/// The inputs: hub torque and tip force.
struct U {
  enum : int { tau, f, count };
};
/// The disturbance channels: on the hub torque, on the tip force, and a load along the link.
struct D {
  enum : int { tau, f, q, count };
};

const PlantSchema& schema();
/// Checks the link's sections and its grid (ConfigError naming the field; config.cpp).
void validate(const Config& cfg);
/// Cells of the link at grid.dx.
int cells(const Config& cfg);
/// The width of each record field (schema().records) on cfg's grid with a law state of nc entries.
std::vector<int> record_widths(const Config& cfg, int nc);

class Plant final : public flexarm::Plant {
 public:
  Plant(const Config& cfg, int nc);

  const char* kind() const override { return "single_link"; }
  const PlantSchema& schema() const override { return single_link::schema(); }
  const PlantParams& params() const { return p_; }
  int N() const { return N_; }
  double h() const { return h_; }
  bool rotary() const { return rotary_; }

  std::vector<StateBlock> blocks() const override;
  std::string component_name(int i) const override;
  std::vector<std::pair<std::string, std::vector<double>>> grids() const override;

  /// Scratch: the moments / EI at nodes 0..N.
  int scratch_size() const override { return N_ + 1; }
  void signals(const double* y, double mt, Signals& s, double* kappa) const override;
  void accelerations(const double* y, const Signals& s, const Inputs& in, const Loads* loads, double* acc,
                     double* dfirst, const double* kappa) const override;
  /// V = E + kp e^2 / 2: the discrete energy (energy()) and the hub PD's spring on the tracking error.
  /// The single link is linear in (y, inputs, loads) at a given payload: its tangents are signals()
  /// and accelerations() themselves, applied to the direction.
  void signals_tangent(const double* y, const Signals& s, const double* dy, Signals& ds,
                       double* dkappa) const override;
  void accelerations_tangent(const double* y, const Signals& s, const Inputs& in, const Loads* loads, const double* dy,
                             const Signals& ds, const Inputs& din, const Loads* dloads, double* dacc, double* dfirst,
                             const double* kappa, const double* dkappa) const override;
  double lyapunov(const double* y, const Signals& s, double* kappa) const override;
  bool damped() const override { return damped_; }
  double dissipation(const double* y, const Signals& s) const override;
  double disturbance_power(const double* y, const Signals& s, const Loads& d) const override;

  double payload_at(double t) const override;
  std::vector<double> payloads() const override;
  bool scheduled() const override { return !p_.mt_schedule.empty(); }
  std::vector<double> change_times() const override;
  std::vector<DisturbanceChannel> disturbance_channels() const override { return channels_; }

  std::vector<Joint> joints() const override { return {{S::theta, S::dtheta, S::e, S::de}}; }
  std::vector<double> targets() const override { return {theta_d_}; }
  std::vector<Measured> measured_positions() const override;
  std::vector<Measured> measured_rates() const override;
  void derive(Signals&) const override {}
  int difference_positions(const Signals& m, double* z) const override;
  void rates_from_differences(Signals& m, const double* z, const double* zprev, double T) const override;

  std::vector<int> band_order() const override;
  int band_width() const override { return 5; }
  std::vector<int> border_positions(int nodes) const override;
  double stencil_limit() const override;
  double probe_scale(int i) const override;

  int record_width(int k) const override;
  void record(const double* y, const Signals& s, const Inputs& in, double* const* rows) const override;

  /// The discrete energy E (J): kinetic and strain energy of the link on the trapezoid rule's weights
  /// (its lumped masses), the hub's, the payload's (and its rotary inertia's). s: the signals of y.
  double energy(const double* y, const Signals& s) const;
  /// Moments / EI, kappa_j + kv kappa_t,j, at nodes 0..N into out; curvature(): kappa_j alone.
  void moment_curvature(const double* y, double* out) const;
  void curvature(const double* y, double* out) const;

 private:
  PlantParams p_;
  double theta_d_;  ///< the target hub angle (target.theta_d)
  int N_;
  double h_;
  bool rotary_;
  int psi_ = -1;      // index of psi in q (rotary tips), else -1
  double kp_;         // the law's hub position gain, in V
  bool damped_;
  std::vector<DisturbanceChannel> channels_;
  PayloadSchedule payload_;
  Eigen::VectorXd x_, shape_;
  double c_, g_, half_rho_h_, half_cv_h_;  // EI/(rho h^2), cv/rho, rho h/2, cv h/2
  /// Absolute transverse velocity of node j (0..N) from the rates v.
  double ydot(const double* v, int j) const { return x_[j] * v[0] + (j == 0 ? 0.0 : v[j]); }
};

}  // namespace single_link
}  // namespace flexarm
