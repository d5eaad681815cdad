"""Summary metrics of a run, computed from its :class:`~flexarm.results.Results` alone.

Every number here is a pure function of the saved arrays, so a summary can be recomputed from a
results file: ``summarize(Results.load(path))``.
"""
from __future__ import annotations

from typing import Any, Dict

import numpy as np

from .results import Results

__all__ = ["settling_time", "stays_within_after", "summarize", "format_summary"]


def stays_within_after(t: np.ndarray, ok: np.ndarray) -> float:
    """Earliest time after which ``ok`` holds for every later sample (NaN if it fails at the end)."""
    ok = np.asarray(ok, dtype=bool)
    if ok.size == 0 or not ok[-1]:
        return float("nan")
    bad = np.flatnonzero(~ok)
    return float(t[0] if bad.size == 0 else t[bad[-1] + 1])


def settling_time(t: np.ndarray, y: np.ndarray, target: float, band: float = 0.02) -> float:
    """Time after which |y - target| stays within ``band`` * |target| (the 2 % settling time)."""
    return stays_within_after(t, np.abs(np.asarray(y) - target) <= band * abs(target))


def summarize(res: Results, band: float = 0.02, skip: float = 0.01) -> Dict[str, Any]:
    """Headline numbers of a run.

    Returns a flat dict: 2 % settling times of θ1, θ2; final joint errors; peak tip deflections with
    their times; residual tip deflections at the end; peak |τ| and |f| (whole run, and after the first
    ``skip`` seconds, past the t = 0 step); the time after which |a - â| stays below ``band`` * a;
    Lyapunov V at start and end; the run diagnostics.
    """
    cfg = res.config
    t = res.t
    out: Dict[str, Any] = {}
    targets = (cfg.target.theta1d, cfg.target.theta2d)
    for i, name in enumerate(("theta1", "theta2")):
        out[f"settling_time_{name}"] = settling_time(t, res.theta[:, i], targets[i], band)
        out[f"final_error_{name}"] = float(res.theta[-1, i] - targets[i])
    late = t >= t[0] + skip
    for i, link in enumerate(("1", "2")):
        k = int(np.argmax(np.abs(res.tip[:, i])))
        out[f"peak_tip_deflection_{link}"] = float(abs(res.tip[k, i]))
        out[f"peak_tip_deflection_time_{link}"] = float(t[k])
        out[f"final_tip_deflection_{link}"] = float(res.tip[-1, i])
    for name, arr, labels in (("tau", res.tau, ("1", "2")), ("f", res.f, ("1", "2"))):
        for i, lab in enumerate(labels):
            out[f"peak_{name}{lab}"] = float(np.max(np.abs(arr[:, i])))
            out[f"peak_{name}{lab}_after_{skip:g}s"] = float(np.max(np.abs(arr[late, i]))) if late.any() else float("nan")
    out["a_hat_tracking_time"] = stays_within_after(t, np.abs(res.a - res.a_hat) <= band * np.abs(res.a))
    out["final_a"] = float(res.a[-1])
    out["final_a_hat"] = float(res.a_hat[-1])
    out["V_initial"] = float(res.V[0])
    out["V_final"] = float(res.V[-1])
    out["V_max_increase"] = float(np.max(np.diff(res.V))) if len(res) > 1 else 0.0
    for key in ("backend", "integrator", "dt", "steps", "wall_time", "stability_limit", "newton_iterations",
                "jacobian_updates", "max_newton_iterations"):
        if key in res.diagnostics:
            out[key] = res.diagnostics[key]
    return out


def _f(x: Any, unit: str = "", digits: int = 4) -> str:
    if x is None:
        return "n/a"
    if isinstance(x, float) and np.isnan(x):
        return "never (within the run)"
    return f"{x:.{digits}g}{(' ' + unit) if unit else ''}"


def format_summary(s: Dict[str, Any]) -> str:
    """Human-readable multi-line text of :func:`summarize`'s dict."""
    lines = [
        f"2 % settling time      θ1: {_f(s['settling_time_theta1'], 's')}    θ2: {_f(s['settling_time_theta2'], 's')}",
        f"final joint error      e1: {_f(s['final_error_theta1'], 'rad', 3)}    e2: {_f(s['final_error_theta2'], 'rad', 3)}",
        f"peak tip deflection    u1(L1): {_f(s['peak_tip_deflection_1'], 'm')} at {_f(s['peak_tip_deflection_time_1'], 's')}"
        f"    u2(L2): {_f(s['peak_tip_deflection_2'], 'm')} at {_f(s['peak_tip_deflection_time_2'], 's')}",
        f"residual tip deflect.  u1(L1): {_f(s['final_tip_deflection_1'], 'm', 3)}    u2(L2): {_f(s['final_tip_deflection_2'], 'm', 3)}",
        f"peak torques           τ1: {_f(s['peak_tau1'], 'N m')}    τ2: {_f(s['peak_tau2'], 'N m')}"
        f"    (after 10 ms: {_f(s['peak_tau1_after_0.01s'], 'N m')}, {_f(s['peak_tau2_after_0.01s'], 'N m')})",
        f"peak tip forces        f1: {_f(s['peak_f1'], 'N')}    f2: {_f(s['peak_f2'], 'N')}"
        f"    (after 10 ms: {_f(s['peak_f1_after_0.01s'], 'N')}, {_f(s['peak_f2_after_0.01s'], 'N')})",
        f"â tracks a (2 %) from  {_f(s['a_hat_tracking_time'], 's')}    final a = {_f(s['final_a'], 'kg')}, â = {_f(s['final_a_hat'], 'kg')}",
        f"Lyapunov V             {_f(s['V_initial'], 'J')} → {_f(s['V_final'], 'J')} (largest increase between records {_f(s['V_max_increase'], 'J', 2)})",
    ]
    if "wall_time" in s:
        lines.append(f"run                    {s.get('backend')} / {s.get('integrator')}, dt = {s.get('dt')} s, "
                     f"{s.get('steps')} steps in {_f(s['wall_time'], 's', 3)}")
    return "\n".join(lines)
