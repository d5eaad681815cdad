"""The accuracy guard: how well a fixed step ``time.dt`` resolves the closed loop's lowest modes.

A fixed-step scheme turns an undamped mode of frequency ω into one of frequency ω (1 + ε) with the
relative frequency error ε = (ω dt)²/12 for the trapezoidal rule and (ω dt)²/24 for the explicit
(leapfrog) scheme.  The lowest four oscillatory modes of the closed loop, linearised where
:func:`flexarm.analysis.modes` linearises it (at rest at the targets, the law's state at its initial
value), carry the motion a user looks at.  ``flexarm check`` tabulates ε; ``flexarm run`` warns where it
exceeds :data:`ACCURACY_WARNING` (1 %) on one of them; :class:`flexarm.Simulator` raises an
:class:`~flexarm.errors.AccuracyWarning` (once per configuration and process) where the step leaves one
of them clearly unresolved, ε above :data:`CONSTRUCTION_WARNING` (10 %): a study that steps over stiff
modes on purpose (a near-rigid link, say) filters it with ``warnings.filterwarnings("ignore",
category=flexarm.AccuracyWarning)``.
The error-controlled schemes (``adaptive``, ``radau``) set their error by ``time.rtol``, not by dt.
"""
from __future__ import annotations

import math
import warnings
from typing import Any, Dict, List, Optional, Sequence, Union

import numpy as np

from .config import Config
from .config_sections import ERROR_CONTROLLED
from .errors import AccuracyWarning

#: Frequency error of a resolved mode above which `flexarm run` warns (1 %).
ACCURACY_WARNING = 0.01
#: Frequency error above which Simulator(...) warns: the mode is clearly unresolved (10 %).
CONSTRUCTION_WARNING = 0.1
#: The modes the guard looks at: the lowest oscillatory ones.
MODES = 4
#: Largest state for which Simulator(...) looks at the modes when it is built (an eigenvalue problem of
#: the closed loop's exact Jacobian: 1 ms at 58 states, about 15 ms at 200).
CONSTRUCTION_MAX_STATE = 200
#: Largest state for which `flexarm run` looks at them before the run.
RUN_MAX_STATE = 400

_FACTOR = {"trapezoidal": 12.0, "explicit": 24.0}
_checked: Dict[Config, str] = {}  # the warning of each configuration already looked at ('' for none)
_CACHE = 256


Frequencies = Union[Sequence[float], np.ndarray]


def frequency_errors(integrator: str, dt: float, omega: Frequencies) -> List[Dict[str, Any]]:
    """Steps per period 2π/(ω dt) and the relative frequency error of the lowest MODES frequencies
    ``omega`` (rad/s, lowest first) under the fixed-step ``integrator``; [] for an error-controlled one."""
    if integrator in ERROR_CONTROLLED:
        return []
    factor = _FACTOR[integrator]
    out = []
    for i, w in enumerate(list(omega)[:MODES]):
        wdt = float(w) * dt
        out.append({"mode": i + 1, "omega": float(w), "steps_per_period": 2 * math.pi / wdt if wdt > 0 else math.inf,
                    "frequency_error": wdt * wdt / factor})
    return out


def warning_text(integrator: str, dt: float, omega: Frequencies, threshold: float = ACCURACY_WARNING) -> str:
    """The warning when dt resolves one of the lowest modes with a frequency error above ``threshold``,
    naming the mode, its error and the dt that keeps it below ACCURACY_WARNING; or ''."""
    errors = frequency_errors(integrator, dt, omega)
    if not errors:
        return ""
    worst = max(errors, key=lambda a: a["frequency_error"])
    if worst["frequency_error"] <= threshold:
        return ""
    dt_ok = (ACCURACY_WARNING * _FACTOR[integrator]) ** 0.5 / worst["omega"]
    return (f"time.dt = {dt:g} s resolves mode {worst['mode']} ({worst['omega']:.4g} rad/s) poorly: its frequency "
            f"error is about {100 * worst['frequency_error']:.3g} %; time.dt <= {dt_ok:.2g} s keeps it below "
            f"{100 * ACCURACY_WARNING:g} %")


def oscillatory_frequencies(eigenvalues: np.ndarray) -> np.ndarray:
    """|Im λ| of the eigenvalues with Im λ > 0 (one per conjugate pair), lowest first: the modes'
    frequencies as :func:`flexarm.analysis.modes` counts them."""
    lam = np.asarray(eigenvalues)
    osc = lam.imag > 1e-9 * max(1.0, float(np.max(np.abs(lam)))) if lam.size else np.zeros(0, bool)
    return np.sort(np.abs(lam[osc].imag))


def linearisation_point(sim: Any, config: Config, state: Optional[np.ndarray] = None,
                        t: Optional[float] = None) -> tuple:
    """(y, t) where the modes are taken: ``state`` (default: at rest at the target angles, the law's
    state at its initial value) and ``t`` (default: when the reference has arrived)."""
    from .plants import get_plant

    y = np.array(sim.state, dtype=float) if state is None else np.array(state, dtype=float)
    if state is None:
        y[sim.layout["theta"]] = get_plant(config.kind).targets(config)
    if t is None:
        t = config.target.ramp_time if config.target.profile == "quintic" else 0.0
    return y, t


def check_at_construction(sim: Any, stacklevel: int) -> None:
    """Warn (AccuracyWarning) when sim's fixed step leaves one of its lowest modes clearly unresolved
    (CONSTRUCTION_WARNING): once per configuration and process, on at most CONSTRUCTION_MAX_STATE states."""
    config = sim.config
    if config.time.integrator in ERROR_CONTROLLED or sim.n_state > CONSTRUCTION_MAX_STATE:
        return
    text = _checked.get(config)
    if text is None:
        y, t = linearisation_point(sim, config)
        with np.errstate(all="ignore"):
            J = np.asarray(sim.jacobian(y, t))
            lam = np.linalg.eigvals(J) if np.all(np.isfinite(J)) else np.zeros(0)
        text = warning_text(config.time.integrator, config.time.dt, oscillatory_frequencies(lam), CONSTRUCTION_WARNING)
        if len(_checked) >= _CACHE:
            _checked.clear()
        _checked[config] = text
    if text:
        warnings.warn(AccuracyWarning(text), stacklevel=stacklevel + 1)
