"""The Lyapunov function and the energy balance along a run (docs/model.md §7, (65)-(70); docs/plants.md).

* :func:`lyapunov_rate`, :class:`LyapunovRate` -- V along a run against its rate without network terms;
* :func:`energy`, :class:`EnergyBalance` -- the plant's energy, the input power and the model's
  non-conservative terms along a run.

What is the same for every plant lives here: the two results' types and the quadrature of the powers
(with the disturbances' jumps).  Each plant's own balance is its module ``Plant.analysis``
(``flexarm.plants.<kind>.analysis``), which this one calls.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, cast

import numpy as np

from ..plants import get_plant


# =====================================================================================================
# The results: V against its rate, and the energy balance
# =====================================================================================================
@dataclass(frozen=True)
class LyapunovRate:
    """V along a run compared with the rate (70) without its network terms.

    ``t``, ``V``, ``rate`` (at the records); ``dV_dt`` = (V_{n+1} - V_n)/(t_{n+1} - t_n) and
    ``residual`` = dV_dt - ½ (rate_n + rate_{n+1}) at the interval midpoints ``t_mid``;
    ``mismatch`` = V(t) - V(0) - ∫ rate dt (trapezoid rule, cumulative); ``max_increase`` is the
    largest V_{n+1} - V_n (negative when V decreases between every pair of records).  Through a payload
    change (``plant.mt_schedule``) V jumps by the kinetic energy the payload brings: ``residual`` and
    ``mismatch`` count it (as :attr:`EnergyBalance.payload_changes`), ``max_increase`` does not.
    """

    t: np.ndarray
    V: np.ndarray
    rate: np.ndarray
    t_mid: np.ndarray
    dV_dt: np.ndarray
    residual: np.ndarray
    mismatch: np.ndarray
    max_increase: float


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
    * ``disturbance`` (recorded ``disturbance_power``, W): what the disturbances put in (0 without);
    * ``payload_changes`` (J, cumulative): the kinetic energy the payload's changes (``plant.mt_schedule``)
      bring in or take out: a change of Δm at t adds ½ Δm v² of the payload's velocity v at the first
      record at or after t (the state does not jump: the payload is taken on or let go at the tip's own
      velocity, docs/model.md §3); 0 without a schedule.

    ``balance`` = E - E(0) - ∫ (power + leak - dissipation + disturbance) dt - payload_changes
    (trapezoid rule over the records): the integrator's error plus the quadrature's, O(Δt²) with the
    trapezoidal rule when every step is recorded (and a record falls at every payload change).
    """

    t: np.ndarray
    E: np.ndarray
    power: np.ndarray
    root_moment: np.ndarray
    projected_momentum: np.ndarray
    mass_rate: np.ndarray
    leak: np.ndarray
    balance: np.ndarray
    dissipation: np.ndarray
    disturbance: np.ndarray
    #: (later additions, last and optional: zeros of t's shape when not given)
    tip_rotation: np.ndarray = cast(Any, None)
    payload_changes: np.ndarray = cast(Any, None)

    def __post_init__(self) -> None:
        for name in ("tip_rotation", "payload_changes"):
            if getattr(self, name) is None:
                object.__setattr__(self, name, np.zeros_like(np.asarray(self.t, dtype=float)))



# =====================================================================================================
# The quadrature every plant's balance shares
# =====================================================================================================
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


def _payload_changes(res: Any, half_v2: np.ndarray) -> np.ndarray:
    """The energy the payload's changes bring, cumulated over the records: a change to m at t_c adds
    (m - m_before) ½ v² at t_c from the first record k at or after t_c on (``half_v2``: ½ v² of the
    payload at each record, as the plant's kinetic energy counts it; interpolated to t_c between two
    records).  A change at or before the first record is already in its energy: it adds nothing."""
    t = np.asarray(res.t, dtype=float)
    out = np.zeros_like(t)
    before = float(res.config.plant.mt)
    for t_change, m in res.config.plant.mt_schedule:
        k = int(np.searchsorted(t, t_change * (1.0 - 1e-12)))
        if 0 < k < out.size:
            out[k:] += (m - before) * float(np.interp(t_change, t[k - 1:k + 1], half_v2[k - 1:k + 1]))
        before = m
    return out


def _cumulative_with_jumps(t: np.ndarray, f: np.ndarray, f_end: np.ndarray) -> np.ndarray:
    """The trapezoid rule over intervals that start at f and end at f_end (f's left limits at jumps)."""
    return np.concatenate(([0.0], np.cumsum(0.5 * (f[:-1] + f_end[1:]) * np.diff(t))))



# =====================================================================================================
# Through the plant
# =====================================================================================================
def _plant_analysis(res: Any, what: str) -> Any:
    """The analysis module of the plant of a run's results (refused for anything else)."""
    if not hasattr(res, "recorded") or not hasattr(res, "PLANT"):
        raise TypeError(f"{what} takes a flexarm.Results, got {type(res).__name__}")
    if res.config is None:
        raise ValueError(f"results.config is None: {what} needs the run's configuration")
    return get_plant(res.config.kind).analysis


def energy(res: Any) -> EnergyBalance:
    """The energy balance of a run, from its recorded arrays (see :class:`EnergyBalance`): the plant's own
    (the two-link arm: ``flexarm.plants.two_link.analysis.energy``; the single link's in its folder)."""
    return _plant_analysis(res, "energy()").energy(res)


def lyapunov_rate(res: Any) -> LyapunovRate:
    """The recorded V of a run against its rate without network terms (see :class:`LyapunovRate`): the
    plant's own (``flexarm.plants.<kind>.analysis.lyapunov_rate``)."""
    return _plant_analysis(res, "lyapunov_rate()").lyapunov_rate(res)
