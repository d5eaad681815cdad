"""A boundary controller of your own, without the oracle a(t): a complete example.

The paper's adaptation law (41) reads the true a(t) (an oracle no sensor provides).  This controller
keeps the boundary law (31)-(34) but estimates a(t) = ρ2 L2 sin²θ2 + m2 + mt sin²θ2 (17) from its
structure: the known link term plus two adapted parameters m̂2 and m̂t, driven by the tip-1 velocity
as the β term of (41) and pulled back to their initial guesses by a leakage (σ-modification):

    â = ρ2 L2 sin²θ2 + m̂2 + m̂t sin²θ2
    d m̂2/dt = γ k5 ż1E²          - λ (m̂2 - m̂2(0))
    d m̂t/dt = γ k5 ż1E² sin²θ2   - λ (m̂t - m̂t(0))

with m̂2(0), m̂t(0) the configuration's ``controller.m2_hat``, ``controller.mt_hat`` (the estimates of
the built-in pure boundary controller).  Run it (about a second)::

    python examples/my_controller.py --duration 5 --out my-controller-output

and compare it with the paper's law::

    python examples/compare_controllers.py --controller examples/my_controller.py:GradientBoundaryController
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import time
from typing import Optional

import numpy as np

import flexarm
from flexarm.controllers import Controller, boundary_law
from flexarm.summary import format_summary, summarize


class GradientBoundaryController(Controller):
    """Boundary law (31)-(34) with a structured, gradient-adapted estimate of a(t); no oracle.

    State x = (m̂2, m̂t) in kg.  ``gamma`` (kg s²/m²) is the adaptation gain (default: the paper's
    β = controller.beta), ``leakage`` (1/s) the rate at which the estimates return to their initial
    values.
    """

    state_size = 2
    uses_oracle = False

    def __init__(self, cfg: flexarm.Config, gamma: Optional[float] = None, leakage: Optional[float] = None) -> None:
        self.cfg = cfg
        params = cfg.controller.params  # [controller.params]: what a sweep or `flexarm run --controller` varies
        self.gamma = float(gamma) if gamma is not None else float(params.get("gamma", cfg.controller.beta))
        self.leakage = float(leakage) if leakage is not None else float(params.get("leakage", 1.0))
        self.x0 = np.array([cfg.controller.m2_hat, cfg.controller.mt_hat])

    def initial_state(self):
        return self.x0.tolist()

    def compute(self, m, x):
        # A pure function of (m, x): the implicit integrator calls it at trial and perturbed states.
        p, g = self.cfg.plant, self.cfg.controller
        s2 = math.sin(m.theta2) ** 2
        a_hat = p.rho2 * p.L2 * s2 + x[0] + x[1] * s2                          # structure of (17)
        drive = self.gamma * g.k5 * m.z1E_dot ** 2                             # the β term of (41)
        dx = np.array([drive, drive * s2]) - self.leakage * (x - self.x0)
        return boundary_law(self.cfg, m, a_hat), a_hat, dx


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description="Run GradientBoundaryController on the paper's nominal case.")
    parser.add_argument("--duration", type=float, default=5.0, help="simulated seconds (default 5)")
    parser.add_argument("--out", default="my-controller-output", help="output directory")
    args = parser.parse_args(argv)
    if not args.duration > 0:
        parser.error(f"--duration must be > 0, got {args.duration}")

    cfg = flexarm.paper_config().replace(**{"time.duration": args.duration,
                                            "time.record_every": min(0.005, args.duration)})
    sim = flexarm.Simulator(cfg, controller=GradientBoundaryController(cfg))
    start = time.perf_counter()
    res = sim.run()
    wall = time.perf_counter() - start
    print(f"GradientBoundaryController, nominal case, {args.duration:g} s simulated in {wall:.2f} s "
          f"({wall / sim.steps * 1e6:.0f} µs per step)")
    print(format_summary(summarize(res)))

    from flexarm import plot

    os.makedirs(args.out, exist_ok=True)
    res.save(os.path.join(args.out, "my_controller.npz"))
    paths = plot.save_figures({"joint_angles": plot.joint_angles(res)}, args.out, prefix="my_controller_")
    print("wrote", os.path.join(args.out, "my_controller.npz"), *paths)
    return 0


if __name__ == "__main__":
    sys.exit(main())
