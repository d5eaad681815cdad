#!/usr/bin/env python3
"""Side-by-side timings of one flexarm run, plus the throughput of run_batch and a sweep's memory.

    python bench/compare.py                  # 15 s nominal case: C++ core, NumPy twin, scipy Radau/BDF
    python bench/compare.py --quick          # a 1.5 s smoke run of everything (about a minute)
    python bench/compare.py --only batch memory --json

Sections (``--only`` picks some):

precision
    Time to solution at matched accuracy (a work-precision diagram, drawn to ``--plot``): for the
    nominal case and for the same case with a quintic reference (no torque step at t = 0), the
    wall time and the error (as in ``solvers``, against the trapezoidal rule at dt/32) of the
    trapezoidal rule at dt = 2e-3 ... 1.25e-4 s, the explicit scheme at 4e-4 ... 1e-4 s, the adaptive
    integrator at rtol = atol = 1e-3 ... 1e-6 and scipy's Radau and BDF on the twin's right-hand side
    at rtol = 1e-2 ... 1e-3 (atol = rtol/100); then each method's wall time at the error of today's
    default (trapezoidal, dt = 5e-4 s), interpolated along its curve.
solvers
    The nominal case (eq. 80-85) over ``--duration`` seconds, recorded every 10 ms, with
    (a) the C++ core (``flexarm.Simulator``), trapezoidal at dt = 5e-4 s and explicit at
    dt = 4e-4 s (below its stability limit 4.29e-4 s); (b) the NumPy twin
    (``flexarm.reference.Simulator``) with the same integrators and steps; (c)
    ``scipy.integrate.solve_ivp`` (Radau, BDF) on the twin's right-hand side
    ``flexarm.reference.rhs``, with scipy's own finite-difference Jacobian, at matched accuracy:
    for atol = rtol and for atol = rtol/100, the loosest rtol of a half-decade ladder
    (1e-2, 3e-3, 1e-3, ...) whose error is at most the C++ trapezoidal run's; the faster of the
    two counts.  "Error" is the largest absolute difference, over every record, of θ1, θ2
    (rad) and the tip deflections u1(L1), u2(L2) (m) from a reference solution of the same
    semi-discrete ODE: the C++ trapezoidal rule at dt/32 (its own error is estimated from the run
    at dt/16 as |y(dt/16) - y(dt/32)| / 3 and printed).  C++ times are the best of
    ``--repeat`` runs of ``run()`` (construction excluded, here and for the twin);
    the NumPy twin's ``run()`` and scipy's ``solve_ivp`` are timed once.
kernels
    The NumPy twin's costs per call on the nominal grid (58 states), to set beside
    ``flexarm_bench --kernels`` (the C++ core's): one right-hand side ``flexarm.reference.rhs``, one
    Newton solve (the product with the inverse of I - dt/2 J that the twin keeps), and the rest of
    one Newton iteration (residual, update, norms), median of ``--repeat`` batches.
batch
    ``flexarm.run_batch`` of 16 nominal runs of 3 s (``--quick``: 8 of 1.5 s) with 1 and 2
    workers, best of 3; prints the speed-up and the process CPU time per wall second (2.0 when
    both threads really run side by side; lower when other work shares the cores).
memory
    Peak RSS (``resource.getrusage``, in a fresh process) of a summary-only ``flexarm.sweep`` of
    ``--memory-runs`` Monte Carlo runs of ``--memory-duration`` s (default 10 000 runs of 0.2 s;
    ``--quick``: 500), against the RSS after one warm-up run; and the size of one 15 s Results,
    which bounds what each worker holds in flight.

The load average is printed before and after, since the timings depend on what else runs.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import platform
import resource
import subprocess
import sys
import time
from typing import Any, Dict, List, Optional

import numpy as np

import flexarm
from flexarm import paper_config, reference

#: atol = factor * rtol for solve_ivp: each factor has its own ladder, the fastest matched run counts.
ATOL_FACTORS = (1.0, 1e-2)
#: Tolerance ladder of solve_ivp, loosest first (half decades).
TOLERANCES = (1e-2, 3e-3, 1e-3, 3e-4, 1e-4, 3e-5, 1e-5, 3e-6, 1e-6)
#: Refinement of the reference run (C++ trapezoidal at dt / REFERENCE_FACTOR).
REFERENCE_FACTOR = 32
RECORD_EVERY = 0.01
DT_TRAPEZOIDAL = 5e-4
DT_EXPLICIT = 4e-4


def nominal(duration: float, **changes: Any) -> flexarm.Config:
    return paper_config().replace(**{"time.duration": duration, "time.record_every": RECORD_EVERY,
                                     **changes})


def load() -> List[float]:
    return [round(x, 2) for x in os.getloadavg()]


def machine() -> Dict[str, Any]:
    cpu = ""
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            cpu = next((line.split(":", 1)[1].strip() for line in fh if line.startswith("model name")), "")
    except OSError:  # pragma: no cover - not Linux
        pass
    import scipy

    return {"cpus": os.cpu_count(), "cpu": cpu, "python": platform.python_version(),
            "numpy": np.__version__, "scipy": scipy.__version__, "flexarm": flexarm.__version__,
            "platform": platform.platform()}


# ---------------------------------------------------------------------------------------------
# solvers


def error(theta: np.ndarray, tip: np.ndarray, ref: flexarm.Results) -> float:
    """Largest |Δθ| (rad) or |Δ tip deflection| (m) against the reference, over every record."""
    return float(max(np.max(np.abs(theta - ref.theta)), np.max(np.abs(tip - ref.tip))))


def solve_ivp_run(cfg: flexarm.Config, method: str, tol: float, atol: float, times: np.ndarray):
    from scipy.integrate import solve_ivp

    model = reference.build_model(cfg)
    y0 = reference.initial_state(model)
    lay = reference.state_layout(model)
    t0 = time.perf_counter()
    try:
        with np.errstate(over="ignore", invalid="ignore"):  # a diverging attempt is reported below
            sol = solve_ivp(lambda _t, y: reference.rhs(model, y), (0.0, cfg.time.duration), y0,
                            method=method, t_eval=times, rtol=tol, atol=atol)
    except (ValueError, ArithmeticError, np.linalg.LinAlgError) as err:
        raise RuntimeError(f"diverged ({type(err).__name__}: {err})") from None
    wall = time.perf_counter() - t0
    if sol.status != 0:
        raise RuntimeError(sol.message)
    theta = sol.y[lay["theta"]].T
    tip = np.stack([sol.y[lay["u1"]][-1], sol.y[lay["u2"]][-1]], axis=1)
    return wall, theta, tip, int(sol.nfev), int(sol.njev)


def solvers(duration: float, repeat: int, methods: List[str], log) -> Dict[str, Any]:
    out: Dict[str, Any] = {"duration": duration, "record_every": RECORD_EVERY}
    trap_cfg = nominal(duration)
    expl_cfg = nominal(duration, **{"time.integrator": "explicit", "time.dt": DT_EXPLICIT})

    log(f"reference: C++ trapezoidal at dt/{REFERENCE_FACTOR} and dt/{REFERENCE_FACTOR // 2}")
    ref = flexarm.Simulator(trap_cfg.replace(**{"time.dt": DT_TRAPEZOIDAL / REFERENCE_FACTOR})).run()
    half = flexarm.Simulator(trap_cfg.replace(**{"time.dt": DT_TRAPEZOIDAL / (REFERENCE_FACTOR // 2)})).run()
    out["reference"] = {"solver": f"C++ trapezoidal, dt = {DT_TRAPEZOIDAL / REFERENCE_FACTOR:.4g} s",
                        "estimated_error": error(half.theta, half.tip, ref) / 3.0}

    rows: Dict[str, Dict[str, Any]] = {}
    for name, cfg in (("cpp_trapezoidal", trap_cfg), ("cpp_explicit", expl_cfg)):
        flexarm.Simulator(cfg).run()  # warm-up
        walls = []
        for _ in range(repeat):  # run() only, as for the twin below
            sim = flexarm.Simulator(cfg)
            t0 = time.perf_counter()
            res = sim.run()
            walls.append(time.perf_counter() - t0)
        wall = min(walls)
        rows[name] = {"wall_time": wall, "error": error(res.theta, res.tip, ref), "dt": cfg.time.dt,
                      "steps": res.diagnostics["steps"]}
        log(f"{name:<18} {wall:9.4f} s   error {rows[name]['error']:.3g}")
        rows[name]["_res"] = res
    for name, cfg, twin_of in (("numpy_trapezoidal", trap_cfg, "cpp_trapezoidal"),
                               ("numpy_explicit", expl_cfg, "cpp_explicit")):
        log(f"{name}: one run ...")
        sim = reference.Simulator(cfg)
        t0 = time.perf_counter()
        res = sim.run()
        wall = time.perf_counter() - t0
        cpp = rows[twin_of]["_res"]
        rows[name] = {"wall_time": wall, "error": error(res.theta, res.tip, ref), "dt": cfg.time.dt,
                      "parity_vs_cpp": error(res.theta, res.tip, cpp),
                      "ratio_vs_cpp": wall / rows[twin_of]["wall_time"]}
        log(f"{name:<18} {wall:9.2f} s   error {rows[name]['error']:.3g}   "
            f"{rows[name]['ratio_vs_cpp']:.0f}x the C++ run (same integrator)")
    target = rows["cpp_trapezoidal"]["error"]
    out["target_error"] = target
    for method in methods:
        tried, candidates = [], []
        for factor in ATOL_FACTORS:
            for tol in TOLERANCES:
                try:
                    wall, theta, tip, nfev, njev = solve_ivp_run(trap_cfg, method, tol, factor * tol, ref.t)
                except RuntimeError as failure:
                    tried.append({"rtol": tol, "atol": factor * tol, "failed": str(failure)})
                    log(f"scipy {method:<6} rtol {tol:<7g} atol {factor * tol:<7g} failed: {failure}")
                    continue
                err = error(theta, tip, ref)
                tried.append({"rtol": tol, "atol": factor * tol, "wall_time": wall, "error": err,
                              "nfev": nfev, "njev": njev})
                log(f"scipy {method:<6} rtol {tol:<7g} atol {factor * tol:<7g} {wall:9.2f} s   "
                    f"error {err:.3g}   nfev {nfev}")
                if err <= target:
                    candidates.append(tried[-1])
                    break
        finished = [r for r in tried if "error" in r]
        if not finished:
            rows[f"scipy_{method}"] = {"tried": tried, "matched": False, "failed": True}
            continue
        matched = min(candidates, key=lambda r: r["wall_time"]) if candidates else \
            min(finished, key=lambda r: r["error"])
        row = dict(matched, tried=tried, matched=bool(candidates),
                   ratio_vs_cpp=matched["wall_time"] / rows["cpp_trapezoidal"]["wall_time"])
        rows[f"scipy_{method}"] = row
    for row in rows.values():
        row.pop("_res", None)
    out["runs"] = rows
    return out


def print_solvers(s: Dict[str, Any]) -> None:
    runs, cpp = s["runs"], s["runs"]["cpp_trapezoidal"]["wall_time"]
    print(f"\nNominal case, {s['duration']:g} s simulated, recorded every {s['record_every'] * 1e3:g} ms")
    print(f"reference: {s['reference']['solver']} (estimated error {s['reference']['estimated_error']:.2g})")
    print("error = max over records of |Δθ1|, |Δθ2| (rad), |Δu1(L1)|, |Δu2(L2)| (m)\n")
    print(f"{'solver':<34} {'wall time':>11} {'error':>10} {'x C++ trap.':>12}  notes")
    for name, row in runs.items():
        if row.get("failed"):
            print(f"scipy {name[6:]:<28} every attempt failed")
            continue
        label = {"cpp_trapezoidal": f"C++ trapezoidal dt={row.get('dt', 0):g}",
                 "cpp_explicit": f"C++ explicit dt={row.get('dt', 0):g}",
                 "numpy_trapezoidal": f"NumPy twin trapezoidal dt={row.get('dt', 0):g}",
                 "numpy_explicit": f"NumPy twin explicit dt={row.get('dt', 0):g}"}.get(
            name, f"scipy {name[6:]} rtol={row.get('rtol', 0):g} atol={row.get('atol', 0):g}")
        note = ""
        if name.startswith("numpy"):
            note = f"{row['ratio_vs_cpp']:.0f}x its C++ twin; parity {row['parity_vs_cpp']:.1g}"
        elif name.startswith("scipy"):
            note = (f"nfev {row['nfev']}" + ("" if row["matched"] else "; target NOT reached"))
        print(f"{label:<34} {row['wall_time']:10.4g}s {row['error']:10.3g} {row['wall_time'] / cpp:12.4g}  {note}")
    print(f"\nsolve_ivp attempts (target: error <= {s['target_error']:.3g}, the C++ trapezoidal run's)")
    for name, row in runs.items():
        for t in row.get("tried", ()):
            result = (f"failed: {t['failed']}" if "failed" in t else
                      f"{t['wall_time']:9.2f} s  error {t['error']:.3g}  nfev {t['nfev']}")
            print(f"  {name[6:]:<6} rtol {t['rtol']:<7g} atol {t['atol']:<7g} {result}")


# ---------------------------------------------------------------------------------------------
# work-precision: time to solution at matched accuracy

#: The fixed-step ladders and the adaptive tolerances of the work-precision diagram.
WP_TRAPEZOIDAL = (2e-3, 1e-3, 5e-4, 2.5e-4, 1.25e-4)
WP_EXPLICIT = (4e-4, 2e-4, 1e-4)
WP_ADAPTIVE = {"step": (1e-3, 3e-4, 1e-4, 3e-5, 1e-5, 3e-6, 1e-6),   # rtol; atol = rtol
               "quintic": (1e-4, 1e-5, 1e-6, 1e-7, 1e-8)}
WP_SCIPY = (1e-2, 3e-3, 1e-3)                               # rtol; atol = rtol / 100
WP_CASES = {"step": {}, "quintic": {"target.profile": "quintic"}}


def _at_error(points: List[Dict[str, Any]], target: float) -> Optional[float]:
    """Wall time at error `target` on a method's curve, by log-log interpolation between the two
    runs that bracket it (None if the curve does not reach it)."""
    pts = sorted((p["error"], p["wall_time"]) for p in points if "error" in p and p["error"] > 0)
    for (e0, w0), (e1, w1) in zip(pts, pts[1:]):
        if e0 <= target <= e1:
            s = 0.0 if e1 == e0 else math.log(target / e0) / math.log(e1 / e0)
            return math.exp(math.log(w0) + s * (math.log(w1) - math.log(w0)))
    if pts and pts[0][0] <= target:   # every run is more accurate: the cheapest one's time bounds it
        return min(w for e, w in pts if e <= target)
    return None


def precision(duration: float, repeat: int, methods: List[str], log) -> Dict[str, Any]:
    out: Dict[str, Any] = {"duration": duration, "record_every": RECORD_EVERY, "cases": {}}
    for case, changes in WP_CASES.items():
        base = nominal(duration, **changes)
        log(f"work-precision, {case}: reference (C++ trapezoidal at dt/{REFERENCE_FACTOR})")
        ref = flexarm.Simulator(base.replace(**{"time.dt": DT_TRAPEZOIDAL / REFERENCE_FACTOR})).run()
        half = flexarm.Simulator(base.replace(**{"time.dt": DT_TRAPEZOIDAL / (REFERENCE_FACTOR // 2)})).run()
        curves: Dict[str, List[Dict[str, Any]]] = {"trapezoidal": [], "explicit": [], "adaptive": []}

        def timed(cfg: flexarm.Config) -> Dict[str, Any]:
            walls, res, sim = [], None, None
            for _ in range(repeat):
                sim = flexarm.Simulator(cfg)
                t0 = time.perf_counter()
                res = sim.run()
                walls.append(time.perf_counter() - t0)
            assert res is not None and sim is not None
            st = sim.newton_stats()
            return {"wall_time": min(walls), "error": error(res.theta, res.tip, ref),
                    "accepted_steps": st["accepted_steps"], "rejected_steps": st["rejected_steps"],
                    "rhs_per_step": None}

        for dt in WP_TRAPEZOIDAL:
            row = timed(base.replace(**{"time.dt": dt}))
            curves["trapezoidal"].append(dict(row, dt=dt))
            log(f"  trapezoidal dt {dt:<8g} {row['wall_time']:8.4f} s  error {row['error']:.3g}")
        for dt in WP_EXPLICIT:
            row = timed(base.replace(**{"time.integrator": "explicit", "time.dt": dt}))
            curves["explicit"].append(dict(row, dt=dt))
            log(f"  explicit    dt {dt:<8g} {row['wall_time']:8.4f} s  error {row['error']:.3g}")
        for tol in WP_ADAPTIVE[case]:
            cfg = base.replace(**{"time.integrator": "adaptive", "time.rtol": tol, "time.atol": tol})
            row = timed(cfg)
            sim = flexarm.Simulator(cfg)
            sim.run()
            h = sim.step_history()[:, 1]
            late = sim.step_history()[:, 0] > 0.5 * duration
            row.update(rtol=tol, atol=tol, median_step=float(np.median(h)),
                       median_step_second_half=float(np.median(h[late])) if late.any() else None)
            curves["adaptive"].append(row)
            log(f"  adaptive  rtol {tol:<8g} {row['wall_time']:8.4f} s  error {row['error']:.3g}  "
                f"steps {row['accepted_steps']} (+{row['rejected_steps']} rejected), median step "
                f"{row['median_step']:.3g} s")
        # the twin's right-hand side has the set-point reference only (reference.Simulator refuses others)
        for method in (methods if not changes else []):
            pts = []
            for tol in WP_SCIPY:
                try:
                    wall, theta, tip, nfev, njev = solve_ivp_run(base, method, tol, tol / 100, ref.t)
                except RuntimeError as failure:
                    pts.append({"rtol": tol, "atol": tol / 100, "failed": str(failure)})
                    log(f"  scipy {method} rtol {tol:g} failed: {failure}")
                    continue
                pts.append({"rtol": tol, "atol": tol / 100, "wall_time": wall,
                            "error": error(theta, tip, ref), "nfev": nfev})
                log(f"  scipy {method:<6} rtol {tol:<8g} {wall:8.2f} s  error {pts[-1]['error']:.3g}  nfev {nfev}")
            curves[f"scipy_{method}"] = pts
        default = next(p for p in curves["trapezoidal"] if p["dt"] == DT_TRAPEZOIDAL)
        target = default["error"]
        matched = {name: _at_error(pts, target) for name, pts in curves.items()}
        out["cases"][case] = {
            "reference_error": error(half.theta, half.tip, ref) / 3.0,
            "target_error": target, "target_wall_time": default["wall_time"],
            "curves": curves, "wall_time_at_target": matched,
        }
    return out


def print_precision(p: Dict[str, Any]) -> None:
    for case, c in p["cases"].items():
        print(f"\nWork-precision, {case} reference, {p['duration']:g} s (error = max |Δθ| rad, |Δ tip| m; "
              f"reference's own error {c['reference_error']:.2g})")
        print(f"{'method':<13} {'setting':>14} {'wall s':>9} {'error':>10} {'steps':>8} {'rejected':>8}")
        for name, pts in c["curves"].items():
            for q in pts:
                setting = f"dt={q['dt']:g}" if "dt" in q else f"rtol={q.get('rtol', 0):g}"
                if "failed" in q:
                    print(f"{name:<13} {setting:>14}  failed: {q['failed']}")
                    continue
                print(f"{name:<13} {setting:>14} {q['wall_time']:9.4f} {q['error']:10.3g} "
                      f"{q.get('accepted_steps', q.get('nfev', '')):>8} {q.get('rejected_steps', ''):>8}")
        t = c["target_wall_time"]
        print(f"at the error of trapezoidal dt = {DT_TRAPEZOIDAL:g} ({c['target_error']:.3g}, {t:.4f} s):")
        for name, w in c["wall_time_at_target"].items():
            print(f"  {name:<13} " + ("does not reach it" if w is None else
                                      f"{w:9.4f} s  ({t / w:.2f}x the trapezoidal run's speed)"))


def plot_precision(p: Dict[str, Any], path: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    styles = {"trapezoidal": ("C0", "o", "trapezoidal (dt 2e-3 … 1.25e-4 s)"),
              "explicit": ("C1", "s", "explicit (dt 4e-4 … 1e-4 s)"),
              "adaptive": ("C3", "D", "adaptive TR-BDF2 (rtol = atol)"),
              "scipy_Radau": ("C2", "^", "scipy Radau on the twin (rtol 1e-2 … 1e-3)"),
              "scipy_BDF": ("C4", "v", "scipy BDF on the twin (rtol 1e-2 … 1e-3)")}
    cases = p["cases"]
    fig, axes = plt.subplots(1, len(cases), figsize=(6.2 * len(cases), 5.4), sharey=True)
    axes = np.atleast_1d(axes)
    titles = {"step": "the paper's set-point step at t = 0\n(excites the undamped high beam modes)",
              "quintic": "a quintic reference (no torque step; scipy: the twin\nhas the set-point only)"}
    for ax, (case, c) in zip(axes, cases.items()):
        for name, pts in c["curves"].items():
            ok = [q for q in pts if "error" in q]
            if not ok:
                continue
            colour, marker, label = styles.get(name, ("k", "x", name))
            ax.loglog([q["error"] for q in ok], [q["wall_time"] for q in ok], marker=marker, color=colour,
                      label=label, lw=1.4, ms=5)
        ax.axvline(c["target_error"], color="0.5", ls=":", lw=1)
        ax.plot([c["target_error"]], [c["target_wall_time"]], "o", mfc="none", mec="k", ms=11,
                label=f"today's default: trapezoidal dt = {DT_TRAPEZOIDAL:g} s")
        ax.set_title(titles.get(case, case), fontsize=10)
        ax.set_xlabel("max error over the run in θ (rad) and tip deflection (m)")
        ax.grid(True, which="both", alpha=0.25)
    axes[0].set_ylabel(f"wall time of a {p['duration']:g} s run (s)")
    handles: Dict[str, Any] = {}
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            handles.setdefault(lab, h)
    fig.legend(list(handles.values()), list(handles.keys()), loc="lower center", ncol=3, fontsize=8,
               frameon=False)
    axes[0].text(0.02, 0.03, "the highest beam modes: ζ ≈ 2e-8 (flexarm check),\nso any error control "
                 "must follow them for 15 s", transform=axes[0].transAxes, fontsize=8, color="0.3")
    fig.suptitle("Work-precision: wall time against accuracy, nominal case (bench/compare.py --only precision)",
                 fontsize=11)
    fig.tight_layout(rect=(0, 0.1, 1, 1))
    fig.savefig(path, dpi=120)
    plt.close(fig)


# ---------------------------------------------------------------------------------------------
# the twin's kernels


def kernels(repeat: int, log) -> Dict[str, Any]:
    cfg = nominal(0.05)
    sim = reference.Simulator(cfg)
    sim.run()  # factorises I - dt/2 J
    model, y, dt = sim.model, sim.state.copy(), cfg.time.dt
    integ = reference.TrapezoidalIntegrator(model, dt, cfg.time.newton_tol)
    yy = y.copy()
    integ.step(yy, sim.time, 0)
    A_inv = integ._A_inv  # the twin's factorisation (its inverse)
    F_n, F = reference.rhs(model, y), reference.rhs(model, yy)
    tol = cfg.time.newton_tol

    def iteration_rest() -> float:  # one Newton iteration of the twin without its F and its solve
        G = yy - y - 0.5 * dt * (F_n + F)
        delta = -G
        yk = yy + delta
        norm = float(np.abs(delta).max())
        return norm / (tol * (1.0 + float(np.abs(yk).max())))

    def per_call(f) -> float:
        calls = 1
        while True:
            t0 = time.perf_counter()
            for _ in range(calls):
                f()
            if time.perf_counter() - t0 > 0.05:
                break
            calls *= 2
        samples = []
        for _ in range(repeat):
            t0 = time.perf_counter()
            for _ in range(calls):
                f()
            samples.append((time.perf_counter() - t0) / calls * 1e9)
        return float(np.median(samples))

    out = {"state": int(y.size),
           "rhs_ns": per_call(lambda: reference.rhs(model, y)),
           "solve_ns": per_call(lambda: A_inv @ F),
           "iteration_rest_ns": per_call(iteration_rest)}
    log(f"NumPy twin, {out['state']} states: rhs {out['rhs_ns'] / 1e3:.1f} us, solve {out['solve_ns'] / 1e3:.2f} us, "
        f"rest of a Newton iteration {out['iteration_rest_ns'] / 1e3:.1f} us")
    return out


# ---------------------------------------------------------------------------------------------
# batch throughput


def batch(runs: int, duration: float, log) -> Dict[str, Any]:
    cfgs = [paper_config().replace(**{"time.duration": duration, "plant.mt": 1.5 + i / runs})
            for i in range(runs)]
    flexarm.run_batch(cfgs[:2], workers=2)  # warm-up
    out: Dict[str, Any] = {"runs": runs, "duration": duration, "load_before": load()}
    for workers in (1, 2):
        best = (math.inf, 0.0)
        for _ in range(3):
            r0, t0 = resource.getrusage(resource.RUSAGE_SELF), time.perf_counter()
            flexarm.run_batch(cfgs, workers=workers, record="summary")
            wall, r1 = time.perf_counter() - t0, resource.getrusage(resource.RUSAGE_SELF)
            cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
            best = min(best, (wall, cpu))
        out[f"wall_time_{workers}"], out[f"cpu_time_{workers}"] = best
        log(f"run_batch {runs} x {duration:g} s, {workers} worker(s): {best[0]:.3f} s "
            f"(CPU {best[1]:.3f} s)")
    out["speedup"] = out["wall_time_1"] / out["wall_time_2"]
    out["load_after"] = load()
    return out


# ---------------------------------------------------------------------------------------------
# memory


def memory_child(runs: int, duration: float) -> Dict[str, Any]:
    cfg = paper_config().replace(**{"time.duration": duration, "time.record_every": 0.05})
    flexarm.Simulator(cfg).run()
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    t0 = time.perf_counter()
    table = flexarm.sweep(cfg, samples={"plant.mt": ("uniform", 1.5, 2.5), "plant.m2": ("uniform", 0.6, 0.7)},
                          n=runs, seed=1)
    wall = time.perf_counter() - t0
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    full = flexarm.Simulator(paper_config()).run()
    nbytes = sum(a.nbytes for a in full.arrays().values())
    return {"runs": runs, "duration": duration, "wall_time": wall, "rss_after_warmup_mb": rss0,
            "peak_rss_mb": peak, "unstable": int(table["unstable"].sum()), "columns": len(table.columns),
            "results_15s_mb": nbytes / 2 ** 20, "workers": table.meta["workers"]}


def memory(runs: int, duration: float, log) -> Dict[str, Any]:
    log(f"memory: a {runs}-run summary-only sweep of {duration:g} s runs in a fresh process ...")
    proc = subprocess.run([sys.executable, os.path.abspath(__file__), "--memory-child", str(runs), str(duration)],
                          capture_output=True, text=True, check=True)
    return json.loads(proc.stdout.strip().splitlines()[-1])


# ---------------------------------------------------------------------------------------------


def main(argv: Optional[List[str]] = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    p.add_argument("--duration", type=float, default=None, help="simulated seconds of the solver comparison "
                   "(default 15; 1.5 with --quick)")
    p.add_argument("--quick", action="store_true", help="short runs everywhere: a smoke run")
    p.add_argument("--json", action="store_true", help="print the results as JSON on stdout")
    p.add_argument("--only", nargs="+", choices=("solvers", "precision", "kernels", "batch", "memory"),
                   default=None)
    p.add_argument("--plot", metavar="FILE.png", default="docs/work_precision_15s.png",
                   help="where the precision section draws its diagram (default %(default)s)")
    p.add_argument("--methods", default="Radau,BDF", help="solve_ivp methods (default %(default)s)")
    p.add_argument("--repeat", type=int, default=5, help="repeats of each C++ timing (best of)")
    p.add_argument("--memory-runs", type=int, default=None, help="runs of the memory sweep (default 10000)")
    p.add_argument("--memory-duration", type=float, default=0.2,
                   help="simulated seconds of each run of the memory sweep (default %(default)s)")
    p.add_argument("--report", metavar="FILE.json", default=None,
                   help="print the text report of an earlier --json output instead of running")
    p.add_argument("--replot", action="store_true",
                   help="with --report: draw the work-precision diagram of the earlier output to --plot")
    p.add_argument("--memory-child", nargs=2, help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.memory_child:
        print(json.dumps(memory_child(int(args.memory_child[0]), float(args.memory_child[1]))))
        return 0
    if args.report:
        with open(args.report, encoding="utf-8") as fh:
            earlier = json.load(fh)
        print_report(earlier)
        if "precision" in earlier and args.replot:
            plot_precision(earlier["precision"], args.plot)
        return 0
    duration = args.duration if args.duration is not None else (1.5 if args.quick else 15.0)
    sections = args.only or ["solvers", "precision", "kernels", "batch", "memory"]
    def log(line: str) -> None:
        print(line, file=sys.stderr, flush=True)

    report: Dict[str, Any] = {"machine": machine(), "load_before": load(),
                              "command": " ".join([os.path.basename(sys.executable)] + sys.argv)}
    if "solvers" in sections:
        report["solvers"] = solvers(duration, args.repeat, [m for m in args.methods.split(",") if m], log)
    if "precision" in sections:
        report["precision"] = precision(duration, args.repeat, [m for m in args.methods.split(",") if m], log)
        plot_precision(report["precision"], args.plot)
        log(f"work-precision diagram: {args.plot}")
    if "kernels" in sections:
        report["kernels"] = kernels(args.repeat, log)
    if "batch" in sections:
        report["batch"] = batch(8 if args.quick else 16, 1.5 if args.quick else 3.0, log)
    if "memory" in sections:
        report["memory"] = memory(args.memory_runs or (500 if args.quick else 10000), args.memory_duration, log)
    report["load_after"] = load()
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        print_report(report)
    return 0


def print_report(report: Dict[str, Any]) -> None:
    m = report["machine"]
    print(f"machine: {m['cpus']} CPUs, {m['cpu']}; Python {m['python']}, NumPy {m['numpy']}, SciPy {m['scipy']}")
    print(f"load average before {report['load_before']}, after {report['load_after']}")
    if "solvers" in report:
        print_solvers(report["solvers"])
    if "precision" in report:
        print_precision(report["precision"])
    if "kernels" in report:
        k = report["kernels"]
        print(f"\nNumPy twin per call ({k['state']} states): right-hand side {k['rhs_ns'] / 1e3:.1f} us, "
              f"Newton solve {k['solve_ns'] / 1e3:.2f} us, rest of a Newton iteration "
              f"{k['iteration_rest_ns'] / 1e3:.1f} us (the C++ core's: flexarm_bench --kernels)")
    if "batch" in report:
        b = report["batch"]
        print(f"\nrun_batch, {b['runs']} nominal runs of {b['duration']:g} s: 1 worker {b['wall_time_1']:.3f} s, "
              f"2 workers {b['wall_time_2']:.3f} s, speed-up {b['speedup']:.2f}x; process CPU time / wall time "
              f"with 2 workers {b['cpu_time_2'] / b['wall_time_2']:.2f} (load {b['load_before']})")
    if "memory" in report:
        r = report["memory"]
        print(f"\nsweep of {r['runs']} runs ({r['duration']:g} s each, summaries only, {r['workers']} workers): "
              f"{r['wall_time']:.1f} s; peak RSS {r['peak_rss_mb']:.0f} MB (after one warm-up run "
              f"{r['rss_after_warmup_mb']:.0f} MB); one 15 s Results holds {r['results_15s_mb']:.2f} MB")


if __name__ == "__main__":
    sys.exit(main())
