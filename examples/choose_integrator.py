"""Which integrator for this configuration? A small work-precision study of all five on your own case.

Runs the configuration (the paper's nominal case by default, or ``--config FILE.toml``) with every
integrator over a short ladder of settings, measures each run's error against a tight Radau reference
(rtol 1e-10) and its wall time (the fastest of ``--repeat`` runs), and reports the cheapest run at each
accuracy. Writes, into ``--out`` (default flexarm-output/integrators):

* ``integrators.csv``: one row per run: integrator, setting, wall time, error, steps, right-hand sides;
* ``integrators.png``: the work-precision diagram (wall time against error), one line per integrator.

Error: the largest difference in the joint angles (rad) or tip deflections (m) over the records. The
explicit scheme runs at 0.9 of its stability limit and half of that; the fixed steps lie on the record
grid of ``--record-every``.

Run::

    python examples/choose_integrator.py                      # the nominal case, 1 s
    python examples/choose_integrator.py --config my.toml --duration 3
"""
from __future__ import annotations

import argparse
import csv
import math
import os
import sys
import time
from dataclasses import asdict, dataclass
from typing import Dict, List, Optional, Tuple

import numpy as np

import flexarm

TARGETS = (1e-3, 1e-5, 1e-7)
FIXED = {"trapezoidal": (1e-3, 5e-4, 2.5e-4, 1.25e-4)}
TOLERANCES = {"adaptive": (1e-2, 1e-3, 1e-4), "radau": (1e-2, 1e-4, 1e-6), "dop853": (1e-3, 1e-5, 1e-7)}
STYLE = {"trapezoidal": "o-", "explicit": "s-", "adaptive": "D-", "radau": "*-", "dop853": "h-"}


@dataclass
class Run:
    """One run of the study."""
    integrator: str
    setting: str
    wall_ms: float
    error: float
    steps: int
    rejected: int
    rhs: Optional[int]     # right-hand sides (dop853 counts them)


def outputs(res) -> np.ndarray:
    """The joint angles and the tip deflections at every record, side by side."""
    n = len(res.t)
    return np.concatenate([np.asarray(res.theta).reshape(n, -1), np.asarray(res.tip).reshape(n, -1)], axis=1)


def on_grid(dt: float, record_every: float) -> float:
    """The largest step <= dt that divides the record interval."""
    return record_every / math.ceil(record_every / dt - 1e-9)


def plan(cfg: flexarm.Config) -> List[Tuple[str, str, Dict[str, object]]]:
    """(integrator, setting, changes) of every run."""
    every = cfg.time.record_every
    runs: List[Tuple[str, str, Dict[str, object]]] = []
    for dt in FIXED["trapezoidal"]:
        step = on_grid(dt, every)
        runs.append(("trapezoidal", f"dt = {step:.3g} s", {"time.integrator": "trapezoidal", "time.dt": step}))
    limit = flexarm.Simulator(cfg.replace(**{"time.integrator": "trapezoidal"})).stability_limit()
    for share in (0.9, 0.45):
        step = on_grid(share * limit, every)
        runs.append(("explicit", f"dt = {step:.3g} s", {"time.integrator": "explicit", "time.dt": step}))
    for name, tols in TOLERANCES.items():
        for tol in tols:
            runs.append((name, f"rtol = {tol:g}", {"time.integrator": name, "time.rtol": tol, "time.atol": tol / 100}))
    return runs


def cheapest(rows: List[Run], target: float) -> Optional[Run]:
    """The fastest run whose error is at most target."""
    ok = [r for r in rows if r.error <= target]
    return min(ok, key=lambda r: r.wall_ms) if ok else None


def main(argv: Optional[List[str]] = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--config", help="a TOML configuration (default: the paper's nominal case)")
    p.add_argument("--duration", type=float, default=1.0, help="simulated seconds (default 1)")
    p.add_argument("--record-every", type=float, default=0.01, help="record interval, s (default 0.01)")
    p.add_argument("--repeat", type=int, default=2, help="runs of each setting, the fastest counted (default 2)")
    p.add_argument("--out", default=os.path.join("flexarm-output", "integrators"), help="output directory")
    args = p.parse_args(argv)
    if args.repeat < 1:
        p.error(f"--repeat = {args.repeat} is out of range: expected an integer >= 1")
    if not args.record_every > 0:
        p.error(f"--record-every = {args.record_every:g} is out of range: expected a positive interval (s)")
    try:
        base = flexarm.Config.load(args.config) if args.config else flexarm.paper_config()
        cfg = base.replace(**{"time.duration": args.duration, "time.record_every": args.record_every,
                              "time.dt": on_grid(base.time.dt, args.record_every)})
    except (OSError, flexarm.ConfigError) as err:
        p.error(str(err))
    print(f"reference: radau, rtol 1e-10 ({cfg.kind}, {args.duration:g} s)", file=sys.stderr)
    ref = outputs(flexarm.Simulator(cfg.replace(**{"time.integrator": "radau", "time.rtol": 1e-10,
                                                   "time.atol": 1e-12})).run())
    rows: List[Run] = []
    for name, setting, changes in plan(cfg):
        wall = math.inf
        for _ in range(args.repeat):
            sim = flexarm.Simulator(cfg.replace(**changes))
            t0 = time.perf_counter()
            res = sim.run()
            wall = min(wall, time.perf_counter() - t0)
        st = sim.newton_stats()
        rows.append(Run(name, setting, round(wall * 1e3, 3), float(np.abs(outputs(res) - ref).max()),
                        st["accepted_steps"], st["rejected_steps"], st.get("rhs_evaluations")))
    os.makedirs(args.out, exist_ok=True)
    with open(os.path.join(args.out, "integrators.csv"), "w", newline="", encoding="utf-8") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(asdict(rows[0])))
        writer.writeheader()
        writer.writerows(asdict(r) for r in rows)
    print(f"{'integrator':<12} {'setting':<18} {'wall ms':>9} {'error':>9} {'steps':>8}")
    for r in sorted(rows, key=lambda r: r.error):
        print(f"{r.integrator:<12} {r.setting:<18} {r.wall_ms:9.2f} {r.error:9.2e} {r.steps:>8}")
    print("\nthe cheapest run at each accuracy:")
    for target in TARGETS:
        best = cheapest(rows, target)
        print(f"  error <= {target:g}: " + ("none of these runs" if best is None else
                                           f"{best.integrator} ({best.setting}), {best.wall_ms:.2f} ms"))
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 4.8))
    for name in STYLE:
        pts = sorted((r for r in rows if r.integrator == name), key=lambda r: r.error)
        ax.loglog([max(r.error, 1e-14) for r in pts], [r.wall_ms for r in pts], STYLE[name], label=name, ms=6)
    for target in TARGETS:
        ax.axvline(target, color="0.85", lw=0.8, zorder=0)
    ax.set_xlabel("max error over the run in θ (rad) and tip deflection (m)")
    ax.set_ylabel(f"wall time of a {args.duration:g} s run (ms)")
    ax.set_title(f"Work-precision of the integrators ({cfg.kind}, {args.duration:g} s)", fontsize=10)
    ax.grid(True, which="both", alpha=0.25)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(os.path.join(args.out, "integrators.png"), dpi=120)
    plt.close(fig)
    print(f"wrote {os.path.join(args.out, 'integrators.csv')} and integrators.png", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
