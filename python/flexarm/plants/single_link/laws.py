"""The NumPy twin of the single flexible link, part 2: its laws (cpp/src/plants/single_link/laws.cpp).

* ``"classical"``: the hub PD and tip velocity feedback, tau = -kp e - kd de, f = -ks ydot(L);
* ``"pd"``: the hub PD alone, f = 0;
* ``"adaptive"``: the hub PD and the mass-normalised tip damping f = -ka m_hat ydot(L), m_hat estimated
  from the tip balance (mt + rho h/2) ydot'(L) = EI w'''(L) + f filtered by lam / (s + lam).  State
  [vf, zf, m_hat]: vf the filtered tip velocity, phi = lam (ydot(L) - vf) the filtered acceleration, zf the
  filtered force (within control.f_max); m_hat' = -gamma phi ((m_hat + rho h/2) phi - zf) / (mu + phi^2),
  held in [m_min, m_max] by a smooth projection (the rate fades out over the last 2 % of the range);
* ``"none"``: all inputs zero (the generic open loop);
* ``"linear"``: the [linear] section's linear law (every plant's: flexarm.plants.linear_law).

Laws read the signals only (none of the single link's is an oracle); they return the inputs, the
estimate (recorded as m_hat; 0 for laws without one) and the rates of their state.
"""
from __future__ import annotations

from typing import NamedTuple, Tuple

import numpy as np

from .model import LAWS, Model, Signals

__all__ = ["Inputs", "LAWS", "law_inputs"]


class Inputs(NamedTuple):
    """What a law gives the plant: hub torque (N m), tip force (N), and its payload estimate (kg)."""

    tau: float
    f: float
    estimate: float = 0.0


def _classical(model: Model, s: Signals, tip: bool) -> Inputs:
    tau = -model.kp * s.e - model.kd * s.de
    return Inputs(tau, -model.ks * s.yL_dot if tip else 0.0, 0.0)


def _fade(s: float) -> float:
    """0 at s <= 0, 1 at s >= 1, the smoothstep s^2 (3 - 2 s) between (the core's fade)."""
    s = min(1.0, max(0.0, s))
    return s * s * (3.0 - 2.0 * s)


def _adaptive(model: Model, s: Signals, x: np.ndarray) -> Tuple[Inputs, np.ndarray]:
    m_hat = float(x[2])
    tau = -model.kp * s.e - model.kd * s.de
    f = -model.ka * m_hat * s.yL_dot
    f_acting = min(model.f_max, max(-model.f_max, f))  # the actuator's limit
    half_cell = 0.5 * model.rho * model.L / model.N     # the link's half cell on the tip node, known to the law
    phi = model.lam * (s.yL_dot - float(x[0]))
    dx = np.empty(3)
    dx[0] = phi
    dx[1] = model.lam * (model.EI * s.wpppL + f_acting - float(x[1]))
    rate = -model.gamma * phi * ((m_hat + half_cell) * phi - float(x[1])) / (model.mu + phi * phi)
    width = 0.02 * (model.m_max - model.m_min)   # the smooth projection onto [m_min, m_max]
    dx[2] = rate * (_fade((m_hat - model.m_min) / width) if rate < 0.0 else _fade((model.m_max - m_hat) / width))
    return Inputs(tau, f, m_hat), dx


def law_inputs(model: Model, s: Signals, x: np.ndarray) -> Tuple[Inputs, np.ndarray]:
    """The inputs of the configured law from the signals s (tracking errors included) and its state x,
    and the rates of that state."""
    if model.law == "classical":
        return _classical(model, s, True), np.zeros(0)
    if model.law == "pd":
        return _classical(model, s, False), np.zeros(0)
    if model.law == "adaptive":
        return _adaptive(model, s, x)
    if model.law == "none":
        return Inputs(0.0, 0.0, 0.0), np.zeros(0)
    if model.law == "linear":
        u, dx = model.linear.evaluate(s.measurements(), x)
        return Inputs(float(u[0]), float(u[1]), 0.0), dx
    raise ValueError(f"controller.kind: expected one of {LAWS}, got {model.law!r}")
