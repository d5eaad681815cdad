// Control laws: they read a plant's boundary signals (Signals, named by the plant's schema) and return
// its inputs (Inputs), and may carry a state of their own with its rates. The plant never knows which
// law drives it, and this file names no plant.
//
// The built-in laws are entries of the registry (plants/registry.hpp): each names the plants it
// supports; a plant's own laws live beside it (plants/two_link/laws.hpp), the laws every plant can use
// here (generic_laws()).
//
// Laws from outside the core: CompiledLaw calls a C function pointer (a numba cfunc from Python, or any
// C code) without the GIL; the Python binding adds a law that calls back into Python. Both see the
// plant's published measurements as a vector, in the order of its schema.
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "flexarm/core/config.hpp"
#include "flexarm/core/plant.hpp"

namespace flexarm {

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
  /// The tangent of compute() at (m, xc) in the direction (dm, dx_dir) (dx_dir: a direction of the law's
  /// state, not its rates): the derivatives of the inputs and of the estimate into du, of the state's
  /// rates into d_rates (state_size() entries). Returns false when the law has none: the control stage
  /// then differentiates compute() numerically (Richardson-extrapolated central differences along the
  /// direction).
  virtual bool tangent(const Signals& /*m*/, const double* /*xc*/, const Signals& /*dm*/, const double* /*dx_dir*/,
                       Inputs& /*du*/, double* /*d_rates*/) const {
    return false;
  }
  /// Whether compute() may run without the Python GIL and in parallel with other simulators.
  virtual bool thread_safe() const { return true; }
  /// Whether the law reads the oracle measurements a, a_dot (the true a(t)). A law that does not is
  /// handed NaN in both, so that a law which claims not to read them cannot (the control stage).
  virtual bool reads_oracle() const { return false; }
  /// Whether the law's state is a discrete-time one: each sample (control.period > 0) moves it by one
  /// whole period's dxc, xc <- xc + period dxc, wherever the sample falls (a continuous law's state is
  /// integrated to the next control instant, part of a period after an off-instant sample).
  virtual bool discrete() const { return false; }
};

// ------------------------------------------------------------------------------------------ registry
/// A built-in law: what validation, the Python layer and the docs need to know about it.
struct LawInfo {
  std::string name;
  std::string description;
  std::vector<std::string> plants;  ///< the plant kinds it supports (empty: every plant)
  std::function<std::unique_ptr<Controller>(const Config&)> make;
  /// Declared oracle-free (its reads are validated: the linear law), so not built to be asked
  bool oracle_free = false;
  bool supports(const std::string& plant) const;
};
/// The laws every plant can use ("none").
std::vector<LawInfo> generic_laws();

// ----------------------------------------------------------------------------------- compiled laws
/// The C signature of a compiled law:
///   int law(const double* m, const double* x, const double* p, double* u, double* dx)
/// m: the plant's published measurements (the order of its schema); x: the law's state; p: its
/// parameters; u: out, the plant's inputs in the order of its schema, then the estimate (two_link:
/// tau1, tau2, f1, f2, a_hat); dx: out, the rate of x. Returns 0, or nonzero to signal a failure.
using CompiledLawFn = int (*)(const double* m, const double* x, const double* p, double* u, double* dx);

/// A law given as a C function pointer (no Python, no GIL): what flexarm.controllers.CompiledController
/// builds from a numba cfunc. The pointer must stay valid while the controller lives.
class CompiledLaw : public Controller {
 public:
  /// measurements, inputs: the plant's published signals and inputs (the vectors the function reads
  /// and writes).
  CompiledLaw(std::string name, CompiledLawFn fn, std::vector<double> x0, std::vector<double> params,
              int measurements, int inputs, bool reads_oracle = false);
  bool reads_oracle() const override { return reads_oracle_; }
  std::string name() const override { return name_; }
  int state_size() const override { return static_cast<int>(x0_.size()); }
  void initial_state(double* xc) const override;
  Inputs compute(const Signals& m, const double* xc, double* dxc) const override;

 private:
  std::string name_;
  CompiledLawFn fn_;
  std::vector<double> x0_, params_;
  int nm_, ni_;
  bool reads_oracle_;
  // scratch, one controller per simulator: the law gets copies, so that a law writing into its
  // arguments can change neither the integrator's state nor its own parameters
  mutable std::vector<double> m_, x_, p_;
  mutable double dummy_ = 0.0;  // a valid pointer for an empty state
};

/// A controller output (or state rate) that is not finite: reported with the output's name.
class ControllerOutputError : public std::runtime_error {
 public:
  ControllerOutputError(const std::string& what, std::string output, double value, std::string note = "")
      : std::runtime_error(what), output(std::move(output)), value(value), note(std::move(note)) {}
  std::string output;  ///< an input's name, "a_hat" (the estimate) or "dx[i]"
  double value;
  std::string note;    ///< why the law is not to blame, if it is not (it read diverged measurements)
};

}  // namespace flexarm
