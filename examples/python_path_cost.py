"""Cost of the Python-controller path: time per step, PythonRBFController vs the built-in "rbf".

Both controllers compute the same law (they agree to round-off), so the difference is the price of
calling Python from the C++ loop.  Run from the repository root::

    python examples/python_path_cost.py --duration 2 --repeat 3

It prints a markdown table (best of ``--repeat`` runs per row) and the machine load from ``uptime``.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time

import flexarm
from flexarm.controllers import PythonRBFController

#: Integrators and the step each is timed at: the paper's dt for the trapezoidal rule, half of it for
#: the explicit scheme (the paper's dt is above its stability limit, 4.29e-4 s on the nominal grid).
CASES = (("trapezoidal", 5e-4), ("explicit", 2.5e-4))


def time_per_step(cfg, python: bool, repeat: int) -> float:
    """Best wall time per step (s) of ``repeat`` runs of ``cfg``."""
    best = float("inf")
    for _ in range(repeat):
        sim = flexarm.Simulator(cfg, controller=PythonRBFController(cfg) if python else None)
        start = time.perf_counter()
        sim.run()
        best = min(best, (time.perf_counter() - start) / sim.steps)
    return best


class CountingRBF(PythonRBFController):
    """PythonRBFController that counts its calls (used only to report calls per step, untimed)."""

    calls = 0

    def compute(self, m, W):
        CountingRBF.calls += 1
        return super().compute(m, W)


def calls_per_step(cfg) -> float:
    """Python calls per plant step (the implicit rule calls the law at every Newton iterate and, when
    it refreshes its Jacobian, at coloured perturbations)."""
    CountingRBF.calls = 0
    sim = flexarm.Simulator(cfg, controller=CountingRBF(cfg))
    before = CountingRBF.calls
    sim.run()
    return (CountingRBF.calls - before) / sim.steps


def machine_load() -> str:
    """The load averages from ``uptime`` (or /proc/loadavg), and the number of CPUs."""
    try:
        text = subprocess.run(["uptime"], capture_output=True, text=True, check=True).stdout.strip()
        load = text[text.index("load average"):]
    except (OSError, subprocess.CalledProcessError, ValueError):
        with open("/proc/loadavg", encoding="ascii") as fh:
            load = "load average: " + ", ".join(fh.read().split()[:3])
    return f"{load} ({os.cpu_count()} CPUs)"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=2.0, help="simulated seconds per run (default 2)")
    parser.add_argument("--repeat", type=int, default=3, help="runs per row, the best is kept (default 3)")
    args = parser.parse_args(argv)
    if args.duration <= 0 or args.repeat < 1:
        parser.error("--duration must be > 0 and --repeat >= 1")
    print(f"nominal case (eq. 80-85), {args.duration:g} s simulated, best of {args.repeat}; "
          f"before: {machine_load()}")
    print()
    print("| integrator | dt (s) | built-in rbf (µs/step) | PythonRBFController (µs/step) | ratio "
          "| Python calls/step | µs per call |")
    print("|---|---|---|---|---|---|---|")
    for integrator, dt in CASES:
        cfg = flexarm.paper_config().replace(**{"time.integrator": integrator, "time.dt": dt,
                                                "time.duration": args.duration,
                                                "time.record_every": 20 * dt})
        builtin = time_per_step(cfg, False, args.repeat)
        python = time_per_step(cfg, True, args.repeat)
        calls = calls_per_step(cfg)
        per_call = (python - builtin) / calls
        print(f"| {integrator} | {dt:g} | {builtin * 1e6:.1f} | {python * 1e6:.1f} | {python / builtin:.0f} "
              f"| {calls:.2f} | {per_call * 1e6:.1f} |")
    print()
    print(f"after: {machine_load()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
