// What every plant's model shares (core/plant.hpp): the payload schedule and the loads' shapes.
#include "flexarm/core/plant.hpp"

namespace flexarm {

double PayloadSchedule::at(double t) const {
  double m = initial;
  for (const auto& change : changes)
    if (t >= change[0] * (1.0 - 1e-12)) m = change[1];  // on the step grid: a change at t applies from t on
  return m;
}

std::vector<double> PayloadSchedule::payloads() const {
  std::vector<double> out = {initial};
  for (const auto& change : changes) out.push_back(change[1]);
  return out;
}

std::vector<double> PayloadSchedule::times() const {
  std::vector<double> out;
  for (const auto& change : changes) out.push_back(change[0]);
  return out;
}

std::vector<double> load_shape(const std::vector<std::vector<double>>& shape, int N) {
  std::vector<double> out(N + 1, 1.0);
  if (shape.empty()) return out;
  for (int j = 0; j <= N; ++j) {
    const double xi = static_cast<double>(j) / N;
    if (xi <= shape.front()[0]) {
      out[j] = shape.front()[1];
    } else if (xi >= shape.back()[0]) {
      out[j] = shape.back()[1];
    } else {
      size_t i = 1;
      while (shape[i][0] < xi) ++i;
      const double s = (xi - shape[i - 1][0]) / (shape[i][0] - shape[i - 1][0]);
      out[j] = shape[i - 1][1] + s * (shape[i][1] - shape[i - 1][1]);
    }
  }
  return out;
}

}  // namespace flexarm
