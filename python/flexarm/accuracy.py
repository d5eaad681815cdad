"""The accuracy guard: how well a fixed step ``time.dt`` resolves the closed loop's lowest modes.

A fixed-step scheme turns an undamped mode of frequency ω into one of frequency ω_h: the trapezoidal
rule into (2/dt) atan(ω dt/2), lower, the explicit (symplectic Euler) scheme into (2/dt) asin(ω dt/2),
higher; the relative frequency error ε = ω_h/ω − 1 is about −(ω dt)²/12 and +(ω dt)²/24 for small
steps.  The lowest four oscillatory modes of the closed loop, linearised where
:func:`flexarm.analysis.modes` linearises it (at rest at the targets, the law's state at its initial
value; with a payload schedule, also at each change, with the payload from there on), carry the motion
a user looks at.  ``flexarm check`` tabulates ε; ``flexarm run`` warns where |ε| exceeds
:data:`ACCURACY_WARNING` (1 %) on one of them; a :class:`flexarm.Simulator` with a built-in law warns
with an :class:`~flexarm.errors.AccuracyWarning` at its first ``run`` or ``step`` where the step leaves
one of them clearly unresolved, |ε| above :data:`RUN_WARNING` (10 %), attributed to the caller's line
outside flexarm (the linearisation is done once per configuration and process; inputs held from
outside in ``"replace"`` mode are not the law's loop and are not judged).  A study that steps over
stiff modes on purpose (a near-rigid link, say) filters it with ``warnings.filterwarnings("ignore",
category=flexarm.AccuracyWarning)``.  The error-controlled schemes (``adaptive``, ``radau``) set their
error by ``time.rtol``, not by dt.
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
#: Frequency error above which a Simulator's first run warns: the mode is clearly unresolved (10 %).
RUN_WARNING = 0.1
#: The modes the guard looks at: the lowest oscillatory ones.
MODES = 4
#: Largest state for which a Simulator looks at the modes at its first run (an eigenvalue problem of the
#: closed loop's exact Jacobian per payload, by the core: about 1.3 ms at 58 states, 20 ms at 152).
SIMULATOR_MAX_STATE = 200
#: The most payloads of a schedule the guard linearises at.
MAX_PAYLOADS = 8
#: Largest state for which `flexarm run` looks at them before the run.
RUN_MAX_STATE = 400

_FACTOR = {"trapezoidal": 12.0, "explicit": 24.0}  # |ε| ≈ (ω dt)² / factor for small steps
_checked: Dict[Config, str] = {}  # the warning of each configuration already looked at ('' for none)
_CACHE = 256


Frequencies = Union[Sequence[float], np.ndarray]


def frequency_error(integrator: str, omega_dt: float) -> float:
    """ε = ω_h/ω − 1 of an undamped mode with ω dt = omega_dt under the fixed-step ``integrator``
    (negative: the scheme's mode is slower); the explicit scheme at ω dt >= 2 is unstable (inf)."""
    x = float(omega_dt)
    if x <= 0.0:
        return 0.0
    if integrator == "trapezoidal":
        return 2.0 * math.atan(0.5 * x) / x - 1.0
    return 2.0 * math.asin(0.5 * x) / x - 1.0 if x < 2.0 else math.inf


def frequency_errors(integrator: str, dt: float, omega: Frequencies) -> List[Dict[str, Any]]:
    """Steps per period 2π/(ω dt) and the relative frequency error ε (:func:`frequency_error`, signed) of
    the lowest MODES frequencies ``omega`` (rad/s, lowest first) under the fixed-step ``integrator``;
    [] for an error-controlled one."""
    if integrator in ERROR_CONTROLLED:
        return []
    out = []
    for i, w in enumerate(list(omega)[:MODES]):
        wdt = float(w) * dt
        out.append({"mode": i + 1, "omega": float(w), "steps_per_period": 2 * math.pi / wdt if wdt > 0 else math.inf,
                    "frequency_error": frequency_error(integrator, wdt)})
    return out


def _down(x: float) -> float:
    """x rounded down to two significant digits (a bound that stays a bound when printed)."""
    if not (x > 0 and math.isfinite(x)):
        return x
    scale = 10.0 ** (math.floor(math.log10(x)) - 1)
    return math.floor(x / scale * (1 + 1e-12)) * scale


def warning_text(integrator: str, dt: float, omega: Frequencies, threshold: float = ACCURACY_WARNING) -> str:
    """The warning when dt resolves one of the lowest modes with a frequency error above ``threshold``,
    naming the mode, its error and the dt that keeps it below ACCURACY_WARNING; or ''."""
    errors = frequency_errors(integrator, dt, omega)
    if not errors:
        return ""
    worst = max(errors, key=lambda a: abs(a["frequency_error"]))
    eps = worst["frequency_error"]
    if abs(eps) <= threshold:
        return ""
    # the small-step form is within 0.1 % of the exact error at 1 %: rounded down, a safe bound
    dt_ok = _down((ACCURACY_WARNING * _FACTOR[integrator]) ** 0.5 / worst["omega"])
    what = (f"{100 * abs(eps):.3g} % {'low' if eps < 0 else 'high'}" if math.isfinite(eps)
            else "unbounded (the explicit scheme is unstable on it)")
    return (f"time.dt = {dt:g} s resolves mode {worst['mode']} ({worst['omega']:.4g} rad/s) poorly: its frequency "
            f"is {what}; time.dt <= {dt_ok:.2g} s keeps the error below {100 * ACCURACY_WARNING:g} %")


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


def _outside_flexarm() -> int:
    """The stacklevel of warnings.warn, called from here, that names the first frame outside flexarm."""
    import os
    import sys

    package = os.path.dirname(os.path.abspath(__file__)) + os.sep
    level = 1
    frame: Optional[Any] = sys._getframe(1)
    while frame is not None and os.path.abspath(frame.f_code.co_filename).startswith(package):
        level += 1
        frame = frame.f_back
    return level


def _frequencies_per_payload(sim: Any, config: Config) -> List[np.ndarray]:
    """The oscillatory frequencies of sim's closed loop where modes() linearises it, and at each payload
    change of a schedule (with the payload from there on)."""
    y, t = linearisation_point(sim, config)
    times = [t] + sorted(float(c[0]) for c in getattr(config.plant, "mt_schedule", ()) or ())[:MAX_PAYLOADS - 1]
    out = []
    for tk in times:
        # the core's eigen-solver: no LAPACK thread pool woken (and its buffers held) for a guard
        lam = np.asarray(sim._core.eigenvalues(y, max(t, tk)))
        if np.all(np.isfinite(lam)):
            out.append(oscillatory_frequencies(lam))
    return out


def check_first_run(sim: Any) -> None:
    """Warn (AccuracyWarning) when sim's fixed step leaves one of its lowest modes clearly unresolved
    (RUN_WARNING): at most SIMULATOR_MAX_STATE states, a built-in law not replaced by held inputs; the
    linearisation once per configuration and process.  Never raises for a loop it cannot linearise."""
    config = sim.config
    if config.time.integrator in ERROR_CONTROLLED or sim.n_state > SIMULATOR_MAX_STATE:
        return
    held = sim.held
    if held is not None and held[1] == "replace":  # the inputs are not the law's: its loop is not run
        return
    text = _checked.get(config)
    if text is None:
        text = ""
        try:
            for omega in _frequencies_per_payload(sim, config):
                text = text or warning_text(config.time.integrator, config.time.dt, omega, RUN_WARNING)
        except Exception:  # a law that fails at the target state: the run itself reports that
            text = ""
        if len(_checked) >= _CACHE:
            _checked.clear()
        _checked[config] = text
    if text:
        warnings.warn(AccuracyWarning(text), stacklevel=_outside_flexarm())
