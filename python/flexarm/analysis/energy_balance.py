"""The Lyapunov function and the energy balance along a run (docs/model.md §7, (65)-(70)).

* :func:`lyapunov_rate`, :class:`LyapunovRate` -- V along a run against the rate (70) without its
  network terms;
* :func:`energy`, :class:`EnergyBalance` -- the arm's energy, the input power and the model's three
  non-conservative terms along a run.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Tuple

import numpy as np

from ..plants import get_plant
from ..results import Results, SingleLinkResults


# =====================================================================================================
# 3. Lyapunov function along a run (docs/model.md §7, (65)-(70))
# =====================================================================================================
@dataclass(frozen=True)
class LyapunovRate:
    """V along a run compared with the rate (70) without its network terms.

    ``t``, ``V``, ``rate`` (at the records); ``dV_dt`` = (V_{n+1} - V_n)/(t_{n+1} - t_n) and
    ``residual`` = dV_dt - ½ (rate_n + rate_{n+1}) at the interval midpoints ``t_mid``;
    ``mismatch`` = V(t) - V(0) - ∫ rate dt (trapezoid rule, cumulative); ``max_increase`` is the
    largest V_{n+1} - V_n (negative when V decreases between every pair of records).
    """

    t: np.ndarray
    V: np.ndarray
    rate: np.ndarray
    t_mid: np.ndarray
    dV_dt: np.ndarray
    residual: np.ndarray
    mismatch: np.ndarray
    max_increase: float


def _mass_rates(res: Results) -> Tuple[np.ndarray, np.ndarray]:
    """ȧ of (17) with the TRUE masses, and μ̇ = -rho2 h2 cos θ2 sin θ2 θ̇2, the rate of the mass of link
    2's root half cell that link 1's tip carries (docs/model.md §5), at the records."""
    p = res.config.plant
    th2, dth2 = res.theta[:, 1], res.dtheta[:, 1]
    h2 = float(res.x2[1] - res.x2[0])
    mt = np.full(res.t.shape, float(p.mt))      # the payload in effect at each record (plant.mt_schedule)
    for t_change, m in p.mt_schedule:
        mt[res.t >= t_change * (1.0 - 1e-12)] = m
    a_dot = (p.rho2 * p.L2 + mt) * np.sin(2.0 * th2) * dth2
    mu_dot = -p.rho2 * h2 * np.cos(th2) * np.sin(th2) * dth2
    return a_dot, mu_dot


def _recorded_powers(res: Results, what: str) -> Tuple[np.ndarray, np.ndarray]:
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


def lyapunov_rate(res: Results) -> LyapunovRate:
    """Compare the recorded V with (70) without network terms, from the recorded arrays alone.

    dV/dt = -k2 ė1² - k4 ė2² - (k5 â + ½ (ȧ + μ̇)) ż1E² - k6 ż2E²,  ȧ = (rho2 L2 + mt) sin 2θ2 θ̇2  (70), (17)
    with ė_i = θ̇_i, ż1E, ż2E the recorded tip velocities and â the recorded estimate; mt is the TRUE
    payload mass (a is the true effective mass); μ̇ = -rho2 h2 cos θ2 sin θ2 θ̇2 is the rate of the
    mass of link 2's root half cell that link 1's tip carries (docs/model.md §5; it vanishes with h2).
    With structural damping and disturbances the rate also has - D + P_d, the recorded ``dissipation``
    and ``disturbance_power``. For free tips the discrete V of docs/model.md §7 satisfies this identity
    exactly along the exact discrete flow; what is left along a run is the integrator's error.
    """
    if isinstance(res, SingleLinkResults):
        return _single_link_lyapunov_rate(res)
    c = res.config.controller
    D, P = _recorded_powers(res, "lyapunov_rate()")
    de1, de2 = res.dtheta[:, 0], res.dtheta[:, 1]
    z1, z2 = res.tip_velocity[:, 0], res.tip_velocity[:, 1]
    a_dot, mu_dot = _mass_rates(res)
    rate = (-c.k2 * de1 ** 2 - c.k4 * de2 ** 2                                            # (70)
            - (c.k5 * res.a_hat + 0.5 * (a_dot + mu_dot)) * z1 ** 2 - c.k6 * z2 ** 2) - D + P
    dt = np.diff(res.t)
    dV = np.diff(res.V)
    mean_rate = 0.5 * (rate[1:] + rate[:-1]) + 0.5 * (_left_limits(res, P) - P)[1:]  # P's left limits at jumps
    mismatch = res.V - res.V[0] - np.concatenate(([0.0], np.cumsum(mean_rate * dt)))
    return LyapunovRate(t=res.t, V=res.V, rate=rate, t_mid=0.5 * (res.t[1:] + res.t[:-1]),
                        dV_dt=dV / dt, residual=dV / dt - mean_rate, mismatch=mismatch,
                        max_increase=float(np.max(dV)) if dV.size else 0.0)


@dataclass(frozen=True)
class EnergyBalance:
    """The arm's energy along a run and where it goes (docs/model.md §7).

    ``E`` is V with its tracking terms removed: the kinetic and strain energy of the discrete arm as
    the paper's Lyapunov analysis counts it (lumped masses, the tip masses a and mt, the joint
    inertias Jm1 and Jm2 Jt1/(Jm2 + Jt1)), plus, with ``plant.tip_moment = "rotary"``, the tip bodies'
    own rotation ½ Jt1 (θ̇1 + ψ̇1)² + ½ Jt2 (θ̇1 + θ̇2 + ψ̇2)² (the recorded ``tip_rotation_rate``).  Its
    rate is ``power + leak`` exactly along the exact flow:

    * ``power`` = τ1 θ̇1 + τ2 θ̇2 + f1 (ż1E - Jt1 L1/(Jt1 + Jm2) θ̇2) + f2 (ż2E - cos θ2 ż1E), the
      work rate of the applied inputs;
    * ``leak`` = ``root_moment`` + ``projected_momentum`` + ``mass_rate`` + ``tip_rotation``, the terms
      by which the model's equations are not conservative (the first three are what the boundary law
      (31)-(34) cancels):

      - ``root_moment`` = -(θ̇1 + θ̇2) EI2 u2''(0): the joint equations (9)-(10) leave out the moment
        link 2's root exerts on joint 2;
      - ``projected_momentum`` = ż1E sin θ2 θ̇2 (EI2 I1 + I2): the change of link 2's momentum,
        projected on link 1's tip, with θ2 (the b1, b2 terms of (18)-(19));
      - ``mass_rate`` = -½ (ȧ + μ̇) ż1E²: a(t) changes with θ2 (∂a/∂θ2), and with it the kinetic
        energy of link 1's tip (μ̇ is the grid's root half cell of link 2, docs/model.md §5);
      - ``tip_rotation`` = θ̇2 (Jm2 M1(L1) + Jt1 M2(L2))/(Jt1 + Jm2) with rotary tips, M the recorded
        ``tip_moment`` (Kelvin-Voigt part included): θ̇2 times the tip-moment terms of the joint
        equation (10), which vanish at free tips; the work rate they do on joint 2 is stored in no
        energy of the model;

    * ``dissipation`` (recorded, W): what the structural damping takes out (0 without damping);
    * ``disturbance`` (recorded ``disturbance_power``, W): what the disturbances put in (0 without).

    ``balance`` = E - E(0) - ∫ (power + leak - dissipation + disturbance) dt (trapezoid rule over the
    records): the integrator's error plus the quadrature's, O(Δt²) with the trapezoidal rule when
    every step is recorded.
    """

    t: np.ndarray
    E: np.ndarray
    power: np.ndarray
    root_moment: np.ndarray
    projected_momentum: np.ndarray
    mass_rate: np.ndarray
    tip_rotation: np.ndarray
    leak: np.ndarray
    balance: np.ndarray
    dissipation: np.ndarray
    disturbance: np.ndarray


def _cumulative_trapezoid(t: np.ndarray, f: np.ndarray) -> np.ndarray:
    return np.concatenate(([0.0], np.cumsum(0.5 * (f[1:] + f[:-1]) * np.diff(t))))


def _jump_times(cfg: Any) -> np.ndarray:
    """The times after 0 at which a configured disturbance jumps: a step's, a sine's or a noise's onset,
    a series' first and last points (as the core's DisturbanceCourse::breaks)."""
    d = cfg.disturbance
    out = []
    for ch in d.active():
        kind = getattr(d, f"{ch}_kind")
        if kind in ("step", "sine", "noise"):
            out.append(float(getattr(d, f"{ch}_time")))
        elif kind == "series":
            series = getattr(d, f"{ch}_series")
            out += [float(series[0][0]), float(series[-1][0])]
    return np.array([t for t in out if t > 0.0])


def _left_limits(res: Any, P: np.ndarray) -> np.ndarray:
    """P with, at a record where a disturbance jumps, its left limit in place of the recorded (right)
    value: the value the trapezoidal step that ends there uses (the core evaluates a step's end at the
    left limit of a jump), extrapolated linearly from the two records before it.  The interval that ends
    at the jump integrates P[start] and this left limit."""
    out = np.array(P, dtype=float)
    if res.config is None or len(res.t) < 3:
        return out
    t = np.asarray(res.t, dtype=float)
    for tj in _jump_times(res.config):
        j = int(np.searchsorted(t, tj - 1e-9 * res.config.time.dt))
        if 2 <= j < t.size and abs(t[j] - tj) <= 1e-9 * max(1.0, tj):
            out[j] = P[j - 1] + (P[j - 1] - P[j - 2]) * (t[j] - t[j - 1]) / (t[j - 1] - t[j - 2])
    return out


def _cumulative_with_jumps(t: np.ndarray, f: np.ndarray, f_end: np.ndarray) -> np.ndarray:
    """The trapezoid rule over intervals that start at f and end at f_end (f's left limits at jumps)."""
    return np.concatenate(([0.0], np.cumsum(0.5 * (f[:-1] + f_end[1:]) * np.diff(t))))


def energy(res: Results) -> EnergyBalance:
    """The energy balance of a run, from its recorded arrays (see :class:`EnergyBalance`).

    Valid for free and rotary tips and the step reference (``target.profile = "step"``, so that V's
    rates are the joint rates); refused otherwise, and where |cos θ2| < 1e-9 at a record (the integral
    states I = b / cos θ2 are not recoverable there).  Link 2's root moment is the recorded
    ``root_moment`` (Kelvin-Voigt part included); a run with ``plant.kv2 > 0`` that did not record it is
    refused, and so is a run with rotary tips that did not record ``tip_moment`` and ``tip_rotation_rate``.
    """
    if isinstance(res, SingleLinkResults):
        return _single_link_energy(res)
    if not isinstance(res, Results):
        raise TypeError(f"energy() takes a flexarm.Results, got {type(res).__name__}")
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
    curvature = get_plant().twin.curvature  # the plant's NumPy twin (imported on first use)

    if M0 is not None:
        root = -(dth1 + dth2) * M0[:, 1]                      # link 2's root moment, Kelvin-Voigt part included
    else:
        u2pp0 = np.array([curvature(u[1:], h2)[0] for u in res.u2])   # κ2_0, the twin's stencil
        root = -(dth1 + dth2) * p.EI2 * u2pp0
    I1, I2 = res.b[:, 0] / cos2, res.b[:, 1] / cos2       # (18)-(19)
    projected = z1 * sin2 * dth2 * (p.EI2 * I1 + I2)
    a_dot, mu_dot = _mass_rates(res)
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
    balance = (E - E[0] - _cumulative_trapezoid(res.t, power + leak - D)
               - _cumulative_with_jumps(res.t, P, _left_limits(res, P)))
    return EnergyBalance(t=res.t, E=E, power=power, root_moment=root, projected_momentum=projected,
                         mass_rate=mass, tip_rotation=tip, leak=leak, balance=balance, dissipation=D, disturbance=P)


# =====================================================================================================
# The single link (docs/plants.md): its energy is recorded, its balance has no leak
# =====================================================================================================
def _single_link_powers(res: SingleLinkResults, what: str) -> Tuple[np.ndarray, np.ndarray]:
    if res.config is None:
        raise ValueError(f"results.config is None: {what} needs the run's configuration")
    D = np.asarray(res.dissipation, dtype=float)
    P = np.asarray(res.disturbance_power, dtype=float)
    return D, P


def _single_link_energy(res: SingleLinkResults) -> EnergyBalance:
    """The single link's energy balance: E the recorded discrete energy, ``power`` = τ θ̇ + F ẏ(L) of the law's
    inputs, no leak (the plant's equations conserve E: docs/plants.md), ``dissipation`` and ``disturbance``
    recorded; ``balance`` = E - E(0) - ∫ (power - dissipation + disturbance) dt."""
    D, P = _single_link_powers(res, "energy()")
    power = res.tau * res.dtheta + res.f * res.tip_velocity
    zero = np.zeros_like(res.t)
    balance = (res.E - res.E[0] - _cumulative_trapezoid(res.t, power - D)
               - _cumulative_with_jumps(res.t, P, _left_limits(res, P)))
    return EnergyBalance(t=res.t, E=res.E, power=power, root_moment=zero, projected_momentum=zero,
                         mass_rate=zero, tip_rotation=zero, leak=zero, balance=balance, dissipation=D, disturbance=P)


def _single_link_lyapunov_rate(res: SingleLinkResults) -> LyapunovRate:
    """V = E + kp e²/2 of the single link against its rate (τ + kp e) θ̇ + F ẏ(L) - D + P_d, exact along
    the exact flow for a set-point (ė = θ̇); under the classical law (τ + kp e) θ̇ + F ẏ(L) = -kd θ̇² - ks ẏ(L)²."""
    cfg = res.config
    D, P = _single_link_powers(res, "lyapunov_rate()")
    if cfg.target.profile != "step":
        raise ValueError(f"target.profile = {cfg.target.profile!r} is not supported by lyapunov_rate(): expected "
                         "'step' (the rate of e is then the hub's rate)")
    e = res.theta - cfg.target.theta_d
    rate = (res.tau + cfg.controller.kp * e) * res.dtheta + res.f * res.tip_velocity - D + P
    dt = np.diff(res.t)
    dV = np.diff(res.V)
    mean_rate = 0.5 * (rate[1:] + rate[:-1]) + 0.5 * (_left_limits(res, P) - P)[1:]  # P's left limits at jumps
    mismatch = res.V - res.V[0] - np.concatenate(([0.0], np.cumsum(mean_rate * dt)))
    return LyapunovRate(t=res.t, V=res.V, rate=rate, t_mid=0.5 * (res.t[1:] + res.t[:-1]),
                        dV_dt=dV / dt, residual=dV / dt - mean_rate, mismatch=mismatch,
                        max_increase=float(np.max(dV)) if dV.size else 0.0)
