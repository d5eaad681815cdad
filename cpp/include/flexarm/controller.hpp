// Control laws: they read the boundary measurements (Signals) and return the inputs (Inputs), and may
// carry a state of their own with its rates. The plant never knows which law drives it.
//
// Every built-in law is one entry of the registry in controller.cpp (name, state size, whether it reads
// the oracle a(t), a one-line description, a factory); configuration validation, the Python layer and
// the documentation list the laws from it. Adding a law = one class + one registry line (+ its NumPy
// twin in flexarm.reference).
//
//   "rbf"       boundary law (31)-(34) with a_hat from the RBF network (35)-(41)   (reads a(t))
//   "boundary"  the same law with the fixed estimate a_hat = rho2 L2 sin^2 + m2_hat + mt_hat sin^2 (Ref. [6])
//   "pd"        joint PD only: tau_i = -k e_i - k de_i, f = 0
//   "none"      all inputs zero
//
// Laws from outside the core: CompiledLaw calls a C function pointer (a numba cfunc from Python, or any
// C code) without the GIL; the Python binding adds a law that calls back into Python.
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "flexarm/model.hpp"

namespace flexarm {

/// Gaussian radial-basis network, eq. (35)-(37): Phi_j(p) = exp(-|p - c_j|^2 / (2 sigma_j^2)), a_hat = W.Phi.
/// Any number of neurons K and any input dimension d.
class RbfNetwork {
 public:
  /// centers: K rows of d entries (row j = c_j); sigma: K widths.
  RbfNetwork(const std::vector<std::vector<double>>& centers, const std::vector<double>& sigma);
  int neurons() const { return K_; }
  int inputs() const { return d_; }
  /// Phi(p) into phi (K entries); p has d entries.
  void basis(const double* p, double* phi) const;

 private:
  int K_ = 0, d_ = 0;
  std::vector<double> centers_;         // K x d, row j = c_j
  std::vector<double> inv_two_sigma2_;  // 1 / (2 sigma_j^2)
};

/// Controller interface. compute() must be a pure function of its arguments (it is called many times
/// per step by the implicit integrator and its finite-difference Jacobian, at states that are then
/// discarded).
class Controller {
 public:
  virtual ~Controller() = default;
  virtual std::string name() const = 0;
  /// Size of the controller's own state (0 for static laws).
  virtual int state_size() const { return 0; }
  /// Initial controller state (state_size() entries).
  virtual void initial_state(double* /*xc*/) const {}
  /// Inputs from the measurements m and controller state xc; writes the rates of xc into dxc.
  virtual Inputs compute(const Signals& m, const double* xc, double* dxc) const = 0;
  /// Whether compute() may run without the Python GIL and in parallel with other simulators.
  virtual bool thread_safe() const { return true; }
  /// Whether the law reads the oracle measurements a, a_dot (the true a(t)). A law that does not is
  /// handed NaN in both, so that a law which claims not to read them cannot (the control stage).
  virtual bool reads_oracle() const { return false; }
};

// ------------------------------------------------------------------------------------ measurements
/// One entry of the measurement vector handed to laws from outside the core (Python, compiled): the
/// name, the Signals member, the unit and the meaning. The table kMeasurements is the one owner of
/// the names and their order; Python reads it as flexarm.MEASUREMENTS.
struct MeasurementInfo {
  const char* name;
  double Signals::*member;
  const char* unit;
  const char* description;
  bool oracle;  ///< not measurable on a real arm (the true a(t) and its rate)
};
extern const MeasurementInfo kMeasurements[];
extern const int kNumMeasurements;
/// Fills out[0 .. kNumMeasurements) from s, in the order of kMeasurements.
void measurement_vector(const Signals& s, double* out);

// ------------------------------------------------------------------------------------------ registry
/// A built-in law: what validation, the Python layer and the docs need to know about it.
struct LawInfo {
  std::string name;
  std::string description;
  std::function<std::unique_ptr<Controller>(const Config&)> make;
};
/// Every built-in law, in the order they are documented. Whether a law reads the oracle is the law's
/// own reads_oracle(); law_reads_oracle() asks an instance.
const std::vector<LawInfo>& law_registry();
/// The registry entry of `name`, or nullptr.
const LawInfo* find_law(const std::string& name);

/// The boundary control law (31)-(34) for a given estimate a_hat of a(t) (f2, then f1, then tau1, tau2),
/// its constant coefficients formed once.
class BoundaryLaw {
 public:
  explicit BoundaryLaw(const Config& cfg);
  Inputs operator()(const Signals& m, double a_hat) const;

 private:
  double EI1_, EI2_, neg_k1_, k2_, neg_k3_, k4_, neg_k5_, neg_k6_;
  double EI1_L1_, EI2_L2_;          // EI1 / L1, EI2 / L2
  double Jm2EI1_J_, Jt1EI2_J_, Jt1L1_J_;  // with J = Jt1 + Jm2
};

/// The controller named by cfg.controller.kind (a ConfigError listing the registry if unknown).
std::unique_ptr<Controller> make_controller(const Config& cfg);
/// The size of that controller's state (its state_size()).
int law_state_size(const Config& cfg);
/// Whether the built-in law `name` reads the oracle (its reads_oracle(), on the nominal configuration).
bool law_reads_oracle(const std::string& name);
/// The registry's names, quoted and comma-separated (for messages).
std::string law_names_quoted();

// ----------------------------------------------------------------------------------- compiled laws
/// The C signature of a compiled law:
///   int law(const double* m, const double* x, const double* p, double* u, double* dx)
/// m: the kNumMeasurements measurements; x: the law's state; p: its parameters; u: out, (tau1, tau2,
/// f1, f2, a_hat); dx: out, the rate of x. Returns 0, or nonzero to signal a failure.
using CompiledLawFn = int (*)(const double* m, const double* x, const double* p, double* u, double* dx);

/// A law given as a C function pointer (no Python, no GIL): what flexarm.controllers.CompiledController
/// builds from a numba cfunc. The pointer must stay valid while the controller lives.
class CompiledLaw : public Controller {
 public:
  CompiledLaw(std::string name, CompiledLawFn fn, std::vector<double> x0, std::vector<double> params,
              bool reads_oracle = false);
  bool reads_oracle() const override { return reads_oracle_; }
  std::string name() const override { return name_; }
  int state_size() const override { return static_cast<int>(x0_.size()); }
  void initial_state(double* xc) const override;
  Inputs compute(const Signals& m, const double* xc, double* dxc) const override;

 private:
  std::string name_;
  CompiledLawFn fn_;
  std::vector<double> x0_, params_;
  bool reads_oracle_;
  // scratch, one controller per simulator: the law gets copies, so that a law writing into its
  // arguments can change neither the integrator's state nor its own parameters
  mutable std::vector<double> m_, x_, p_;
  mutable double dummy_ = 0.0;  // a valid pointer for an empty state
};

/// A controller output (or state rate) that is not finite: reported with the output's name.
class ControllerOutputError : public std::runtime_error {
 public:
  ControllerOutputError(const std::string& what, std::string output, double value)
      : std::runtime_error(what), output(std::move(output)), value(value) {}
  std::string output;  ///< "tau1", "tau2", "f1", "f2", "a_hat" or "dx[i]"
  double value;
};

}  // namespace flexarm
