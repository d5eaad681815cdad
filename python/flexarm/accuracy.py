"""The accuracy guard: how well a fixed step ``time.dt`` resolves the closed loop's lowest modes.

A fixed-step scheme turns an undamped mode of frequency ω into one of frequency ω_h: the trapezoidal
rule into (2/dt) atan(ω dt/2), lower, the explicit (symplectic Euler) scheme into (2/dt) asin(ω dt/2),
higher; the relative frequency error ε = ω_h/ω − 1 is about −(ω dt)²/12 and +(ω dt)²/24 for small
steps.  The lowest four oscillatory modes of the closed loop carry the motion a user looks at:
:func:`verdict` linearises a fresh simulator of the configuration where :func:`flexarm.analysis.modes`
does (at rest at the targets, the law's state at its initial value), with each distinct payload of a
schedule, and judges the payload whose modes the step resolves worst.  ``flexarm check`` tabulates ε;
``flexarm check`` and ``flexarm run`` warn where |ε| exceeds :data:`ACCURACY_WARNING` (1 %); a
:class:`flexarm.Simulator` with a built-in law warns with an :class:`~flexarm.errors.AccuracyWarning`
at its first ``run`` or ``step`` where |ε| exceeds :data:`RUN_WARNING` (10 %: a mode clearly
unresolved), once per configuration and process, attributed to the caller's line outside flexarm
(``run_batch`` and ``sweep`` judge their runs in the caller's thread first).  Inputs held from outside
in ``"replace"`` mode are not the law's loop and are not judged.  A study that steps over stiff modes on
purpose (a near-rigid link, say) filters it with ``warnings.filterwarnings("ignore",
category=flexarm.AccuracyWarning)``.  The error-controlled schemes (``adaptive``, ``radau``, ``dop853``) set their
error by ``time.rtol``, not by dt.
"""
from __future__ import annotations

import math
import warnings
from typing import Any, Dict, List, Optional, Sequence, Set, Tuple, Union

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
#: closed loop's exact Jacobian per payload, by the core, without the GIL: about 1.3 ms at 58 states,
#: 20 ms at 152).
SIMULATOR_MAX_STATE = 160
#: The most distinct payloads of a schedule the guard linearises with.
MAX_PAYLOADS = 4
#: Largest state for which `flexarm run` looks at them before the run.
RUN_MAX_STATE = 400

_FACTOR = {"trapezoidal": 12.0, "explicit": 24.0}  # |ε| ≈ (ω dt)² / factor for small steps
_checked: Dict[Tuple[Config, float], str] = {}  # the verdict of each (configuration, threshold) looked at
_warned: Set[Config] = set()                     # the configurations a run has warned about
_CACHE = 65536  # (small entries; a sweep's configurations stay judged while it runs)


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


def resolving_step(integrator: str, omega: float, error: float = ACCURACY_WARNING) -> float:
    """The largest dt at which the fixed-step ``integrator`` keeps a mode of frequency ``omega`` within
    ``error`` of its frequency (|ε| grows with ω dt: bisection on ω dt from the small-step estimate)."""
    lo, hi = 0.0, 2.0 * (error * _FACTOR[integrator]) ** 0.5  # |ε(hi)| > error for both schemes
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if abs(frequency_error(integrator, mid)) <= error else (lo, mid)
    return lo / float(omega)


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
    worst = max(errors, key=lambda a: (abs(a["frequency_error"]), a["omega"]))  # a tie: the faster mode
    eps = worst["frequency_error"]
    if abs(eps) <= threshold:
        return ""
    dt_ok = _down(resolving_step(integrator, worst["omega"]))
    what = (f"{100 * abs(eps):.3g} % {'low' if eps < 0 else 'high'}" if math.isfinite(eps)
            else "unbounded (the explicit scheme is unstable on it)")
    return (f"time.dt = {dt:g} s resolves mode {worst['mode']} ({worst['omega']:.4g} rad/s) poorly: its frequency "
            f"is {what}; time.dt <= {dt_ok:.2g} s keeps the error below {100 * ACCURACY_WARNING:g} %")


def oscillatory(eigenvalues: np.ndarray) -> np.ndarray:
    """Which eigenvalues are a mode's (Im λ > 0, beyond rounding: one per conjugate pair), as
    :func:`flexarm.analysis.modes` and the guard count them."""
    lam = np.asarray(eigenvalues)
    return lam.imag > 1e-9 * max(1.0, float(np.max(np.abs(lam)))) if lam.size else np.zeros(0, bool)


def oscillatory_frequencies(eigenvalues: np.ndarray) -> np.ndarray:
    """|Im λ| of the modes' eigenvalues (:func:`oscillatory`), lowest first."""
    lam = np.asarray(eigenvalues)
    return np.sort(np.abs(lam[oscillatory(lam)].imag))


def arrived(config: Config) -> float:
    """The time at which the reference has arrived, where the loop is linearised by default: 0 for the
    step, target.ramp_time for the quintic."""
    return float(config.target.ramp_time) if config.target.profile == "quintic" else 0.0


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


def _payloads(config: Config) -> List[float]:
    """The distinct payloads a run of config carries (the initial one first), at most MAX_PAYLOADS."""
    out = [float(config.plant.mt)]
    for change in getattr(config.plant, "mt_schedule", ()) or ():
        if float(change[1]) not in out:
            out.append(float(change[1]))
    return out[:MAX_PAYLOADS]


def verdict(config: Config, threshold: float = ACCURACY_WARNING) -> str:
    """The warning for a configuration with a built-in law (:func:`warning_text` at ``threshold``) over
    every payload it carries, each linearised where :func:`flexarm.analysis.modes` linearises the loop
    (a fresh simulator of the configuration with that payload held: at rest at the targets, the law's
    state at its initial value); '' when the step resolves them, the scheme controls its own error, the
    loop is too large (RUN_MAX_STATE) or cannot be linearised.  Remembered per configuration."""
    from . import _core

    key = (config, float(threshold))
    if key in _checked:
        return _checked[key]
    text, worst = "", 0.0
    if config.time.integrator not in ERROR_CONTROLLED and config.n_state <= RUN_MAX_STATE:
        from .plants import get_plant

        scheduled = bool(getattr(config.plant, "mt_schedule", None))
        t = arrived(config)
        for mt in _payloads(config):  # the payload whose modes the step resolves worst
            try:
                one = config.replace(**{"plant.mt": mt, "plant.mt_schedule": []}) if scheduled else config
                core = _core.Simulator(one.to_dict(), False)
                y = np.array(core.state, dtype=float)
                y[dict(core.layout)["theta"]] = get_plant(config.kind).targets(config)
                lam = np.asarray(core.eigenvalues(y, t))
            except (ValueError, RuntimeError):  # a payload the guard cannot linearise: the run reports it
                continue
            if not np.all(np.isfinite(lam)):
                continue
            omega = oscillatory_frequencies(lam)
            errors = [abs(e["frequency_error"]) for e in frequency_errors(config.time.integrator, config.time.dt, omega)]
            if errors and max(errors) > worst:
                worst = max(errors)
                text = warning_text(config.time.integrator, config.time.dt, omega, threshold)
    if len(_checked) >= _CACHE:
        _checked.clear()
    _checked[key] = text
    return text


def _warn_once(config: Config) -> None:
    """The run-time warning (RUN_WARNING), once per configuration and process, at the caller's line."""
    if config in _warned:
        return
    text = verdict(config, RUN_WARNING)
    if text:
        if len(_warned) >= _CACHE:
            _warned.clear()
        _warned.add(config)
        warnings.warn(AccuracyWarning(text), stacklevel=_outside_flexarm())


def check_first_run(sim: Any) -> bool:
    """At a Simulator's run or step: warn (AccuracyWarning) when its fixed step leaves one of its loop's
    lowest modes clearly unresolved (RUN_WARNING), for a built-in law on at most SIMULATOR_MAX_STATE
    states; once per configuration and process.  Returns whether the simulator is judged for good
    (False while its inputs are replaced from outside: its law's loop is not what runs).  Never raises."""
    if sim.config.time.integrator in ERROR_CONTROLLED or sim.n_state > SIMULATOR_MAX_STATE:
        return True
    held = sim.held
    if held is not None and held[1] == "replace":
        return False
    _warn_once(sim.config)
    return True


def check_configs(configs: Sequence[Optional[Config]]) -> None:
    """The same for the runs of a batch or a sweep, in the calling thread before they start (their
    workers then do not warn again): the warnings point at the caller's line."""
    for config in configs:
        if config is not None and config.time.integrator not in ERROR_CONTROLLED:
            try:
                if config.n_state > SIMULATOR_MAX_STATE:
                    continue
            except Exception:
                continue
            _warn_once(config)
