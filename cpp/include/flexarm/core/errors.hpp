// Exception types of the flexarm core.
//
// ConfigError derives from std::invalid_argument (it reaches Python as ValueError); numerical failure
// during a run is its own type and carries the time, the step and the offending state component.
#pragma once

#include <stdexcept>
#include <string>

namespace flexarm {

/// A configuration value is outside its allowed range; the message names the field, the range and the value.
class ConfigError : public std::invalid_argument {
 public:
  explicit ConfigError(const std::string& what) : std::invalid_argument(what) {}
};

/// The state became non-finite or exploded, or the implicit solver did not converge.
class NumericalInstability : public std::runtime_error {
 public:
  NumericalInstability(const std::string& what, double time, long step, std::string component, double value)
      : std::runtime_error(what), time(time), step(step), component(std::move(component)), value(value) {}
  double time;            ///< simulated time of the failure (s)
  long step;              ///< step count at the failure
  std::string component;  ///< name of the offending state component, e.g. "u2[13]", or "newton"
  double value;           ///< its value
};

/// A second call into a Simulator while another is under way (another thread, or a controller calling
/// back into its own simulator). It reaches Python as RuntimeError.
class SimulatorBusy : public std::runtime_error {
 public:
  SimulatorBusy()
      : std::runtime_error(
            "this Simulator is busy: another call (run, step, rhs, ...) is under way, from another thread or "
            "from a controller calling back into its own simulator; use one Simulator per thread") {}
};

/// A run was interrupted by its interrupt hook (Ctrl-C in Python); the simulator stays usable.
class Interrupted : public std::runtime_error {
 public:
  Interrupted() : std::runtime_error("interrupted") {}
};

}  // namespace flexarm
