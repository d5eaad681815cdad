"""The NumPy twin of the single flexible link, part 3: the plant's equations, its power balance, the
fixed-step integrators and the records (cpp/src/plants/single_link/plant.cpp, cpp/src/system.cpp,
cpp/src/integrators/{explicit,trapezoidal}.cpp, cpp/src/simulator.cpp).

The equations, on the grid of :mod:`.model` (lumped masses rho h inside, rho h / 2 at the tip; the
moments M_j = EI (kappa_j + kv d(kappa_j)/dt)):

    hub:       Jh theta''  = M_0 + tau
    interior:  w_j''       = -EI/(rho h^2) (m_{j+1} - 2 m_j + m_{j-1}) - x_j theta'' - cv/rho ydot_j + q s_j / rho
    tip:       (mt + rho h/2) y''(L) = EI w'''(L) + f - cv h/2 ydot(L) + q h/2 s_N,   w_N'' = y''(L) - L theta''
    rotary:    Jt (theta'' + psi'') = -M_N

with m_j = M_j / EI, w'''(L) = (m_N - m_{N-1}) / h, ydot_j = x_j theta' + w_j', s_j the load's shape,
tau and f the law's inputs plus the disturbances on those channels, q the load along the link.  These
are Lagrange's equations of the discrete energy E (:func:`~.model.energy`) with the Rayleigh dissipation
of the damping, so along a solution

    dE/dt = (tau theta' + f ydot(L)) - dissipation + disturbance power (the law's share in the first term).

Everything is in SI units; only NumPy and the standard library, never the compiled module.
"""
from __future__ import annotations

import math
from typing import Dict, Optional

import numpy as np

from ...errors import NumericalInstabilityError
from ..two_link.model import jump_at, jump_sides, refuse_break_inside
from .laws import Inputs, law_inputs
from .model import (BLOWUP_LIMIT, Model, Signals, build_model, curvature_rate, energy, initial_state, loads,
                    node_velocities, payload_at, signals, state_layout)

__all__ = ["EPS", "RECORDS", "Model", "accelerations", "build_model", "dissipation", "disturbance_power", "energy",
           "evaluate", "explicit_step", "initial_state", "inputs", "jacobian", "lyapunov", "measurements",
           "payload_at", "record_row", "rhs", "run", "signals", "state_layout", "Trapezoidal"]

EPS = float(np.finfo(float).eps)
#: The record fields, in the core's order (cpp/src/plants/single_link/plant.cpp, schema().records).
RECORDS = ("t", "theta", "dtheta", "w", "tip", "tip_velocity", "tau", "f", "payload", "E", "m_hat", "W", "V",
           "dissipation", "disturbance_power")


# =====================================================================================================
# The right-hand side
# =====================================================================================================
def accelerations(model: Model, y: np.ndarray, s: Signals, law: Inputs, t: float) -> np.ndarray:
    """The accelerations of q = [theta, w_1..w_N, (psi)] under the law's inputs and the disturbances at t."""
    N, npos, h, EI, rho = model.N, model.npos, model.h, model.EI, model.rho
    d_tau, d_f, q = loads(model, t) if model.disturbed else (0.0, 0.0, 0.0)
    tau, F = law.tau + d_tau, law.f + d_f
    v = y[npos:2 * npos]
    k, x = s.kappa, model.x
    acc = np.empty(npos)
    ddth = (EI * s.wpp0 + tau) / model.Jh
    acc[0] = ddth
    c = EI / (rho * h * h)
    a = -c * (k[2:N + 1] - 2.0 * k[1:N] + k[0:N - 1]) - x[1:N] * ddth
    g = model.cv / rho
    if g != 0.0:
        a -= g * (x[1:N] * v[0] + v[1:N])
    if q != 0.0:
        a += q * model.shape[1:N] / rho
    acc[1:N] = a
    yL_ddot = (EI * s.wpppL + F - 0.5 * model.cv * h * s.yL_dot + 0.5 * q * h * model.shape[N]) / \
        (s.mt + 0.5 * rho * h)
    acc[N] = yL_ddot - model.L * ddth
    if model.rotary:
        acc[model.psi] = -EI * k[N] / model.Jt - ddth
    return acc


def evaluate(model: Model, y: np.ndarray, t: float, mt: Optional[float] = None):
    """(F(t, y), the signals, the law's inputs) with the payload mt (default: the payload at t)."""
    y = np.asarray(y, dtype=float)
    npos = model.npos
    s = signals(model, y, t, mt)
    law, dx = law_inputs(model, s, y[2 * npos:])
    F = np.empty(model.n_state)
    F[:npos] = y[npos:2 * npos]
    F[npos:2 * npos] = accelerations(model, y, s, law, t)
    F[2 * npos:] = dx
    return F, s, law


def rhs(model: Model, y: np.ndarray, t: float = 0.0, mt: Optional[float] = None) -> np.ndarray:
    """y' = F(t, y): the rates, the accelerations and the law's state rates (payload mt, default: at t)."""
    return evaluate(model, y, t, mt)[0]


def inputs(model: Model, y: np.ndarray, t: float = 0.0, mt: Optional[float] = None) -> Inputs:
    """The law's inputs (tau, f, estimate) at (t, y), no disturbance included."""
    return evaluate(model, y, t, mt)[2]


def measurements(model: Model, y: np.ndarray, t: float = 0.0) -> np.ndarray:
    """The published measurements [theta, dtheta, e, de, wL, yL_dot, wpp0, wppL, wpppL] at (t, y)."""
    return signals(model, np.asarray(y, dtype=float), t).measurements()


def lyapunov(model: Model, y: np.ndarray, t: float = 0.0, mt: Optional[float] = None) -> float:
    """V = E + kp e^2 / 2: the discrete energy and the hub PD's spring on the tracking error at t."""
    s = signals(model, np.asarray(y, dtype=float), t, mt)
    return energy(model, y, s.mt) + 0.5 * model.kp * s.e * s.e


def dissipation(model: Model, y: np.ndarray) -> float:
    """The power the structural damping takes out of E (W, >= 0):
    kv EI sum_j w_j (d kappa_j/dt)^2 + cv sum_j w_j ydot_j^2 (trapezoid weights w_j); 0 undamped."""
    if not model.damped:
        return 0.0
    y = np.asarray(y, dtype=float)
    out = 0.0
    if model.kv != 0.0:
        kt = curvature_rate(model, y)
        out += model.kv * model.EI * float(np.sum(model.weights * kt * kt))
    if model.cv != 0.0:
        yd = node_velocities(model, y)
        out += model.cv * float(np.sum(model.weights * yd * yd))
    return out


def disturbance_power(model: Model, y: np.ndarray, t: float = 0.0) -> float:
    """The power the disturbances at t put into E (W): tau_d dtheta + f_d ydot(L) + q sum_j w_j s_j ydot_j;
    0 without any active channel."""
    if not model.disturbed:
        return 0.0
    y = np.asarray(y, dtype=float)
    npos = model.npos
    d_tau, d_f, q = loads(model, t)
    v = y[npos:2 * npos]
    P = d_tau * float(v[0]) + d_f * (model.L * float(v[0]) + float(v[model.N]))
    if q != 0.0:
        P += q * float(np.sum(model.weights * model.shape * node_velocities(model, y)))
    return P


def jacobian(model: Model, y: np.ndarray, t: float = 0.0, mt: Optional[float] = None,
             F0: Optional[np.ndarray] = None) -> np.ndarray:
    """Dense forward-difference Jacobian of F at (t, y); column i steps by sqrt(eps) max(1, |y_i|)."""
    y = np.asarray(y, dtype=float)
    f0 = rhs(model, y, t, mt) if F0 is None else F0
    J = np.empty((f0.size, y.size))
    yp = y.copy()
    for i in range(y.size):
        d = math.sqrt(EPS) * max(1.0, abs(float(y[i])))
        yp[i] = y[i] + d
        J[:, i] = (rhs(model, yp, t, mt) - f0) / d
        yp[i] = y[i]
    return J


# =====================================================================================================
# Integrators (fixed step); within a step the payload is that of its interval, payload_at(t + dt/2)
# =====================================================================================================
def _check(model: Model, y: np.ndarray, t: float, step: int) -> None:
    bad = ~(np.abs(y) <= BLOWUP_LIMIT)
    if bad.any():
        i = int(np.argmax(bad))
        raise NumericalInstabilityError(f"state exploded at t = {t:.6g} s (step {step}): component {i} = {y[i]}",
                                        time=t, step=step, component=str(i), value=float(y[i]))


def explicit_step(model: Model, y: np.ndarray, t: float, dt: float) -> None:
    """Symplectic Euler, in place: rates with the accelerations at y_n, then positions with the new rates,
    the law's state by forward Euler (as cpp/src/integrators/explicit.cpp)."""
    npos = model.npos
    F = rhs(model, y, t, payload_at(model, t + 0.5 * dt))
    y[npos:2 * npos] += dt * F[npos:2 * npos]
    y[:npos] += dt * y[npos:2 * npos]
    y[2 * npos:] += dt * F[2 * npos:]


class Trapezoidal:
    """The trapezoidal rule y+ = y + dt/2 (F(t, y) + F(t + dt, y+)), both with the step's payload, solved to
    round-off: a simplified Newton iteration with A = I - dt/2 J (J the forward-difference Jacobian, kept
    while it contracts fast and the payload stays), from the linearly implicit Euler predictor, until the
    correction stops shrinking (the round-off floor).  The core stops at its time.newton_tol; what
    separates the two is at most that tolerance per step.  F(t + dt, y+) serves as the next step's F_n."""

    def __init__(self, model: Model, dt: float) -> None:
        self.model, self.dt = model, dt
        self._A_inv: Optional[np.ndarray] = None
        self._mt_of_A = math.nan
        self._cache: Optional[tuple] = None  # (y, mt, F(t + dt, y))
        self.iterations = 0
        self.jacobian_updates = 0

    def _refresh(self, y: np.ndarray, t: float, mt: float, F_n: np.ndarray) -> None:
        J = jacobian(self.model, y, t, mt, F_n)
        self._A_inv = np.linalg.inv(np.eye(y.size) - 0.5 * self.dt * J)
        self._mt_of_A = mt
        self.jacobian_updates += 1

    def step(self, y: np.ndarray, t: float, step: int = 0) -> None:
        model, dt = self.model, self.dt
        mt = payload_at(model, t + 0.5 * dt)
        c = self._cache
        if c is not None and c[1] == mt and np.array_equal(c[0], y):
            F_n = c[2]
        else:
            F_n = rhs(model, y, t, mt)
        if self._A_inv is None or self._mt_of_A != mt:
            self._refresh(y, t, mt, F_n)
        for attempt in range(2):
            assert self._A_inv is not None
            y0 = y.copy()
            yk = y0 + self._A_inv @ (dt * F_n)
            prev, converged = math.inf, False
            for k in range(1, 61):
                G = yk - y0 - 0.5 * dt * (F_n + rhs(model, yk, t + dt, mt))
                delta = self._A_inv @ G
                yk -= delta
                self.iterations += 1
                dn = float(np.max(np.abs(delta)))
                if not math.isfinite(dn):
                    break
                floor = 4.0 * EPS * (1.0 + float(np.max(np.abs(yk))))
                if dn <= floor or (k >= 3 and dn >= 0.5 * prev and dn <= 1e3 * floor):
                    converged = True  # at the round-off floor
                    break
                if k >= 2 and dn >= 0.9 * prev:
                    break  # no contraction: refresh J
                prev = dn
            if converged:
                y[:] = yk
                self._cache = (y.copy(), mt, rhs(model, y, t + dt, mt))
                if k > 6:
                    self._A_inv = None  # slow: a fresh J at the next step
                return
            self._refresh(y0, t, mt, F_n)
        raise NumericalInstabilityError(f"trapezoidal Newton iteration did not converge in the step from t = {t:.6g} s",
                                        time=t, step=step, component="newton", value=math.nan)


# =====================================================================================================
# Records and runs (cpp/src/simulator.cpp: record_row, advance)
# =====================================================================================================
def record_row(model: Model, y: np.ndarray, t: float) -> Dict[str, object]:
    """One record row at (t, y), the payload at t: the core's record fields (the law's inputs, without the
    disturbances, as tau and f)."""
    F, s, law = evaluate(model, y, t)
    npos, N = model.npos, model.N
    w = np.zeros(N + 1)
    w[1:] = y[1:1 + N]
    E = energy(model, y, s.mt)
    return {"t": t, "theta": s.theta, "dtheta": s.dtheta, "w": w, "tip": s.wL, "tip_velocity": s.yL_dot,
            "tau": law.tau, "f": law.f, "payload": s.mt, "E": E, "m_hat": law.estimate, "W": y[2 * npos:].copy(),
            "V": E + 0.5 * model.kp * s.e * s.e, "dissipation": dissipation(model, y),
            "disturbance_power": disturbance_power(model, y, t)}


def run(model: Model, duration: Optional[float] = None, integrator: Optional[str] = None,
        y0: Optional[np.ndarray] = None) -> Dict[str, np.ndarray]:
    """A run from t = 0 of ``duration`` (default: time.duration) with the fixed-step ``integrator``
    ("trapezoidal" or "explicit"; default: time.integrator), from y0 (default: the initial state).
    Returns the records as the core's ``Simulator.run``: a dict of arrays (one row per record_every, the
    first at t = 0), scalar fields of shape (rows,), w (rows, N + 1), W (rows, nc).  Continuous control
    only (control.period = 0): the sampled-data layer is not part of the twin."""
    kind = integrator or model.integrator
    if kind not in ("trapezoidal", "explicit"):
        raise ValueError(f"integrator: the twin steps 'trapezoidal' or 'explicit', got {kind!r}")
    if model.sampled:
        raise ValueError("control.period > 0: the twin's runs are under continuous control only")
    dt = model.dt
    duration = model.duration if duration is None else float(duration)
    n = int(math.ceil(duration / dt - 1e-9))
    stride = int(math.floor(model.record_every / dt + 0.5))
    y = initial_state(model) if y0 is None else np.array(y0, dtype=float)
    trap = Trapezoidal(model, dt) if kind == "trapezoidal" else None
    rows = [record_row(model, y, 0.0)]
    for k in range(n):
        t = k * dt
        refuse_break_inside(model, t, dt)
        with jump_sides(t, t + dt, dt):  # at a jump: the left limit at the step's end, the right at its start
            if trap is not None:
                trap.step(y, t, k)
            else:
                explicit_step(model, y, t, dt)
        if trap is not None and jump_at(model, t + dt, dt):
            trap._cache = None  # F at the end was a jump's left limit: the next step starts from its right
        _check(model, y, (k + 1) * dt, k + 1)
        if (k + 1) % stride == 0:
            rows.append(record_row(model, y, (k + 1) * dt))
    out: Dict[str, np.ndarray] = {}
    for name in RECORDS:
        vals = [r[name] for r in rows]
        if name == "W":
            out[name] = np.array(vals, dtype=float).reshape(len(rows), model.nc)
        else:
            out[name] = np.array(vals, dtype=float)
    return out
