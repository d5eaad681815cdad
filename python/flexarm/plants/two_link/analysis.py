"""The two-link arm's analyses from its records (docs/model.md §7): its energy balance and the rate of the
paper's Lyapunov function, and its signals and key outputs for the convergence studies.

:mod:`flexarm.analysis` reaches them through the plant (``Plant.analysis``); a module of the analysis
layer kept beside the plant it analyses.
"""
from __future__ import annotations

from typing import Any, Dict, Iterable, Tuple

import numpy as np

from ...analysis.convergence import peak, settling_time
from ...analysis.summary import _f, _lyapunov, _lyapunov_line, _no_estimate, _present, _steps, _wall, first_within, \
    stays_within_after
from ...analysis.summary import settling_time as sampled_settling_time  # the summary's: at the records
from ...analysis.energy_balance import (EnergyBalance, LyapunovRate, _cumulative_with_jumps,
                                        _left_limits, _payload_changes)
from . import KEY_OUTPUTS, SWEEP_METRICS  # noqa: F401 (the registry entry's, named here too)
from .model import curvature


def _mass_rates(res: Any) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """ȧ of (17) with the TRUE masses at the records, the same with, at a record at a payload change, the
    payload before it (the value the step that ends there integrates), and μ̇ = -rho2 h2 cos θ2 sin θ2 θ̇2,
    the rate of the mass of link 2's root half cell that link 1's tip carries (docs/model.md §5), which no
    payload changes."""
    p = res.config.plant
    th2, dth2 = res.theta[:, 1], res.dtheta[:, 1]
    h2 = float(res.x2[1] - res.x2[0])
    mt = np.full(res.t.shape, float(p.mt))      # the payload in effect at each record (plant.mt_schedule)
    mt_left = mt.copy()
    for t_change, m in p.mt_schedule:
        from_change = res.t >= t_change * (1.0 - 1e-12)
        at_change = from_change & (res.t <= t_change * (1.0 + 1e-12))
        mt_left[from_change & ~at_change] = m
        mt[from_change] = m
    rate = np.sin(2.0 * th2) * dth2
    mu_dot = -p.rho2 * h2 * np.cos(th2) * np.sin(th2) * dth2
    return (p.rho2 * p.L2 + mt) * rate, (p.rho2 * p.L2 + mt_left) * rate, mu_dot


def _payload_half_v2(res: Any) -> np.ndarray:
    """½ of the payload's squared velocity as V counts it: mt sits in the tip-2 mass (ż2E) and in a, the
    tip-1 mass, as mt sin²θ2 (17) (ż1E)."""
    return 0.5 * (res.tip_velocity[:, 1] ** 2 + np.sin(res.theta[:, 1]) ** 2 * res.tip_velocity[:, 0] ** 2)


def _recorded_powers(res: Any, what: str) -> Tuple[np.ndarray, np.ndarray]:
    """The recorded dissipation D and disturbance power P_d (W), zeros where the run has neither.
    Refused for a damped or disturbed run from a file written before they were recorded (NaN)."""
    cfg = res.config
    p = cfg.plant
    damped = [f"plant.{k} = {getattr(p, k):g}" for k in ("kv1", "kv2", "cv1", "cv2") if getattr(p, k, 0.0)]
    active = list(cfg.disturbance.active())
    D = np.asarray(res.dissipation, dtype=float)
    P = np.asarray(res.disturbance_power, dtype=float)
    if damped and not np.all(np.isfinite(D)):
        raise ValueError(f"{what}: this run has structural damping ({', '.join(damped)}) but its records hold "
                         "no dissipation (a file written before it was recorded): run it again")
    if active and not np.all(np.isfinite(P)):
        raise ValueError(f"{what}: this run has disturbances (on {', '.join(active)}) but its records hold no "
                         "disturbance power (a file written before it was recorded): run it again")
    return (D if damped else np.zeros_like(res.t)), (P if active else np.zeros_like(res.t))


def lyapunov_rate(res: Any) -> LyapunovRate:
    """Compare the recorded V with (70) without network terms, from the recorded arrays alone.

    dV/dt = -k2 ė1² - k4 ė2² - (k5 â + ½ (ȧ + μ̇)) ż1E² - k6 ż2E²,  ȧ = (rho2 L2 + mt) sin 2θ2 θ̇2  (70), (17)
    with ė_i = θ̇_i, ż1E, ż2E the recorded tip velocities and â the recorded estimate; mt is the TRUE
    payload mass (a is the true effective mass); μ̇ = -rho2 h2 cos θ2 sin θ2 θ̇2 is the rate of the
    mass of link 2's root half cell that link 1's tip carries (docs/model.md §5; it vanishes with h2).
    With structural damping and disturbances the rate also has - D + P_d, the recorded ``dissipation``
    and ``disturbance_power``; through a payload change V jumps by what the payload brings, ½ Δmt
    (ż2E² + sin²θ2 ż1E²), which the mismatch and the residual count. For free tips the discrete V of
    docs/model.md §7 satisfies this identity exactly along the exact discrete flow; what is left along a
    run is the integrator's error.
    """
    c = res.config.controller
    D, P = _recorded_powers(res, "lyapunov_rate()")
    de1, de2 = res.dtheta[:, 0], res.dtheta[:, 1]
    z1, z2 = res.tip_velocity[:, 0], res.tip_velocity[:, 1]
    a_dot, a_left, mu_dot = _mass_rates(res)
    rate = (-c.k2 * de1 ** 2 - c.k4 * de2 ** 2                                            # (70)
            - (c.k5 * res.a_hat + 0.5 * (a_dot + mu_dot)) * z1 ** 2 - c.k6 * z2 ** 2) - D + P
    dt = np.diff(res.t)
    dV = np.diff(res.V)
    # the left limits of P at the disturbances' jumps and of ȧ at the payload's changes
    mean_rate = (0.5 * (rate[1:] + rate[:-1]) + 0.5 * (_left_limits(res, P) - P)[1:]
                 - 0.25 * ((a_left - a_dot) * z1 ** 2)[1:])
    changes = _payload_changes(res, _payload_half_v2(res))   # V's kinetic energy moves with the payload
    mismatch = res.V - res.V[0] - np.concatenate(([0.0], np.cumsum(mean_rate * dt))) - changes
    return LyapunovRate(t=res.t, V=res.V, rate=rate, t_mid=0.5 * (res.t[1:] + res.t[:-1]),
                        dV_dt=dV / dt, residual=(dV - np.diff(changes)) / dt - mean_rate, mismatch=mismatch,
                        max_increase=float(np.max(dV)) if dV.size else 0.0)


def energy(res: Any) -> EnergyBalance:
    """The energy balance of a run, from its recorded arrays (see :class:`EnergyBalance`).

    Valid for free and rotary tips and the step reference (``target.profile = "step"``, so that V's
    rates are the joint rates); refused otherwise, and where |cos θ2| < 1e-9 at a record (the integral
    states I = b / cos θ2 are not recoverable there).  Link 2's root moment is the recorded
    ``root_moment`` (Kelvin-Voigt part included); a run with ``plant.kv2 > 0`` that did not record it is
    refused, and so is a run with rotary tips that did not record ``tip_moment`` and ``tip_rotation_rate``.
    """
    cfg = res.config
    if cfg is None:
        raise ValueError("results.config is None: energy() needs the run's configuration")
    p, c = cfg.plant, cfg.controller
    rotary = p.tip_moment == "rotary"
    if rotary:
        tips = [name for name in ("tip_moment", "tip_rotation_rate")
                if name not in res.recorded or not np.all(np.isfinite(getattr(res, name)))]
        if tips:
            raise ValueError(f"plant.tip_moment = 'rotary' needs the recorded {' and '.join(tips)} in energy(): the "
                             "rotary tips' kinetic energy and the moments that turn them are not in the other records; "
                             "record them (time.record), or run again if the file predates them")
    D, P = _recorded_powers(res, "energy()")
    M0 = getattr(res, "root_moment", None) if "root_moment" in res.recorded else None
    if M0 is not None and not np.all(np.isfinite(M0)):
        M0 = None  # a file written before root_moment was recorded
    if p.kv2 and M0 is None:
        raise ValueError(f"plant.kv2 = {p.kv2:g} needs the recorded root_moment in energy(): the Kelvin-Voigt part "
                         "of link 2's root moment reads link 2's node velocities, which these records do not hold; "
                         "record root_moment (time.record), or use lyapunov_rate(), which covers kv2")
    if cfg.target.profile != "step":
        raise ValueError(f"target.profile = {cfg.target.profile!r} is not supported by energy(): expected "
                         "'step' (V's rates are then the joint rates)")
    th2 = res.theta[:, 1]
    cos2, sin2 = np.cos(th2), np.sin(th2)
    if np.any(np.abs(cos2) < 1e-9):
        raise ValueError("energy(): |cos θ2| < 1e-9 at a record, where I1, I2 cannot be recovered from b")
    dth1, dth2 = res.dtheta[:, 0], res.dtheta[:, 1]
    z1, z2 = res.tip_velocity[:, 0], res.tip_velocity[:, 1]
    h2 = float(res.x2[1] - res.x2[0])
    e1, e2 = res.theta[:, 0] - cfg.target.theta1d, th2 - cfg.target.theta2d
    E = res.V - 0.5 * c.k1 * e1 ** 2 - 0.5 * c.k3 * e2 ** 2
    J = p.Jt1 + p.Jm2
    power = (res.tau[:, 0] * dth1 + res.tau[:, 1] * dth2 + res.f[:, 0] * (z1 - p.Jt1 * p.L1 / J * dth2)
             + res.f[:, 1] * (z2 - cos2 * z1))

    if M0 is not None:
        root = -(dth1 + dth2) * M0[:, 1]                      # link 2's root moment, Kelvin-Voigt part included
    else:
        u2pp0 = np.array([curvature(u[1:], h2)[0] for u in res.u2])   # κ2_0, the twin's stencil
        root = -(dth1 + dth2) * p.EI2 * u2pp0
    I1, I2 = res.b[:, 0] / cos2, res.b[:, 1] / cos2       # (18)-(19)
    projected = z1 * sin2 * dth2 * (p.EI2 * I1 + I2)
    a_dot, a_left, mu_dot = _mass_rates(res)
    mass = -0.5 * (a_dot + mu_dot) * z1 ** 2
    leak = root + projected + mass
    if rotary:
        # the tip bodies' kinetic energy, and the work rate of (10)'s tip-moment terms on joint 2
        w = res.tip_rotation_rate
        E = E + 0.5 * p.Jt1 * w[:, 0] ** 2 + 0.5 * p.Jt2 * w[:, 1] ** 2
        ML = res.tip_moment
        tip = dth2 * (p.Jm2 * ML[:, 0] + p.Jt1 * ML[:, 1]) / J
        leak = leak + tip
    else:
        tip = np.zeros_like(res.t)
    changes = _payload_changes(res, _payload_half_v2(res))
    rest = power + leak - D
    # the step that ends at a payload change integrates ȧ with the payload before it
    balance = (E - E[0] - _cumulative_with_jumps(res.t, rest, rest - 0.5 * (a_left - a_dot) * z1 ** 2)
               - _cumulative_with_jumps(res.t, P, _left_limits(res, P)) - changes)
    return EnergyBalance(t=res.t, E=E, power=power, root_moment=root, projected_momentum=projected,
                         mass_rate=mass, tip_rotation=tip, leak=leak, balance=balance, dissipation=D, disturbance=P,
                         payload_changes=changes)


# =====================================================================================================
# Signals and key outputs for the convergence studies (flexarm.analysis.convergence)
# =====================================================================================================
#: The signals the trajectory studies compare by default.
TRAJECTORY_SIGNALS: Tuple[str, ...] = ("theta1", "theta2", "tip1", "tip2")

_SIGNALS = {"theta1": lambda r: r.theta[:, 0], "theta2": lambda r: r.theta[:, 1],
            "dtheta1": lambda r: r.dtheta[:, 0], "dtheta2": lambda r: r.dtheta[:, 1],
            "tip1": lambda r: r.tip[:, 0], "tip2": lambda r: r.tip[:, 1],
            "f1": lambda r: r.f[:, 0], "f2": lambda r: r.f[:, 1],
            "a": lambda r: r.a, "a_hat": lambda r: r.a_hat, "V": lambda r: r.V}


def signal(res: Any, name: str) -> np.ndarray:
    """A recorded scalar signal by name: theta1, theta2, dtheta1, dtheta2, tip1, tip2, f1, f2, a, a_hat, V."""
    if name not in _SIGNALS:
        raise ValueError(f"unknown signal {name!r}: expected one of {', '.join(_SIGNALS)}")
    return _SIGNALS[name](res)


def key_outputs(res: Any, outputs: Iterable[str], band: float) -> Dict[str, float]:
    """The named scalar outputs of a run (see :func:`flexarm.analysis.key_outputs`, which reads the names
    ``<signal>@<time>`` itself)."""
    cfg = res.config
    targets = (cfg.target.theta1d, cfg.target.theta2d)
    out: Dict[str, float] = {}
    for name in outputs:
        if name.startswith("peak_tip_deflection_") or name.startswith("peak_tip_time_"):
            i = int(name[-1]) - 1
            value, when = peak(res.t, res.tip[:, i])
            out[name] = value if "deflection" in name else when
        elif name.startswith("settling_time_theta"):
            i = int(name[-1]) - 1
            out[name] = settling_time(res.t, res.theta[:, i], targets[i], band)
        elif name == "a_hat_final":
            out[name] = float(res.a_hat[-1])
        else:
            raise ValueError(f"unknown output {name!r}: expected one of {', '.join(KEY_OUTPUTS)}, "
                             f"peak_tip_time_1/2 or '<signal>@<time>'")
    return out


def twin_rhs(twin: Any, model: Any, y: np.ndarray, t: float) -> np.ndarray:
    """ẏ = F(y) of the NumPy twin (its right-hand side does not read the time)."""
    return twin.rhs(model, y)


def twin_jacobian(twin: Any, model: Any, y: np.ndarray, t: float) -> np.ndarray:
    """The twin's forward-difference Jacobian dF/dy (docs/model.md §6)."""
    return twin.finite_difference_jacobian(lambda v: twin.rhs(model, v), y)


# =====================================================================================================
# The summary of a run (flexarm.analysis.summary)
# =====================================================================================================
def summarize(res: Any, band: float, skip: float, tail: float) -> Dict[str, Any]:
    """The two-link arm's metrics of :func:`flexarm.analysis.summary.summarize` (whose docstring lists them),
    without the run diagnostics, which that function adds."""
    t, cfg = res.t, res.config
    out: Dict[str, Any] = {}
    kept = set(res.recorded)
    targets = (cfg.target.theta1d, cfg.target.theta2d)
    if "theta" in kept:
        for i, name in enumerate(("theta1", "theta2")):
            out[f"settling_time_{name}"] = sampled_settling_time(t, res.theta[:, i], targets[i], band)
            out[f"final_error_{name}"] = float(res.theta[-1, i] - targets[i])
    late = t >= t[0] + skip
    last = t >= t[-1] - tail
    if "tip" in kept:
        for i, link in enumerate(("1", "2")):
            k = int(np.argmax(np.abs(res.tip[:, i])))
            out[f"peak_tip_deflection_{link}"] = float(abs(res.tip[k, i]))
            out[f"peak_tip_deflection_time_{link}"] = float(t[k])
            out[f"final_tip_deflection_{link}"] = float(res.tip[-1, i])
            out[f"residual_tip_deflection_{link}"] = float(np.max(np.abs(res.tip[last, i])))
    for name in ("tau", "f"):
        if name not in kept:
            continue
        arr = getattr(res, name)
        for i, lab in enumerate(("1", "2")):
            out[f"peak_{name}{lab}"] = float(np.max(np.abs(arr[:, i])))
            out[f"peak_{name}{lab}_after_{skip:g}s"] = (float(np.max(np.abs(arr[late, i])))
                                                        if late.any() else float("nan"))
    estimates = "a_hat" in kept and bool(np.any(res.a_hat != 0.0))
    if {"a", "a_hat"} <= kept:
        ok = np.abs(res.a - res.a_hat) <= band * np.abs(res.a)
        out["a_hat_tracking_time"] = stays_within_after(t, ok) if estimates else float("nan")
        out["a_hat_first_within_time"] = first_within(t, ok) if estimates else float("nan")
    if "a" in kept:
        out["final_a"] = float(res.a[-1])
    if "a_hat" in kept:
        out["final_a_hat"] = float(res.a_hat[-1]) if estimates else float("nan")
    _lyapunov(res, kept, out)
    return out


#: Keys only this plant's summary has (:func:`flexarm.analysis.summary.format_summary` tells the plants
#: apart by them; a summary with no plant's keys, e.g. of a run that kept only V, is the default plant's).
SUMMARY_KEYS: Tuple[str, ...] = ("settling_time_theta1", "peak_tip_deflection_1", "peak_tau1", "peak_f1", "final_a",
                                 "final_a_hat")


def format_summary(s: Dict[str, Any]) -> str:
    """The text of :func:`flexarm.analysis.summary.format_summary` for the two-link arm."""
    lines = _present(s, [
        lambda: f"2 % settling time      θ1: {_f(s['settling_time_theta1'], 's')}    θ2: {_f(s['settling_time_theta2'], 's')}",
        lambda: f"final joint error      e1: {_f(s['final_error_theta1'], 'rad', 3)}    e2: {_f(s['final_error_theta2'], 'rad', 3)}",
        lambda: f"peak tip deflection    u1(L1): {_f(s['peak_tip_deflection_1'], 'm')} at {_f(s['peak_tip_deflection_time_1'], 's')}"
        f"    u2(L2): {_f(s['peak_tip_deflection_2'], 'm')} at {_f(s['peak_tip_deflection_time_2'], 's')}",
        lambda: f"residual tip deflect.  u1(L1): {_f(s['final_tip_deflection_1'], 'm', 3)}    u2(L2): {_f(s['final_tip_deflection_2'], 'm', 3)}"
        f"    (max over the last 1 s: {_f(s['residual_tip_deflection_1'], 'm', 3)}, {_f(s['residual_tip_deflection_2'], 'm', 3)})",
        lambda: f"peak torques           τ1: {_f(s['peak_tau1'], 'N m')}    τ2: {_f(s['peak_tau2'], 'N m')}"
        f"    (after 10 ms: {_f(s['peak_tau1_after_0.01s'], 'N m')}, {_f(s['peak_tau2_after_0.01s'], 'N m')})",
        lambda: f"peak tip forces        f1: {_f(s['peak_f1'], 'N')}    f2: {_f(s['peak_f2'], 'N')}"
        f"    (after 10 ms: {_f(s['peak_f1_after_0.01s'], 'N')}, {_f(s['peak_f2_after_0.01s'], 'N')})",
        lambda: _estimate_line(s),
        lambda: _lyapunov_line(s),
    ])
    if s.get("stability_limit") is not None:
        lines.append(f"explicit scheme        stable for dt ≤ {_f(s['stability_limit'], 's')} (this grid and these gains)")
    if "wall_time" in s:
        steps = _steps(s)
        lines.append(f"run                    {s.get('backend')} / {s.get('integrator')}, dt = {s.get('dt')} s, "
                     f"{steps} in {_wall(s['wall_time'])}")
    return "\n".join(lines)


def _estimate_line(s: Dict[str, Any]) -> str:
    """â against a: what of it the records give (a run may keep a without â, or â without a)."""
    final = [f"{name} = {_f(s[key], 'kg')}" for name, key in (("a", "final_a"), ("â", "final_a_hat")) if key in s]
    if _no_estimate(s, "final_a_hat"):
        return "â                      none (â stayed 0 throughout: no estimate)" + (
            f"    final a = {_f(s['final_a'], 'kg')}" if "final_a" in s else "")
    if "a_hat_tracking_time" in s:
        return f"â tracks a (2 %) from  {_f(s['a_hat_tracking_time'], 's')}    final " + ", ".join(final)
    if not final:
        raise KeyError("final_a")
    return "final                  " + ", ".join(final)


# =====================================================================================================
# Sweeps (flexarm.studies.sweep)
# =====================================================================================================


def specimen(config: Any) -> Tuple[Dict[str, np.ndarray], Dict[str, np.ndarray]]:
    """The recorded arrays and grids of two records of a configuration's run, zeros (the estimate and a
    ones): the summary of such results lists every key it can give (flexarm.studies.known_metrics)."""
    z = np.zeros
    one = dict(theta=z((2, 2)), dtheta=z((2, 2)), u1=z((2, config.N1 + 1)), u2=z((2, config.N2 + 1)), tip=z((2, 2)),
               tip_velocity=z((2, 2)), tau=z((2, 2)), f=z((2, 2)), a=np.ones(2), a_hat=np.ones(2),
               W=z((2, config.K)), b=z((2, 2)), V=z(2))
    return one, {"x1": z(config.N1 + 1), "x2": z(config.N2 + 1)}
