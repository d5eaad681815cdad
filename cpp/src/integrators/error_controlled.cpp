// What the error-controlled integrators share: the step history and the smallest-step test.
#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <string>

#include "flexarm/core/errors.hpp"
#include "flexarm/integrators/integrator.hpp"

namespace flexarm {

ErrorControlledIntegrator::ErrorControlledIntegrator(const AdaptiveSettings& settings)
    : set_(settings), h_(settings.first_step) {
  hist_t_.assign(kHistory, 0.0);
  hist_h_.assign(kHistory, 0.0);
}

double ErrorControlledIntegrator::next_step(double t_end, double hmax, bool& last, bool& shortened) const {
  const double remaining = t_end - t_;
  double h = std::min(h_, hmax);
  last = false;
  if (h >= remaining * (1.0 - 1e-12)) {
    h = remaining;
    last = true;
  } else if (h > 0.5 * remaining) {
    h = 0.5 * remaining;  // two equal steps rather than one and a sliver
  }
  shortened = h < std::min(h_, hmax);
  return h;
}

void ErrorControlledIntegrator::tolerances(int n) {
  rtol_.setConstant(n, set_.rtol);
  atol_.setConstant(n, set_.atol);
  if (static_cast<int>(set_.rtol_of.size()) == n) rtol_ = Eigen::Map<const Eigen::VectorXd>(set_.rtol_of.data(), n);
  if (static_cast<int>(set_.atol_of.size()) == n) atol_ = Eigen::Map<const Eigen::VectorXd>(set_.atol_of.data(), n);
}

void ErrorControlledIntegrator::check_step_size(double err, bool newton_failed, long step,
                                                const StepObserver* obs) const {
  const double hmin = std::max(1e-12, 64.0 * std::numeric_limits<double>::epsilon() * std::abs(t_));
  if (h_ >= hmin) return;
  if (obs && obs->step_at(t_) >= 0) step = obs->step_at(t_);
  std::ostringstream m;
  m << "the adaptive step size fell to " << h_ << " s at t = " << t_ << " s (step " << step << "): "
    << (newton_failed ? "the Newton iteration does not converge"
                      : "the error test cannot be met (error norm " + std::to_string(err) + ")")
    << "; check the gains, or loosen time.rtol / time.atol";
  throw NumericalInstability(m.str(), t_, step, "step_size", h_);
}

void ErrorControlledIntegrator::remember(double t, double h) {
  min_h_ = std::min(min_h_, h);
  max_h_ = std::max(max_h_, h);
  if (++hist_skipped_ < hist_stride_) return;
  hist_skipped_ = 0;
  if (hist_n_ == kHistory) {  // full: keep every other entry (those at multiples of twice the stride)
    for (long i = 1, j = 0; i < kHistory; i += 2, ++j) {
      hist_t_[j] = hist_t_[i];
      hist_h_[j] = hist_h_[i];
    }
    hist_n_ = kHistory / 2;
    hist_stride_ *= 2;
    hist_skipped_ = hist_stride_ / 2;  // this step is the next multiple of the old stride
    if (hist_skipped_ < hist_stride_) return;
    hist_skipped_ = 0;
  }
  hist_t_[hist_n_] = t;
  hist_h_[hist_n_] = h;
  ++hist_n_;
}

}  // namespace flexarm
