#!/usr/bin/env python3
"""Work-precision: every flexarm integrator against scipy and SUNDIALS on flexarm's own right-hand side.

    python bench/work_precision.py                       # about 4 minutes; writes docs/work_precision.png
    python bench/work_precision.py --json wp.json        # the measurements as JSON too
    python bench/work_precision.py --quick               # fewer points, no BDF/LSODA (about a minute)

The case: the paper's nominal closed loop (eq. 80-85: the set-point step at t = 0, the RBF law),
3 s, grid.dx = 0.06 (58 states), records every 10 ms. **Error**: the largest |Δθ| (rad) or |Δ tip
deflection| (m) over the records against a reference: Radau at rtol = 1e-10, atol = 1e-12, checked
against the trapezoidal rule's Richardson extrapolation from dt = 5e-4/64 and 5e-4/128 (their
difference is printed; it is the extrapolation's own error, about 3e-10).

flexarm's integrators (the C++ core, `Simulator.run`, best of ``--repeat`` interleaved rounds):
the trapezoidal rule and the explicit scheme over ladders of dt; TR-BDF2 ("adaptive"), Radau IIA
("radau") and DOP853 ("dop853") over ladders of rtol with atol = rtol / 100. The peers integrate the same closed loop,
``Simulator.rhs`` (the core's right-hand side, called from Python, the law inside it), timed once:
scipy's ``solve_ivp`` (Radau, BDF, LSODA, DOP853) and, if scikit-sundae is installed (the ``bench``
extra: ``pip install -e ".[bench]"``), SUNDIALS CVODE (BDF, dense direct solver, its own
difference-quotient Jacobian). Work counts are printed beside the times: right-hand sides (RHS),
Jacobians (J), factorisations (LU), accepted and rejected steps. Wall times at the target errors
1e-3, 1e-5, 1e-7, 1e-9 come from log-log interpolation along each curve.

And, where it is built, CVODE linked natively against the core's C++ right-hand side with its sparse
KLU solver and the core's coloured Jacobian (bench/cvode_native.cpp: ``cmake -S . -B build-bench
-DFLEXARM_BENCH=ON -DFLEXARM_SUNDIALS=ON`` with SUNDIALS installed, e.g. Debian's libsundials-dev;
``--cvode-native PATH`` names another build): no Python in its loop, the same comparison the core's
own integrators get.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from typing import Any, Dict, List, Optional

import numpy as np

import flexarm
from flexarm.config import paper_config

DURATION = 3.0
RECORD_EVERY = 0.01
TARGETS = (1e-3, 1e-5, 1e-7, 1e-9)
TRAPEZOIDAL = (1e-3, 5e-4, 2.5e-4, 1.25e-4, 6.25e-5, 3.125e-5, 1.5625e-5, 7.8125e-6)
EXPLICIT = (4e-4, 2e-4, 1e-4)
ADAPTIVE = (1e-1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6)
RADAU = (1e-1, 3e-2, 1e-2, 3e-3, 1e-3, 3e-4, 1e-4, 1e-5, 1e-6, 1e-7)
DOP853 = (1e-1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8)
SCIPY = {"Radau": (1e-2, 1e-3, 1e-4), "BDF": (1e-3, 1e-4), "LSODA": (1e-3, 1e-5), "DOP853": (1e-3, 1e-6)}
CVODE_TOLS = (1e-3, 1e-4, 1e-5, 1e-6)
NATIVE_CVODE = (1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8)


def base() -> flexarm.Config:
    return paper_config().replace(**{"time.duration": DURATION, "time.record_every": RECORD_EVERY,
                                     "grid.dx": 0.06})


def outputs(r) -> np.ndarray:
    """θ1, θ2 and the two tip deflections at every record, as (records, 4)."""
    return np.concatenate([np.asarray(r.theta).reshape(len(r.t), -1), np.asarray(r.tip).reshape(len(r.t), -1)], 1)


def reference(log) -> Dict[str, Any]:
    cfg = base()
    log("reference: Radau rtol 1e-10, atol 1e-12; check: trapezoidal Richardson from dt/64, dt/128")
    ref = outputs(flexarm.Simulator(cfg.replace(**{"time.integrator": "radau", "time.rtol": 1e-10,
                                                   "time.atol": 1e-12})).run())
    looser = outputs(flexarm.Simulator(cfg.replace(**{"time.integrator": "radau", "time.rtol": 1e-9,
                                                      "time.atol": 1e-11})).run())
    a, b = (outputs(flexarm.Simulator(cfg.replace(**{"time.dt": 5e-4 / k})).run()) for k in (64, 128))
    rich = (4 * b - a) / 3
    return {"outputs": ref, "vs_richardson": float(np.abs(rich - ref).max()),
            "richardson_correction": float(np.abs(b - a).max() / 3),
            "vs_radau_1e-9": float(np.abs(looser - ref).max())}


def flexarm_runs(ref: np.ndarray, repeat: int, quick: bool, log) -> Dict[str, List[Dict[str, Any]]]:
    cfg = base()
    plan: List[tuple] = []
    for dt in TRAPEZOIDAL[:5] if quick else TRAPEZOIDAL:
        plan.append(("trapezoidal", {"time.dt": dt}, {"dt": dt}))
    for dt in EXPLICIT:
        plan.append(("explicit", {"time.integrator": "explicit", "time.dt": dt}, {"dt": dt}))
    for tol in ADAPTIVE[:4] if quick else ADAPTIVE:
        plan.append(("adaptive", {"time.integrator": "adaptive", "time.rtol": tol, "time.atol": tol / 100},
                     {"rtol": tol}))
    for tol in RADAU[::2] if quick else RADAU:
        plan.append(("radau", {"time.integrator": "radau", "time.rtol": tol, "time.atol": tol / 100}, {"rtol": tol}))
    for tol in DOP853[::2] if quick else DOP853:
        plan.append(("dop853", {"time.integrator": "dop853", "time.rtol": tol, "time.atol": tol / 100},
                     {"rtol": tol}))
    best: List[float] = [math.inf] * len(plan)
    rows: List[Dict[str, Any]] = [{} for _ in plan]
    for round_ in range(repeat):               # interleaved: a slow spell of the machine hits every method
        for i, (name, changes, setting) in enumerate(plan):
            sim = flexarm.Simulator(cfg.replace(**changes))
            t0 = time.perf_counter()
            res = sim.run()
            wall = time.perf_counter() - t0
            if wall < best[i]:
                best[i] = wall
            if round_ == 0:
                st = sim.newton_stats()
                rows[i] = dict(setting, error=float(np.abs(outputs(res) - ref).max()),
                               accepted=st.get("accepted_steps"), rejected=st.get("rejected_steps"),
                               newton=st.get("newton_iterations"), jacobians=st.get("jacobian_updates"),
                               factorizations=st.get("factorizations"), rhs=st.get("rhs_evaluations"))
    curves: Dict[str, List[Dict[str, Any]]] = {}
    for (name, _, _), row, wall in zip(plan, rows, best):
        row["wall_time"] = wall
        curves.setdefault(name, []).append(row)
        setting = f"dt {row['dt']:g}" if "dt" in row else f"rtol {row['rtol']:g}"
        log(f"  {name:<11} {setting:<14} {wall * 1e3:9.2f} ms  error {row['error']:.2e}  "
            f"steps {row['accepted']} (+{row['rejected']})  LU {row['factorizations']}")
    return curves


def peer_runs(ref: np.ndarray, quick: bool, log) -> Dict[str, List[Dict[str, Any]]]:
    from scipy.integrate import solve_ivp

    sim = flexarm.Simulator(base())
    y0 = np.array(sim.state, dtype=float)
    t_eval = np.arange(len(ref)) * RECORD_EVERY
    tip_index = [sim.layout["u1"].stop - 1, sim.layout["u2"].stop - 1]

    def out_of(Y: np.ndarray) -> np.ndarray:        # Y: (n, records)
        return np.concatenate([Y[:2].T, Y[tip_index].T], 1)

    rhs = sim.rhs
    curves: Dict[str, List[Dict[str, Any]]] = {}
    for method, tols in SCIPY.items():
        if quick and method in ("BDF", "LSODA"):
            continue
        for tol in tols[:1] if quick else tols:
            t0 = time.perf_counter()
            sol = solve_ivp(lambda t, y: rhs(y, t), (0.0, DURATION), y0, method=method, rtol=tol, atol=tol / 100,
                            t_eval=t_eval)
            wall = time.perf_counter() - t0
            row: Dict[str, Any] = {"rtol": tol, "wall_time": wall, "rhs": int(sol.nfev), "jacobians": int(sol.njev),
                                   "factorizations": int(sol.nlu)}
            if sol.success and sol.y.shape[1] == len(ref):
                row["error"] = float(np.abs(out_of(sol.y) - ref).max())
            else:
                row["failed"] = sol.message
            curves.setdefault(f"scipy_{method}", []).append(row)
            log(f"  scipy {method:<6} rtol {tol:<8g} {wall:8.2f} s  " +
                (f"error {row['error']:.2e}" if "error" in row else f"failed: {row['failed']}") +
                f"  RHS {row['rhs']}  J {row['jacobians']}  LU {row['factorizations']}")
    try:
        from sksundae.cvode import CVODE
    except ImportError:
        log("  CVODE: scikit-sundae is not installed (pip install -e '.[bench]'): skipped")
        return curves
    for tol in CVODE_TOLS[:2] if quick else CVODE_TOLS:
        def f(t: float, y: np.ndarray, yp: np.ndarray) -> None:
            yp[:] = rhs(y, t)

        solver = CVODE(f, method="BDF", rtol=tol, atol=tol / 100)
        t0 = time.perf_counter()
        sol = solver.solve(t_eval, y0)
        wall = time.perf_counter() - t0
        row = {"rtol": tol, "wall_time": wall, "rhs": int(sol.nfev), "jacobians": int(sol.njev)}
        if sol.success and sol.y.shape[0] == len(ref):
            row["error"] = float(np.abs(out_of(sol.y.T) - ref).max())
        else:
            row["failed"] = str(sol.message)
        curves.setdefault("cvode_BDF", []).append(row)
        log(f"  CVODE BDF  rtol {tol:<8g} {wall:8.2f} s  " +
            (f"error {row['error']:.2e}" if "error" in row else f"failed: {row['failed']}") +
            f"  RHS {row['rhs']}  J {row['jacobians']}")
    return curves


def native_cvode_runs(ref: np.ndarray, binary: str, repeat: int, quick: bool, log) -> List[Dict[str, Any]]:
    """CVODE (BDF, sparse KLU) linked natively against the core's right-hand side: bench/cvode_native.cpp,
    built with -DFLEXARM_BENCH=ON -DFLEXARM_SUNDIALS=ON where SUNDIALS is installed."""
    import subprocess

    sim = flexarm.Simulator(base())
    idx = [0, 1, sim.layout["u1"].stop - 1, sim.layout["u2"].stop - 1]
    tols = NATIVE_CVODE[::2] if quick else NATIVE_CVODE
    proc = subprocess.run([binary, "--rtol", ",".join(f"{t:g}" for t in tols), "--atol-ratio", "0.01",
                           "--duration", f"{DURATION:g}", "--dx", "0.06", "--every", f"{RECORD_EVERY:g}",
                           "--outputs", ",".join(map(str, idx)), "--repeats", str(repeat)],
                          capture_output=True, text=True, check=True)
    rows = []
    for line in proc.stdout.splitlines():
        row = json.loads(line)
        out = np.asarray(row.pop("outputs")).reshape(-1, 4)
        if row["status"] >= 0 and out.shape == ref.shape:
            row["error"] = float(np.abs(out - ref).max())
        else:
            row["failed"] = f"CVODE status {row['status']}"
        row["accepted"] = row.pop("steps")
        rows.append(row)
        log(f"  CVODE/KLU native rtol {row['rtol']:<8g} {row['wall_time'] * 1e3:9.2f} ms  " +
            (f"error {row['error']:.2e}" if "error" in row else row["failed"]) +
            f"  steps {row['accepted']} (+{row['rejected']})  RHS {row['rhs']} + {row['jacobian_rhs']} in "
            f"{row['jacobians']} J  LU {row['factorizations']}")
    return rows


def at_error(points: List[Dict[str, Any]], target: float) -> Optional[float]:
    """Wall time at error `target` along a curve (log-log interpolation between the two points that
    bracket it; the cheapest more accurate point if every one is below it; None if none reaches it)."""
    pts = sorted((p["error"], p["wall_time"]) for p in points if p.get("error", 0) > 0)
    for (e0, w0), (e1, w1) in zip(pts, pts[1:]):
        if e0 <= target <= e1:
            s = 0.0 if e1 == e0 else math.log(target / e0) / math.log(e1 / e0)
            return math.exp(math.log(w0) + s * (math.log(w1) - math.log(w0)))
    below = [w for e, w in pts if e <= target]
    return min(below) if below else None


def plot(curves: Dict[str, List[Dict[str, Any]]], path: str, ref_note: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    styles: Dict[str, tuple] = {
        "trapezoidal": ("C0", "o", "-", "flexarm trapezoidal (dt ladder)"),
        "explicit": ("C1", "s", "-", "flexarm explicit (dt ladder)"),
        "adaptive": ("C3", "D", "-", "flexarm adaptive TR-BDF2 (rtol ladder)"),
        "radau": ("k", "*", "-", "flexarm Radau IIA (rtol ladder)"),
        "dop853": ("darkcyan", "h", "-", "flexarm DOP853 (rtol ladder)"),
        "scipy_Radau": ("C2", "^", "--", "scipy Radau on Simulator.rhs"),
        "scipy_BDF": ("C4", "v", "--", "scipy BDF on Simulator.rhs"),
        "scipy_LSODA": ("C5", "<", "--", "scipy LSODA on Simulator.rhs"),
        "scipy_DOP853": ("C6", ">", "--", "scipy DOP853 on Simulator.rhs"),
        "cvode_BDF": ("C9", "P", "--", "SUNDIALS CVODE BDF on Simulator.rhs"),
        "cvode_native_KLU": ("C8", "X", "-", "SUNDIALS CVODE BDF + KLU linked to the C++ right-hand side"),
    }
    fig, ax = plt.subplots(figsize=(11.5, 5.8))
    for name, pts in curves.items():
        ok = sorted((q for q in pts if "error" in q), key=lambda q: q["error"])
        if not ok:
            continue
        colour, marker, ls, label = styles.get(name, ("0.5", "x", ":", name))
        ax.loglog([q["error"] for q in ok], [q["wall_time"] for q in ok], marker=marker, color=colour, ls=ls,
                  label=label, lw=1.5 if name in ("radau", "dop853") else 1.1,
                  ms=8 if name in ("radau", "dop853") else 5)
    for t in TARGETS:
        ax.axvline(t, color="0.85", lw=0.8, zorder=0)
    ax.set_xlabel("max error over the run in θ (rad) and tip deflection (m)")
    ax.set_ylabel(f"wall time of a {DURATION:g} s run (s)")
    ax.set_title("Work-precision, the paper's nominal loop, 3 s, dx = 0.06 (58 states)\n"
                 "solid: flexarm's integrators in C++; dashed: peers calling the same right-hand side "
                 "from Python", fontsize=9)
    ax.grid(True, which="both", alpha=0.25)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    ax.text(0.01, 0.01, ref_note + "\n(bench/work_precision.py)", transform=ax.transAxes, fontsize=7, color="0.35")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: Optional[List[str]] = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--repeat", type=int, default=3, help="interleaved rounds of the flexarm runs (default 3)")
    p.add_argument("--quick", action="store_true", help="fewer points, no scipy BDF/LSODA")
    p.add_argument("--no-peers", action="store_true", help="flexarm's integrators only")
    p.add_argument("--json", metavar="FILE", help="write the measurements as JSON")
    p.add_argument("--replot", metavar="FILE.json", help="draw the diagram of an earlier --json output, run nothing")
    p.add_argument("--cvode-native", metavar="PATH", help="the flexarm_cvode executable (default "
                   "build-bench/flexarm_cvode, if built)")
    p.add_argument("--plot", metavar="FILE.png", default=os.path.join(os.path.dirname(__file__), "..", "docs",
                                                                      "work_precision.png"),
                   help="where the diagram goes (default docs/work_precision.png)")
    args = p.parse_args(argv)
    if args.repeat < 1:
        p.error(f"--repeat = {args.repeat} is out of range: expected an integer >= 1")

    def log(msg: str) -> None:
        print(msg, file=sys.stderr, flush=True)

    if args.replot:
        with open(args.replot, encoding="utf-8") as fh:
            earlier = json.load(fh)
        note = (f"reference: Radau rtol 1e-10 (within {earlier['reference']['vs_richardson']:.1g} of the trapezoidal "
                f"Richardson extrapolation)")
        plot(earlier["curves"], args.plot, note)
        return 0

    load = os.getloadavg()
    refd = reference(log)
    ref = refd.pop("outputs")
    log(f"  reference vs Richardson {refd['vs_richardson']:.2g} (its correction {refd['richardson_correction']:.2g}), "
        f"vs Radau 1e-9 {refd['vs_radau_1e-9']:.2g}")
    curves = flexarm_runs(ref, args.repeat, args.quick, log)
    if not args.no_peers:
        curves.update(peer_runs(ref, args.quick, log))
    native = args.cvode_native or os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "build-bench",
                                               "flexarm_cvode")
    if os.path.exists(native):
        curves["cvode_native_KLU"] = native_cvode_runs(ref, native, args.repeat, args.quick, log)
    else:
        log(f"  CVODE native: {native} not built (cmake -DFLEXARM_BENCH=ON -DFLEXARM_SUNDIALS=ON, with "
            f"SUNDIALS installed): skipped")
    matched = {name: {f"{t:g}": at_error(pts, t) for t in TARGETS} for name, pts in curves.items()}
    print(f"\nWork-precision, nominal case {DURATION:g} s, dx 0.06 (load average before {load[0]:.2f}); "
          f"reference within {max(refd['vs_richardson'], refd['vs_radau_1e-9']):.1g}")
    print(f"{'method':<14} {'setting':>12} {'wall ms':>10} {'error':>9} {'steps':>8} {'rej':>5} {'RHS':>8} {'LU':>6}")
    for name, pts in curves.items():
        for q in pts:
            setting = f"dt={q['dt']:g}" if "dt" in q else f"rtol={q['rtol']:g}"
            err = f"{q['error']:9.2e}" if "error" in q else "   failed"
            print(f"{name:<14} {setting:>12} {q['wall_time'] * 1e3:10.2f} {err} {q.get('accepted') or '':>8} "
                  f"{q.get('rejected') if q.get('rejected') is not None else '':>5} {q.get('rhs') or '':>8} "
                  f"{q.get('factorizations') if q.get('factorizations') is not None else '':>6}")
    print("\nwall time (ms) at the target errors (log-log interpolation along each curve):")
    print(f"{'method':<14} " + " ".join(f"{t:>10g}" for t in TARGETS))
    for name, row in matched.items():
        print(f"{name:<14} " + " ".join(f"{'—':>10}" if row[f'{t:g}'] is None else f"{row[f'{t:g}'] * 1e3:10.2f}"
                                          for t in TARGETS))
    tr, ad = matched.get("trapezoidal", {}), matched.get("adaptive", {})
    cv = matched.get("cvode_native_KLU", {})

    def ratio(a: Optional[float], b: Optional[float]) -> str:
        return "—" if a is None or b is None else f"{a / b:.2f}x"

    for name in ("radau", "dop853"):
        r = matched.get(name, {})
        print(f"\n{name} against: trapezoidal at 1e-7 " + ratio(tr.get("1e-07"), r.get("1e-07")) +
              ", at 1e-5 " + ratio(tr.get("1e-05"), r.get("1e-05")) + "; adaptive at 1e-3 " +
              ratio(ad.get("0.001"), r.get("0.001")) + "; native CVODE at 1e-7 " +
              ratio(cv.get("1e-07"), r.get("1e-07")) + " and at 1e-9 " + ratio(cv.get("1e-09"), r.get("1e-09")) +
              f" (speed-ups: the other's time / {name}'s)")
    plot(curves, args.plot, f"reference: Radau rtol 1e-10 (within {refd['vs_richardson']:.1g} of the trapezoidal "
                            f"Richardson extrapolation)")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump({"command": "python bench/work_precision.py " + " ".join(argv or sys.argv[1:]),
                       "load_before": load, "reference": refd, "curves": curves, "at_target": matched}, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
