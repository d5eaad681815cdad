"""Cost and agreement of the explicit scheme's stability analysis, structured against dense.

For each case and grid: the structured analysis (the beam stencil's bound plus a dense border
block, used above 400 states) and the dense eigen-analysis of the whole one-step amplification
matrix, their wall times and limits, and the relative difference.  Run::

    python bench/stability.py                 # dx = 0.006 (three cases) and 0.003 (nominal)
    python bench/stability.py --quick         # dx = 0.006, nominal only

The dense analysis at dx = 0.003 takes about 100 s; ``flexarm check`` of that grid, modes
included, takes about 2 s.  It prints a markdown table (bench/RESULTS.md keeps the measured one).
"""
from __future__ import annotations

import argparse
import time

import flexarm
from flexarm import _core


def cases(quick: bool):
    yield "nominal", flexarm.paper_config(), 0.006
    if quick:
        return
    yield "comparison", flexarm.comparison_config(), 0.006
    yield "nominal, Jt1 = 1e-3 kg m², rotary tips", flexarm.paper_config().replace(
        **{"plant.Jt1": 1e-3, "plant.tip_moment": "rotary"}), 0.006
    yield "nominal", flexarm.paper_config(), 0.003


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="dx = 0.006, nominal only")
    args = ap.parse_args()
    print("| case | dx (m) | states | structured (s) | limit (s) | dense (s) | limit (s) | structured/dense − 1 |")
    print("|---|---|---|---|---|---|---|---|")
    for name, base, dx in cases(args.quick):
        cfg = base.replace(**{"grid.dx": dx, "time.integrator": "explicit"})
        sim = _core.Simulator(cfg.to_dict(), False)
        t0 = time.perf_counter()
        structured = sim.stability_limit("structured")
        t1 = time.perf_counter()
        dense = sim.stability_limit("dense")
        t2 = time.perf_counter()
        print(f"| {name} | {dx} | {cfg.n_state} | {t1 - t0:.3f} | {structured:.7g} | {t2 - t1:.1f} | "
              f"{dense:.7g} | {structured / dense - 1:+.1e} |", flush=True)


if __name__ == "__main__":
    main()
