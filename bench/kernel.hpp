// A reference kernel: the nominal closed loop (free tips, no damping, no disturbance, continuous
// control, the rbf law (31)-(41), the set-point (30)) under the explicit scheme, written as one flat
// loop over plain arrays. It keeps only what that one case needs, and records t, theta and the tip
// deflections every `stride` steps. It is the bound the core's general explicit path is measured
// against (flexarm_bench --reference-kernel), and it is checked against the core to round-off.
#pragma once

#include <vector>

#include "flexarm/core/config.hpp"

namespace flexarm_bench {

struct KernelRecords {
  std::vector<double> t, theta1, theta2, u1E, u2E;
};

/// Runs `steps` explicit steps of dt = cfg.time.dt from the configured initial state, recording at step
/// 0 and every `stride` steps. Throws std::invalid_argument for a configuration outside its one case.
KernelRecords run_reference_kernel(const flexarm::Config& cfg, long steps, long stride);

}  // namespace flexarm_bench
