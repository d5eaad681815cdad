"""The trapezoidal rule's Newton stop: time.newton = "fixed" (newton_tol) against "scaled" (each component
below 0.1 of its own local error estimate), on the paper's 15 s run and with stiff gains.

    python bench/newton.py [--repeat 3]

For each case: Newton iterations and best wall time of each test, and what the scaled stop (and a loose
constant newton_tol = 1e-5) changes in θ and the tips against what halving dt changes (the step's own
discretisation error).
"""
from __future__ import annotations

import argparse
import time

import numpy as np

import flexarm
from flexarm.config import paper_config


def run(cfg, repeat):
    best, sim, res = float("inf"), None, None
    for _ in range(repeat):
        sim = flexarm.Simulator(cfg)
        t0 = time.perf_counter()
        res = sim.run()
        best = min(best, time.perf_counter() - t0)
    return np.hstack([res.theta, res.tip]), sim.newton_stats()["newton_iterations"], best


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--repeat", type=int, default=3)
    args = p.parse_args()
    stiff = {f"controller.k{i}": 1e5 for i in (2, 4, 5, 6)}
    print("| case | test | Newton iterations | wall (s) | change of θ, tips | halving dt changes them by |")
    print("|---|---|---|---|---|---|")
    for name, fields in (("paper, 15 s", {}), ("stiff gains 1e5, 15 s", stiff)):
        cfg = paper_config().replace(**fields)
        fixed, it_f, w_f = run(cfg, args.repeat)
        halved, _, _ = run(cfg.replace(**{"time.dt": 2.5e-4, "time.record_every": 5e-3}), 1)
        disc = float(np.abs(halved - fixed).max())
        print(f"| {name} | fixed (newton_tol 1e-10) | {it_f} | {w_f:.3f} | | {disc:.2e} |")
        for label, extra in (("scaled", {"time.newton": "scaled"}), ("fixed, newton_tol 1e-5", {"time.newton_tol": 1e-5})):
            y, it, w = run(cfg.replace(**extra), args.repeat)
            print(f"| {name} | {label} | {it} ({100 * (it / it_f - 1):+.0f} %) | {w:.3f} | "
                  f"{float(np.abs(y - fixed).max()):.2e} | {disc:.2e} |")


if __name__ == "__main__":
    main()
