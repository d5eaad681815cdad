"""Cost of the linear model (docs/linear.md): ``flexarm.analysis.linearize`` and the frequency response.

For each grid: the states, the time of ``linearize(config)`` (open loop, the disturbance channels
included: four right-hand sides per state for A, two per input for B, four measurements per state for
C) and of ``frequency_response`` at 1000 log-spaced frequencies from τ1 to the tip of link 2 (one sparse
LU of jωI - A per frequency).  Best of ``--repeat``.  Run::

    python bench/linear.py --repeat 3

It prints a markdown table (bench/RESULTS.md keeps the measured one) and the machine's load.  The
targets: linearize at dx = 0.006 in under a second, 1000 frequencies in under a second.
"""
from __future__ import annotations

import argparse
import os
import time

import numpy as np

import flexarm
from flexarm.analysis import linearize


def best(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--dx", type=float, nargs="+", default=[0.06, 0.02, 0.006])
    args = parser.parse_args()
    w = np.logspace(-1, 4, 1000)
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    print("| plant | dx (m) | states | nonzeros of A | linearize (s) | 1000 frequencies (s) |")
    print("|---|---|---|---|---|---|")
    for kind in ("two_link", "single_link"):
        for dx in args.dx:
            cfg = flexarm.paper_config().replace(**{"plant.kind": kind, "grid.dx": dx})
            model = linearize(cfg)
            t_lin = best(lambda: linearize(cfg), args.repeat)
            sub = model.select(model.inputs[0], "u2E" if kind == "two_link" else "wL")
            t_fr = best(lambda: sub.frequency_response(w), args.repeat)
            print(f"| {kind} | {dx:g} | {len(model.states)} | {np.count_nonzero(model.A)} | {t_lin:.3f} | "
                  f"{t_fr:.3f} |")


if __name__ == "__main__":
    main()
