// Disturbance time courses (docs/model.md §3): core/disturbance.hpp.
#include "flexarm/core/disturbance.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>

namespace flexarm {

namespace {
// splitmix64: the noise phases, reproducible from the seed (the twin draws the same numbers)
uint64_t splitmix(uint64_t& s) {
  uint64_t z = (s += 0x9E3779B97F4A7C15ULL);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}
}  // namespace

DisturbanceCourse::DisturbanceCourse(const DisturbanceChannel& c)
    : kind_(!c.active()             ? Kind::None
            : c.kind == "constant" ? Kind::Constant
            : c.kind == "step"     ? Kind::Step
            : c.kind == "sine"     ? Kind::Sine
            : c.kind == "noise"    ? Kind::Noise
                                   : Kind::Series),
      amplitude_(c.amplitude), w_(2.0 * M_PI * c.frequency), phase_(c.phase), start_(c.time) {
  if (kind_ == Kind::Noise) {
    uint64_t state = static_cast<uint64_t>(c.seed);
    namp_ = amplitude_ * std::sqrt(2.0 / kNoiseComponents);
    for (int k = 1; k <= kNoiseComponents; ++k) {
      nw_.push_back(w_ * k / kNoiseComponents);
      nphase_.push_back(2.0 * M_PI * ((splitmix(state) >> 11) * (1.0 / 9007199254740992.0)));
    }
  } else if (kind_ == Kind::Series) {
    double cum = 0.0;
    for (size_t k = 0; k < c.series.size(); ++k) {
      if (k > 0) cum += 0.5 * (c.series[k][1] + c.series[k - 1][1]) * (c.series[k][0] - c.series[k - 1][0]);
      st_.push_back(c.series[k][0]);
      sv_.push_back(c.series[k][1]);
      scum_.push_back(cum);
    }
  }
}

double DisturbanceCourse::value(double t) const {
  switch (kind_) {
    case Kind::None: return 0.0;
    case Kind::Constant: return amplitude_;
    case Kind::Step: return t < start_ ? 0.0 : amplitude_;
    case Kind::Sine: return t < start_ ? 0.0 : amplitude_ * std::sin(w_ * (t - start_) + phase_);
    case Kind::Noise: {
      if (t < start_) return 0.0;
      double v = 0.0;
      for (int k = 0; k < kNoiseComponents; ++k) v += std::sin(nw_[k] * (t - start_) + nphase_[k]);
      return namp_ * v;
    }
    case Kind::Series: {
      if (t < st_.front() || t >= st_.back()) return 0.0;  // right-continuous at both ends, as a step
      const size_t i = std::min(st_.size() - 2, static_cast<size_t>(std::upper_bound(st_.begin(), st_.end(), t) - st_.begin()) - 1);
      const double s = (t - st_[i]) / (st_[i + 1] - st_[i]);
      return amplitude_ * (sv_[i] + s * (sv_[i + 1] - sv_[i]));
    }
  }
  return 0.0;
}

double DisturbanceCourse::integral(double t) const {
  switch (kind_) {
    case Kind::None: return 0.0;
    case Kind::Constant: return amplitude_ * t;
    case Kind::Step: return t <= start_ ? 0.0 : amplitude_ * (t - start_);
    case Kind::Sine:
      if (t <= start_) return 0.0;
      if (w_ == 0.0) return amplitude_ * std::sin(phase_) * (t - start_);
      return amplitude_ * (std::cos(phase_) - std::cos(w_ * (t - start_) + phase_)) / w_;
    case Kind::Noise: {
      if (t <= start_) return 0.0;
      double v = 0.0;
      for (int k = 0; k < kNoiseComponents; ++k)
        v += (std::cos(nphase_[k]) - std::cos(nw_[k] * (t - start_) + nphase_[k])) / nw_[k];
      return namp_ * v;
    }
    case Kind::Series: {
      if (t <= st_.front()) return 0.0;
      if (t >= st_.back()) return amplitude_ * scum_.back();
      const size_t i = static_cast<size_t>(std::upper_bound(st_.begin(), st_.end(), t) - st_.begin()) - 1;
      const double dt = t - st_[i], slope = (sv_[i + 1] - sv_[i]) / (st_[i + 1] - st_[i]);
      return amplitude_ * (scum_[i] + sv_[i] * dt + 0.5 * slope * dt * dt);
    }
  }
  return 0.0;
}

std::vector<double> DisturbanceCourse::breaks() const {
  std::vector<double> out;
  if (kind_ == Kind::Step || kind_ == Kind::Sine || kind_ == Kind::Noise) out.push_back(start_);
  if (kind_ == Kind::Series) out = {st_.front(), st_.back()};
  return out;  // t = 0 too: a clock set before it (set_state(time < 0)) steps across it
}

}  // namespace flexarm
