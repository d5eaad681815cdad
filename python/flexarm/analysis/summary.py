"""Summary metrics of a run, computed from its :class:`~flexarm.results.Results` alone.

Every number here is a pure function of the saved arrays and diagnostics, so a summary can be
recomputed from a results file: ``summarize(Results.load(path))``.  :func:`jsonable` turns a summary
into plain JSON (NaN, "never happened within the run", becomes ``null``).
"""
from __future__ import annotations

import math
from typing import Any, Callable, Dict, List, Mapping, Optional

import numpy as np

from ..config_sections import ERROR_CONTROLLED
from ..plants import DEFAULT_PLANT, PLANTS, get_plant
from ..results import AnyResults

__all__ = ["settling_time", "stays_within_after", "first_within", "summarize", "format_summary",
           "jsonable", "DIAGNOSTIC_KEYS", "TEXT_KEYS", "unit"]

#: Run diagnostics copied into the summary when present.
DIAGNOSTIC_KEYS = ("backend", "integrator", "dt", "steps", "wall_time", "stability_limit",
                   "newton_iterations", "jacobian_updates", "max_newton_iterations",
                   "accepted_steps", "rejected_steps")
#: Keys of a summary whose values are text (every other key is a number, NaN when it never happened).
TEXT_KEYS = ("backend", "integrator")
#: Keys of a summary whose values are counts (unit "1").
COUNT_KEYS = ("steps", "newton_iterations", "jacobian_updates", "max_newton_iterations", "accepted_steps",
              "rejected_steps")


def unit(key: str) -> str:
    """The unit of a summary key (``"s"``, ``"rad"``, ``"m"``, ``"N m"``, ``"N"``, ``"kg"``, ``"J"``;
    ``"1"`` for counts, ``""`` for text)."""
    if key in TEXT_KEYS:
        return ""
    if key in COUNT_KEYS:
        return "1"
    if "time" in key or key in ("dt", "stability_limit"):
        return "s"
    if key.startswith("final_error_theta"):
        return "rad"
    if "tip_deflection" in key:
        return "m"
    if key.startswith("peak_tau"):
        return "N m"
    if key.startswith("peak_f"):
        return "N"
    if key in ("final_a", "final_a_hat", "final_payload", "final_m_hat"):
        return "kg"
    if key.startswith("V_") or key.startswith("E_"):
        return "J"
    raise KeyError(f"no unit known for summary key {key!r}")


def stays_within_after(t: np.ndarray, ok: np.ndarray) -> float:
    """Earliest time after which ``ok`` holds for every later sample (NaN if it fails at the end)."""
    ok = np.asarray(ok, dtype=bool)
    if ok.size == 0 or not ok[-1]:
        return float("nan")
    bad = np.flatnonzero(~ok)
    return float(t[0] if bad.size == 0 else t[bad[-1] + 1])


def first_within(t: np.ndarray, ok: np.ndarray) -> float:
    """Earliest time at which ``ok`` holds (NaN if never)."""
    ok = np.asarray(ok, dtype=bool)
    hits = np.flatnonzero(ok)
    return float(t[hits[0]]) if hits.size else float("nan")


def settling_time(t: np.ndarray, y: np.ndarray, target: float, band: float = 0.02) -> float:
    """Time after which |y - target| stays within ``band`` * |target| (the 2 % settling time)."""
    return stays_within_after(t, np.abs(np.asarray(y) - target) <= band * abs(target))


def summarize(res: AnyResults, band: float = 0.02, skip: float = 0.01, tail: float = 1.0) -> Dict[str, Any]:
    """Headline numbers of a run, as a flat dict.

    * ``settling_time_theta1/2`` -- 2 % (``band``) settling time of θ1, θ2 (s);
      ``final_error_theta1/2`` -- e_i = θ_i - θ_id at the last record (rad);
    * ``peak_tip_deflection_1/2`` and ``peak_tip_deflection_time_1/2`` -- max |u_i(L_i)| (m) and when (s);
    * ``final_tip_deflection_1/2`` -- u_i(L_i) at the last record (m);
      ``residual_tip_deflection_1/2`` -- max |u_i(L_i)| over the last ``tail`` seconds (m);
    * ``peak_tau1/2``, ``peak_f1/2`` -- max |τ_i| (N m), |f_i| (N) over the run, and the same after the
      first ``skip`` seconds (keys ``peak_tau1_after_0.01s`` ...), past the t = 0 step;
    * ``a_hat_tracking_time`` -- time after which |a - â| stays below ``band`` * a (s, NaN if never),
      ``a_hat_first_within_time`` -- first time it is below, ``final_a``, ``final_a_hat`` (kg; NaN, and
      the tracking times too, for a law that estimates nothing: â zero throughout, as pd, none, linear);
    * ``V_initial``, ``V_final``, ``V_max_increase`` -- Lyapunov function (J);
    * the run diagnostics of :data:`DIAGNOSTIC_KEYS` present in ``res.diagnostics``
      (``stability_limit`` is the explicit scheme's limit, s).

    A run whose ``time.record`` left fields out has the metrics of the fields it kept (``theta``: the
    angles' metrics, ``tip``, ``tau``, ``f``, ``a`` and ``a_hat``, ``V``); the others are not in the dict.
    """
    cfg = res.config
    if cfg is None:
        raise ValueError("these results carry no configuration (config_toml); cannot summarize them")
    t = res.t
    if t.shape[0] == 0:
        raise ValueError("these results hold no records (a run of 0 steps after t = 0 records nothing): "
                         "nothing to summarize")
    out = get_plant(cfg.kind).analysis.summarize(res, band, skip, tail)
    for key in DIAGNOSTIC_KEYS:
        if key in res.diagnostics:
            out[key] = res.diagnostics[key]
    return out


def _lyapunov(res: Any, kept: Any, out: Dict[str, Any]) -> None:
    """The Lyapunov function's ``V_initial``, ``V_final`` and ``V_max_increase`` into out, when V was recorded."""
    if "V" in kept:
        out["V_initial"] = float(res.V[0])
        out["V_final"] = float(res.V[-1])
        out["V_max_increase"] = float(np.max(np.diff(res.V))) if len(res) > 1 else 0.0


def jsonable(value: Any) -> Any:
    """``value`` with NaN and infinities replaced by ``None``, numpy scalars and arrays by Python numbers
    and lists, mappings and sequences by dicts and lists (anything else unchanged)."""
    if isinstance(value, Mapping):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, (np.floating, np.integer, np.bool_)):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _wall(x: Any) -> str:
    """A wall time; a partial run's (a failure or an interruption) was not measured: NaN."""
    return "an unmeasured time (the run stopped early)" if isinstance(x, float) and np.isnan(x) else _f(x, "s", 3)


def _f(x: Any, unit: str = "", digits: int = 4) -> str:
    if x is None:
        return "n/a"
    if isinstance(x, float) and np.isnan(x):
        return "never (within the run)"
    return f"{x:.{digits}g}{(' ' + unit) if unit else ''}"


def format_summary(s: Dict[str, Any], kind: Optional[str] = None) -> str:
    """Human-readable multi-line text of :func:`summarize`'s dict (the lines of the metrics it holds: a
    run whose time.record left fields out has fewer).  ``kind``: the plant (``plant.kind``; without it,
    told from the keys, which a run that kept only V does not tell)."""
    if kind is None:
        kind = next((k for k in PLANTS if any(key in s for key in get_plant(k).analysis.SUMMARY_KEYS)), DEFAULT_PLANT)
    return get_plant(kind).analysis.format_summary(s)


def _present(s: Dict[str, Any], makers: List[Callable[[], str]]) -> List[str]:
    """The lines whose metrics ``s`` holds (a line that needs a missing one is left out)."""
    lines = []
    for make in makers:
        try:
            lines.append(make())
        except KeyError:
            continue
    return lines


def _no_estimate(s: Dict[str, Any], key: str) -> bool:
    """Whether the summary's law estimates nothing (its final estimate NaN: zero throughout the run)."""
    x = s.get(key)
    return isinstance(x, float) and math.isnan(x)


def _lyapunov_line(s: Dict[str, Any]) -> str:
    return (f"Lyapunov V             {_f(s['V_initial'], 'J')} → {_f(s['V_final'], 'J')} "
            + (f"(falls between every two records; the smallest fall is {_f(-s['V_max_increase'], 'J', 2)})"
               if s["V_max_increase"] < 0 else
               f"(largest increase between records {_f(s['V_max_increase'], 'J', 2)})"))


def _steps(s: Dict[str, Any]) -> str:
    """The steps of a run: its own and rejected ones over the intervals of dt for an error-controlled
    scheme, the intervals of dt for a fixed step."""
    if s.get("integrator") in ERROR_CONTROLLED and "accepted_steps" in s:
        return (f"{s.get('accepted_steps')} adaptive steps (+{s.get('rejected_steps')} rejected) over "
                f"{s.get('steps')} intervals of dt")
    return f"{s.get('steps', '?')} steps"
