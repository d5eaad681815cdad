// A disturbance channel's time course (docs/model.md §3), for every plant: parsed once from its
// configuration, so that no string work is done when it is evaluated.
#pragma once

#include <vector>

#include "flexarm/core/config.hpp"

namespace flexarm {

class DisturbanceCourse {
 public:
  explicit DisturbanceCourse(const DisturbanceChannel& c);
  double value(double t) const;     ///< the disturbance at t
  double integral(double t) const;  ///< its integral from 0 to t (closed form)
  /// The times at which the course is not smooth (a start, a series' first and last point), t = 0 included.
  std::vector<double> breaks() const;
  bool active() const { return kind_ != Kind::None; }

 private:
  enum class Kind { None, Constant, Step, Sine, Noise, Series } kind_;
  double amplitude_, w_, phase_, start_;
  std::vector<double> nw_, nphase_;            // noise: angular frequencies and phases, each amplitude
  double namp_ = 0.0;                          //   amplitude sqrt(2/K) (std = amplitude)
  std::vector<double> st_, sv_, scum_;         // series: times, values, integral up to each time
};

}  // namespace flexarm
