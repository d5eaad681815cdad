// The Gaussian radial-basis network of the paper, eq. (35)-(37), for any law and any plant.
#pragma once

#include <vector>

namespace flexarm {

/// Gaussian radial-basis network, eq. (35)-(37): Phi_j(p) = exp(-|p - c_j|^2 / (2 sigma_j^2)), a_hat = W.Phi.
/// Any number of neurons K and any input dimension d.
class RbfNetwork {
 public:
  /// centers: K rows of d entries (row j = c_j); sigma: K widths.
  RbfNetwork(const std::vector<std::vector<double>>& centers, const std::vector<double>& sigma);
  int neurons() const { return K_; }
  int inputs() const { return d_; }
  /// Phi(p) into phi (K entries, not overlapping p); p has d entries.
  void basis(const double* __restrict p, double* __restrict phi) const;
  /// The tangent of basis() at p (phi = basis(p)) in the direction dp, into dphi (K entries).
  void basis_tangent(const double* p, const double* phi, const double* dp, double* dphi) const;

 private:
  int K_ = 0, d_ = 0;
  std::vector<double> centers_;         // d x K, column j = c_j (the neurons side by side)
  std::vector<double> inv_two_sigma2_;  // 1 / (2 sigma_j^2)
};

}  // namespace flexarm
