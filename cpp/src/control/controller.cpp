// The control laws' common parts: the registry entry, the laws every plant can use, compiled laws
// (control/controller.hpp).
#include "flexarm/control/controller.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "flexarm/core/errors.hpp"

namespace flexarm {

bool LawInfo::supports(const std::string& plant) const {
  return plants.empty() || std::find(plants.begin(), plants.end(), plant) != plants.end();
}

namespace {

class NoController final : public Controller {
 public:
  std::string name() const override { return "none"; }
  Inputs compute(const Signals&, const double*, double*) const override { return Inputs{}; }
  bool tangent(const Signals&, const double*, const Signals&, const double*, Inputs& du, double*) const override {
    du = Inputs{};
    return true;
  }
};

}  // namespace


std::vector<LawInfo> generic_laws() {
  return {{"none", "all inputs zero (open loop; with Simulator.hold, inputs given from outside)", {},
           [](const Config&) { return std::unique_ptr<Controller>(new NoController()); }}};
}

// ----------------------------------------------------------------------------------- compiled laws
CompiledLaw::CompiledLaw(std::string name, CompiledLawFn fn, std::vector<double> x0, std::vector<double> params,
                         int measurements, int inputs, bool reads_oracle)
    : name_(std::move(name)),
      fn_(fn),
      x0_(std::move(x0)),
      params_(std::move(params)),
      nm_(measurements),
      ni_(inputs),
      reads_oracle_(reads_oracle),
      m_(measurements),
      x_(x0_.size()),
      p_(params_.size()) {
  if (!fn_) throw std::invalid_argument("CompiledLaw: null function pointer");
  if (nm_ < 0 || nm_ > kMaxSignals || ni_ < 0 || ni_ > kMaxInputs)
    throw std::invalid_argument("CompiledLaw: a plant's measurements and inputs must fit Signals and Inputs");
}

void CompiledLaw::initial_state(double* xc) const { std::copy(x0_.begin(), x0_.end(), xc); }

Inputs CompiledLaw::compute(const Signals& s, const double* xc, double* dxc) const {
  std::copy(s.v, s.v + nm_, m_.begin());
  std::copy(xc, xc + x_.size(), x_.begin());
  std::copy(params_.begin(), params_.end(), p_.begin());
  double u[kMaxInputs + 1] = {};
  const bool empty = x0_.empty();
  std::fill(dxc, dxc + x_.size(), 0.0);  // entries the law leaves alone are zero, as in Python
  const int rc = fn_(m_.data(), empty ? &dummy_ : x_.data(), p_.empty() ? &dummy_ : p_.data(), u,
                     empty ? &dummy_ : dxc);
  if (rc != 0)
    throw ControllerOutputError("the compiled law '" + name_ + "' failed with code " + std::to_string(rc) +
                                    (rc == 1 ? " (an exception inside the law, e.g. an index out of bounds: "
                                               "run it in Python, CompiledController.compute, to see it)"
                                             : ""),
                                "return", rc);
  Inputs in;
  std::copy(u, u + ni_, in.u);
  in.estimate = u[ni_];
  return in;
}

}  // namespace flexarm
