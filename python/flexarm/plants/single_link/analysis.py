"""The single link's analyses from its records (docs/plants.md): its energy balance (its energy is
recorded, its balance has no leak) and the rate of its Lyapunov function, and its signals and key
outputs for the convergence studies.

:mod:`flexarm.analysis` reaches them through the plant (``Plant.analysis``); a module of the analysis
layer kept beside the plant it analyses.
"""
from __future__ import annotations

from typing import Any, Dict, Iterable, Tuple

import numpy as np

from ...analysis.convergence import peak, settling_time
from ...analysis.summary import _f, _lyapunov, _lyapunov_line, _no_estimate, _present, _steps, _wall, stays_within_after
from ...analysis.summary import settling_time as sampled_settling_time  # the summary's: at the records
from . import KEY_OUTPUTS, SWEEP_METRICS  # noqa: F401 (the registry entry's, named here too)
from ...analysis.energy_balance import (EnergyBalance, LyapunovRate, _cumulative_trapezoid, _cumulative_with_jumps,
                                        _left_limits, _payload_changes)


def _powers(res: Any, what: str) -> Tuple[np.ndarray, np.ndarray]:
    if res.config is None:
        raise ValueError(f"results.config is None: {what} needs the run's configuration")
    D = np.asarray(res.dissipation, dtype=float)
    P = np.asarray(res.disturbance_power, dtype=float)
    return D, P


def energy(res: Any) -> EnergyBalance:
    """The single link's energy balance: E the recorded discrete energy, ``power`` = τ θ̇ + F ẏ(L) of the law's
    inputs, no leak (the plant's equations conserve E: docs/plants.md), ``dissipation`` and ``disturbance``
    recorded; ``balance`` = E - E(0) - ∫ (power - dissipation + disturbance) dt."""
    D, P = _powers(res, "energy()")
    power = res.tau * res.dtheta + res.f * res.tip_velocity
    zero = np.zeros_like(res.t)
    changes = _payload_changes(res, 0.5 * res.tip_velocity ** 2)
    balance = (res.E - res.E[0] - _cumulative_trapezoid(res.t, power - D)
               - _cumulative_with_jumps(res.t, P, _left_limits(res, P)) - changes)
    return EnergyBalance(t=res.t, E=res.E, power=power, root_moment=zero, projected_momentum=zero,
                         mass_rate=zero, tip_rotation=zero, leak=zero, balance=balance, dissipation=D, disturbance=P,
                         payload_changes=changes)


def lyapunov_rate(res: Any) -> LyapunovRate:
    """V = E + kp e²/2 of the single link against its rate (τ + kp e) θ̇ + F ẏ(L) - D + P_d, exact along
    the exact flow for a set-point (ė = θ̇); under the classical law (τ + kp e) θ̇ + F ẏ(L) = -kd θ̇² - ks ẏ(L)²."""
    cfg = res.config
    D, P = _powers(res, "lyapunov_rate()")
    if cfg.target.profile != "step":
        raise ValueError(f"target.profile = {cfg.target.profile!r} is not supported by lyapunov_rate(): expected "
                         "'step' (the rate of e is then the hub's rate)")
    e = res.theta - cfg.target.theta_d
    rate = (res.tau + cfg.controller.kp * e) * res.dtheta + res.f * res.tip_velocity - D + P
    dt = np.diff(res.t)
    dV = np.diff(res.V)
    mean_rate = 0.5 * (rate[1:] + rate[:-1]) + 0.5 * (_left_limits(res, P) - P)[1:]  # P's left limits at jumps
    changes = _payload_changes(res, 0.5 * res.tip_velocity ** 2)   # E's kinetic energy moves with the payload
    mismatch = res.V - res.V[0] - np.concatenate(([0.0], np.cumsum(mean_rate * dt))) - changes
    return LyapunovRate(t=res.t, V=res.V, rate=rate, t_mid=0.5 * (res.t[1:] + res.t[:-1]),
                        dV_dt=dV / dt, residual=(dV - np.diff(changes)) / dt - mean_rate, mismatch=mismatch,
                        max_increase=float(np.max(dV)) if dV.size else 0.0)


# =====================================================================================================
# Signals and key outputs for the convergence studies (flexarm.analysis.convergence)
# =====================================================================================================
#: The signals the trajectory studies compare by default.
TRAJECTORY_SIGNALS: Tuple[str, ...] = ("theta", "tip")
_SIGNALS = ("theta", "dtheta", "tip", "tip_velocity", "tau", "f", "m_hat", "E", "V")


def signal(res: Any, name: str) -> np.ndarray:
    """A recorded scalar signal by name: theta, dtheta, tip, tip_velocity, tau, f, m_hat, E, V."""
    if name not in _SIGNALS:
        raise ValueError(f"unknown signal {name!r} of the single link: expected one of {', '.join(_SIGNALS)}")
    return np.asarray(getattr(res, name))


def key_outputs(res: Any, outputs: Iterable[str], band: float) -> Dict[str, float]:
    """The named scalar outputs of a run (see :func:`flexarm.analysis.key_outputs`, which reads the names
    ``<signal>@<time>`` itself)."""
    out: Dict[str, float] = {}
    for name in outputs:
        if name in ("peak_tip_deflection", "peak_tip_time"):
            value, when = peak(res.t, res.tip)
            out[name] = value if "deflection" in name else when
        elif name == "settling_time_theta":
            out[name] = settling_time(res.t, res.theta, res.config.target.theta_d, band)
        elif name == "m_hat_final":
            out[name] = float(res.m_hat[-1])
        else:
            raise ValueError(f"unknown output {name!r} of the single link: expected one of "
                             f"{', '.join(KEY_OUTPUTS)}, peak_tip_time or '<signal>@<time>'")
    return out


def twin_rhs(twin: Any, model: Any, y: np.ndarray, t: float) -> np.ndarray:
    """ẏ = F(t, y) of the NumPy twin (its right-hand side reads the time: its reference)."""
    return twin.rhs(model, y, t)


def twin_jacobian(twin: Any, model: Any, y: np.ndarray, t: float) -> np.ndarray:
    """The twin's Jacobian dF/dy at time t."""
    return twin.jacobian(model, y, t)


# =====================================================================================================
# The summary of a run (flexarm.analysis.summary)
# =====================================================================================================
def summarize(res: Any, band: float, skip: float, tail: float) -> Dict[str, Any]:
    """:func:`summarize` of the single link: the same metrics for its one hub angle, tip, torque and force
    (keys without the link's number: ``settling_time_theta``, ``peak_tip_deflection``, ``peak_tau``, ...),
    ``m_hat_tracking_time`` (|m̂ - m| below ``band`` m from then on), ``final_payload``, ``final_m_hat`` (NaN,
    and the tracking time too, for a law that estimates nothing: m̂ zero throughout),
    the Lyapunov function ``V_*`` and the energy ``E_final``."""
    t, cfg = res.t, res.config
    out: Dict[str, Any] = {}
    kept = set(res.recorded)
    if "theta" in kept:
        out["settling_time_theta"] = sampled_settling_time(t, res.theta, cfg.target.theta_d, band)
        out["final_error_theta"] = float(res.theta[-1] - cfg.target.theta_d)
    late = t >= t[0] + skip
    last = t >= t[-1] - tail
    if "tip" in kept:
        k = int(np.argmax(np.abs(res.tip)))
        out["peak_tip_deflection"] = float(abs(res.tip[k]))
        out["peak_tip_deflection_time"] = float(t[k])
        out["final_tip_deflection"] = float(res.tip[-1])
        out["residual_tip_deflection"] = float(np.max(np.abs(res.tip[last])))
    for name in ("tau", "f"):
        if name in kept:
            arr = getattr(res, name)
            out[f"peak_{name}"] = float(np.max(np.abs(arr)))
            out[f"peak_{name}_after_{skip:g}s"] = float(np.max(np.abs(arr[late]))) if late.any() else float("nan")
    estimates = "m_hat" in kept and bool(np.any(res.m_hat != 0.0))
    if {"m_hat", "payload"} <= kept:
        ok = np.abs(res.m_hat - res.payload) <= band * np.abs(res.payload)
        out["m_hat_tracking_time"] = stays_within_after(t, ok) if estimates else float("nan")
    if "payload" in kept:
        out["final_payload"] = float(res.payload[-1])
    if "m_hat" in kept:
        out["final_m_hat"] = float(res.m_hat[-1]) if estimates else float("nan")
    _lyapunov(res, kept, out)
    if "E" in kept:
        out["E_final"] = float(res.E[-1])
    return out


#: Keys only this plant's summary has (:func:`flexarm.analysis.summary.format_summary` tells the plants
#: apart by them).
SUMMARY_KEYS: Tuple[str, ...] = ("settling_time_theta", "peak_tip_deflection", "peak_tau", "peak_f", "final_payload",
                                 "final_m_hat", "E_final")


def format_summary(s: Dict[str, Any]) -> str:
    """The text of :func:`flexarm.analysis.summary.format_summary` for the single link."""
    lines = _present(s, [
        lambda: f"2 % settling time      θ: {_f(s['settling_time_theta'], 's')}    final error e: {_f(s['final_error_theta'], 'rad', 3)}",
        lambda: f"peak tip deflection    w(L): {_f(s['peak_tip_deflection'], 'm')} at {_f(s['peak_tip_deflection_time'], 's')}",
        lambda: f"residual tip deflect.  w(L): {_f(s['final_tip_deflection'], 'm', 3)}    (max over the last 1 s: "
        f"{_f(s['residual_tip_deflection'], 'm', 3)})",
        lambda: f"peak inputs            τ: {_f(s['peak_tau'], 'N m')}    F: {_f(s['peak_f'], 'N')}"
        f"    (after 10 ms: {_f(s['peak_tau_after_0.01s'], 'N m')}, {_f(s['peak_f_after_0.01s'], 'N')})",
        lambda: (f"payload                m = {_f(s['final_payload'], 'kg')}, no estimate (m̂ stayed 0 throughout)"
                 if _no_estimate(s, "final_m_hat") else
                 f"payload                m = {_f(s['final_payload'], 'kg')}, m̂ = {_f(s['final_m_hat'], 'kg')}"
                 f"    (m̂ within 2 % from {_f(s['m_hat_tracking_time'], 's')})"),
        lambda: _lyapunov_line(s),
    ])
    if s.get("stability_limit") is not None:
        lines.append(f"explicit step limit    {_f(s['stability_limit'], 's')}")
    if "wall_time" in s:
        lines.append(f"wall time              {_wall(s['wall_time'])} ({s.get('integrator', '?')}, {_steps(s)})")
    return "\n".join(lines)


# =====================================================================================================
# Sweeps (flexarm.studies.sweep)
# =====================================================================================================


def specimen(config: Any) -> Tuple[Dict[str, np.ndarray], Dict[str, np.ndarray]]:
    """The recorded arrays and grids of two records of a configuration's run, zeros: the summary of such
    results lists every key it can give (flexarm.studies.known_metrics)."""
    z = np.zeros
    one = {k: z(2) for k in ("theta", "dtheta", "tip", "tip_velocity", "tau", "f", "payload", "E", "m_hat", "V",
                             "dissipation", "disturbance_power")}
    one.update(w=z((2, config.N + 1)), W=z((2, 0)))
    return one, {"x": z(config.N + 1)}
