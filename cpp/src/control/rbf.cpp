// The Gaussian radial-basis network (35)-(37): control/rbf.hpp.
#include "flexarm/control/rbf.hpp"

#include <cmath>

#include "flexarm/core/errors.hpp"

namespace flexarm {

RbfNetwork::RbfNetwork(const std::vector<std::vector<double>>& centers, const std::vector<double>& sigma) {
  const int K = static_cast<int>(centers.size());
  const int d = K ? static_cast<int>(centers[0].size()) : 0;
  if (K == 0 || static_cast<int>(sigma.size()) != K) throw ConfigError("RbfNetwork: expected one width per center");
  K_ = K;
  d_ = d;
  centers_.resize(static_cast<size_t>(K) * d);
  inv_two_sigma2_.resize(K);
  for (int j = 0; j < K; ++j) {
    if (static_cast<int>(centers[j].size()) != d) throw ConfigError("RbfNetwork: all centers need the same dimension");
    for (int i = 0; i < d; ++i) centers_[static_cast<size_t>(i) * K + j] = centers[j][i];
    inv_two_sigma2_[j] = 1.0 / (2.0 * sigma[j] * sigma[j]);
  }
}

namespace {
// r2[j] = |p - c_j|^2, the sum over the inputs in their order for each neuron (as one neuron at a time
// would add them), the neurons side by side; K_, D_ > 0 fix K and d at compile time (the paper's 6
// neurons of 6 inputs)
template <int K_, int D_>
inline void squared_distances(const double* __restrict p, const double* __restrict ct, int K, int d,
                              double* __restrict r2) {
  const int n = K_ > 0 ? K_ : K, m = D_ > 0 ? D_ : d;
  for (int j = 0; j < n; ++j) r2[j] = 0.0;
  for (int i = 0; i < m; ++i) {
    const double pi = p[i];
    const double* __restrict c = ct + static_cast<size_t>(i) * n;
    for (int j = 0; j < n; ++j) {
      const double diff = pi - c[j];
      r2[j] += diff * diff;
    }
  }
}
}  // namespace

void RbfNetwork::basis(const double* __restrict p, double* __restrict phi) const {
  const int K = K_, d = d_;
  if (K == 6 && d == 6) squared_distances<6, 6>(p, centers_.data(), K, d, phi);
  else squared_distances<0, 0>(p, centers_.data(), K, d, phi);
  for (int j = 0; j < K; ++j) phi[j] = std::exp(-phi[j] * inv_two_sigma2_[j]);  // Gaussian of (35)-(36)
}

void RbfNetwork::basis_tangent(const double* p, const double* phi, const double* dp, double* dphi) const {
  for (int j = 0; j < K_; ++j) {
    double r = 0.0;  // d|p - c_j|^2 / 2
    for (int i = 0; i < d_; ++i) r += (p[i] - centers_[static_cast<size_t>(i) * K_ + j]) * dp[i];
    dphi[j] = -2.0 * r * inv_two_sigma2_[j] * phi[j];
  }
}

}  // namespace flexarm
