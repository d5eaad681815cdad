// The built-in linear law of every plant, controller.kind = "linear" (docs/linear.md): a continuous
// linear controller on named measurements,
//     xc' = A xc + B (m - m_op),   u = u_op + C xc + D (m - m_op),
// or, with linear.dt = control.period > 0, a discrete one, xc[k+1] = A xc[k] + B (m[k] - m_op) (its rate
// is (A xc + B dm - xc) / dt, which the sampled stage applies over one period per sample),
// the matrices from the [linear] section (core/config.hpp: LinearParams). This file names no plant: the
// registry resolves the measurement names against the plant's schema (plants/registry.cpp).
#pragma once

#include <string>
#include <vector>

#include "flexarm/control/controller.hpp"

namespace flexarm {

class LinearLaw final : public Controller {
 public:
  /// p: a validated [linear] section; signals: the index in Signals of each of p.measurements;
  /// inputs: the plant's number of inputs (D's and C's rows).
  LinearLaw(const LinearParams& p, std::vector<int> signals, int inputs);
  std::string name() const override { return "linear"; }
  int state_size() const override { return nx_; }
  void initial_state(double* xc) const override;
  Inputs compute(const Signals& m, const double* xc, double* dxc) const override;
  /// compute() is affine in (m, xc): its tangent is the same map without the operating point.
  bool tangent(const Signals& m, const double* xc, const Signals& dm, const double* dxc, Inputs& du,
               double* d_rates) const override;
  bool discrete() const override { return dt_ > 0; }

 private:
  double dt_;
  int nx_, nm_, nu_;
  std::vector<int> idx_;
  std::vector<double> A_, B_, C_, D_, x0_, m_op_, u_op_;  // row-major, zeros where the section left it empty
  /// u = u_op + C xc + D (m - m_op), rates A xc + B (m - m_op) (discrete: (that - xc) / dt); the tangent
  /// with u_op = m_op = 0.
  Inputs apply(const Signals& m, const double* xc, double* dxc, bool operating_point) const;
};

}  // namespace flexarm
