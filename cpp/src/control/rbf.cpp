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
    for (int i = 0; i < d; ++i) centers_[static_cast<size_t>(j) * d + i] = centers[j][i];
    inv_two_sigma2_[j] = 1.0 / (2.0 * sigma[j] * sigma[j]);
  }
}

namespace {
// |p - c|^2 over d inputs; D > 0 fixes d at compile time (the law's 6 inputs, (40))
template <int D>
inline double squared_distance(const double* __restrict p, const double* __restrict c, int d) {
  double r2 = 0.0;
  for (int i = 0; i < (D > 0 ? D : d); ++i) {
    const double diff = p[i] - c[i];
    r2 += diff * diff;
  }
  return r2;
}
}  // namespace

void RbfNetwork::basis(const double* p, double* phi) const {
  const int K = K_, d = d_;
  const double* c = centers_.data();
  for (int j = 0; j < K; ++j) {
    const double r2 = d == 6 ? squared_distance<6>(p, c + j * 6, 6) : squared_distance<0>(p, c + j * d, d);
    phi[j] = std::exp(-r2 * inv_two_sigma2_[j]);  // Gaussian of (35)-(36)
  }
}

}  // namespace flexarm
