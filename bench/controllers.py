"""Cost of each controller path: the paper's law built in, written in Python, and compiled with numba.

Time per plant step of the nominal case (eq. 80-85), the same law three ways:

* ``builtin``: ``controller.kind = "rbf"`` (C++);
* ``python``: :class:`flexarm.controllers.PythonRBFController`, called with the GIL at every call;
* ``compiled``: ``examples/compiled_rbf.py``, a numba ``cfunc`` called through a C pointer.

Each row is the best of ``--repeat`` runs of ``--duration`` simulated seconds (construction, and the
one-off numba compilation, outside the timing), for the implicit trapezoidal rule at the paper's
dt and the explicit scheme at a stable dt.  Run::

    python bench/controllers.py --duration 2 --repeat 5

It prints a markdown table (bench/RESULTS.md keeps the measured one) and the machine's load.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time

import flexarm
from flexarm.controllers import PythonRBFController

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(os.path.dirname(HERE), "examples"))
sys.dont_write_bytecode = True
import compiled_rbf  # noqa: E402

#: Integrators and the step each is timed at: the paper's dt for the trapezoidal rule, half of it for
#: the explicit scheme (the paper's dt is above its stability limit, 4.29e-4 s on the nominal grid).
CASES = (("trapezoidal", 5e-4), ("explicit", 2.5e-4))
PATHS = ("builtin", "python", "compiled")


def controller(path: str, cfg):
    if path == "builtin":
        return None
    if path == "python":
        return PythonRBFController(cfg)
    return compiled_rbf.make_controller(cfg)


def time_per_step(cfg, path: str, repeat: int) -> float:
    """Best wall time per step (s) of ``repeat`` runs of ``cfg``."""
    best = float("inf")
    for _ in range(repeat):
        sim = flexarm.Simulator(cfg, controller=controller(path, cfg))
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
    """Law calls per plant step (the implicit rule calls the law at every Newton iterate and, when it
    refreshes its Jacobian, at coloured perturbations)."""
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
    if not args.duration > 0 or args.repeat < 1:
        parser.error("--duration must be > 0 and --repeat >= 1")
    print(f"nominal case (eq. 80-85), {args.duration:g} s simulated, best of {args.repeat}; "
          f"before: {machine_load()}")
    print()
    print("| integrator | dt (s) | law calls/step | built-in (µs/step) | Python (µs/step) | compiled (µs/step) "
          "| Python / built-in | compiled / built-in |")
    print("|---|---|---|---|---|---|---|---|")
    for integrator, dt in CASES:
        cfg = flexarm.paper_config().replace(**{"time.integrator": integrator, "time.dt": dt,
                                                "time.duration": args.duration,
                                                "time.record_every": 20 * dt})
        flexarm.Simulator(cfg, controller=controller("compiled", cfg))       # numba compiles once, untimed
        t = {path: time_per_step(cfg, path, args.repeat) for path in PATHS}
        print(f"| {integrator} | {dt:g} | {calls_per_step(cfg):.2f} | {t['builtin'] * 1e6:.2f} "
              f"| {t['python'] * 1e6:.1f} | {t['compiled'] * 1e6:.2f} | {t['python'] / t['builtin']:.0f} "
              f"| {t['compiled'] / t['builtin']:.2f} |")
    print()
    print(f"after: {machine_load()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
