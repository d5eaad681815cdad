"""The NumPy twin of the two-link arm, part 2: the built-in control laws (docs/model.md §4).

Algebraic in the state; f2, then f1, then τ1, τ2: ``"rbf"`` (31)-(34) with the network (35)-(41),
``"boundary"``, ``"adaptive"``, ``"identifier"``, ``"pd"``, ``"none"``, ``"linear"``.  :data:`CONTROLLERS` is the
table of the laws by ``controller.kind``, in the core's registry order.
"""
from __future__ import annotations

import math
from typing import Callable, Dict

import numpy as np


from .model import BeamSignals, Inputs, Kinematics, Model, State, coupling_C, measurement_values


# =====================================================================================================
# 5. Controllers (docs/model.md §4): algebraic in the state; f2, then f1, then τ1, τ2
# =====================================================================================================
_NO_WEIGHTS = np.zeros(0)
_NO_WEIGHTS.setflags(write=False)


def rbf_phi(p: np.ndarray, centers: np.ndarray, sigma: np.ndarray) -> np.ndarray:
    """Gaussian activations Φ_j = exp(-|p - c_j|² / (2 σ_j²)), j = 0..K-1  (35)-(37)."""
    d = p - centers
    return np.exp(-np.einsum("ij,ij->i", d, d) / (2.0 * sigma * sigma))


def rbf_input(model: Model, st: State) -> np.ndarray:
    """Network input p = [e1, e2, ė1, ė2, u1(L1), u2(L2)]  (40)."""
    return np.array([st.theta1 - model.theta1d, st.theta2 - model.theta2d, st.dtheta1, st.dtheta2,
                     float(st.u1[-1]), float(st.u2[-1])])


def boundary_law(model: Model, st: State, sig: BeamSignals, kin: Kinematics, a_hat: float):
    """The boundary law (31)-(34) with the estimate â; returns (τ1, τ2, f1, f2)."""
    m = model
    e1, e2 = st.theta1 - m.theta1d, st.theta2 - m.theta2d
    c2 = math.cos(st.theta2)
    f2 = -m.k6 * kin.z2E_dot - m.EI2 / m.L2 * sig.u2pp_L                                   # (34)
    C = coupling_C(m, st, sig, f2)
    f1 = (-m.k5 * a_hat * kin.z1E_dot + C - m.EI1 / m.L1 * sig.u1pp_L                     # (33)
          + m.EI2 / m.L2 * sig.u2pp_L * c2 - m.EI2 * sig.u2ppp_0 * c2)
    tau1 = -m.k1 * e1 - m.k2 * st.dtheta1 + m.EI2 * sig.u2pp_0                             # (31)
    J = m.Jt1 + m.Jm2
    tau2 = (-m.k3 * e2 - m.k4 * st.dtheta2 - m.Jm2 * m.EI1 / J * sig.u1pp_L               # (32)
            - m.Jt1 * m.EI2 / J * sig.u2pp_L + m.Jt1 * m.L1 / J * f1 + m.EI2 * sig.u2pp_0)
    return tau1, tau2, f1, f2


def controller_rbf(model: Model, st: State, sig: BeamSignals, kin: Kinematics) -> Inputs:
    """Boundary law with â = Wᵀ Φ (37) and the adaptation Ẇ = (α (a - â) + β k5 ż1E²) Φ (41)."""
    phi = rbf_phi(rbf_input(model, st), model.centers, model.sigma)
    a_hat = float(st.W @ phi)                                                              # (37)
    tau1, tau2, f1, f2 = boundary_law(model, st, sig, kin, a_hat)
    dW = (model.alpha * (kin.a - a_hat) + model.beta * model.k5 * kin.z1E_dot ** 2) * phi  # (41)
    return Inputs(tau1, tau2, f1, f2, a_hat, dW)


def controller_boundary(model: Model, st: State, sig: BeamSignals, kin: Kinematics) -> Inputs:
    """Pure boundary control: fixed â = rho2 L2 sin²θ2 + m2_hat + mt_hat sin²θ2, no adaptation."""
    s = math.sin(st.theta2)
    a_hat = model.rho2 * model.L2 * s * s + model.m2_hat + model.mt_hat * s * s
    tau1, tau2, f1, f2 = boundary_law(model, st, sig, kin, a_hat)
    return Inputs(tau1, tau2, f1, f2, a_hat, _NO_WEIGHTS)


def _upper_projection(m: float, bound: float) -> float:
    """Smooth (C¹) factor 1 → 0 over the last 2 % below ``bound``: the projection of "adaptive"."""
    s = min(1.0, max(0.0, (bound - m) / (0.02 * bound)))
    return s * s * (3.0 - 2.0 * s)


def controller_adaptive(model: Model, st: State, sig: BeamSignals, kin: Kinematics) -> Inputs:
    """Boundary law with â = rho2 L2 sin²θ2 + m̂2 + m̂t sin²θ2 and the oracle-free gradient
    d m̂2/dt = γ k5 ż1E² g(m̂2), d m̂t/dt = γ k5 ż1E² sin²θ2 g(m̂t), g the upper projection
    (docs/model.md §4); with adapt = "payload" only m̂t moves."""
    m = model
    s2 = math.sin(st.theta2) ** 2
    m2_hat, mt_hat = (float(st.W[0]), float(st.W[1])) if m.adapt_both else (m.m2_hat, float(st.W[0]))
    a_hat = m.rho2 * m.L2 * s2 + m2_hat + mt_hat * s2
    tau1, tau2, f1, f2 = boundary_law(model, st, sig, kin, a_hat)
    drive = m.gamma * m.k5 * kin.z1E_dot ** 2
    rate_t = drive * s2 * _upper_projection(mt_hat, m.mt_max)
    dW = np.array([drive * _upper_projection(m2_hat, m.m2_max), rate_t] if m.adapt_both else [rate_t])
    return Inputs(tau1, tau2, f1, f2, a_hat, dW)


def _smooth_clamp(x: float, lo: float, hi: float) -> float:
    """C¹ clamp of x to [lo, hi], quadratic over ±2 % of the range at each end: the identifier's."""
    w = 0.02 * (hi - lo)
    if x <= lo - w:
        return lo
    if x < lo + w:
        return lo + (x - lo + w) ** 2 / (4.0 * w)
    if x <= hi - w:
        return x
    if x < hi + w:
        return hi - (hi + w - x) ** 2 / (4.0 * w)
    return hi


def controller_identifier(model: Model, st: State, sig: BeamSignals, kin: Kinematics) -> Inputs:
    """Boundary law with â = rho2 L2 sin²θ2 + m̂2 + m̂t sin²θ2, (m̂2, m̂t) identified by normalised
    least squares on the filtered tip-1 balance d/dt[(a + M + μ) ż1E] = EI1 u1'''(L1) + f1 - C
    (docs/model.md §4).  State: q_f (2), r_f, G, θ̂ (2), P/p0 (00, 01, 11)."""
    m, x = model, st.W
    c2 = math.cos(st.theta2)
    s2 = math.sin(st.theta2) ** 2
    v, lam = kin.z1E_dot, m.id_lambda
    m2_hat = _smooth_clamp(float(x[4]), m.m2_min, m.m2_max)
    mt_hat = _smooth_clamp(float(x[5]), 0.0, m.mt_max)
    a_hat = m.rho2 * m.L2 * s2 + m2_hat + mt_hat * s2
    tau1, tau2, f1, f2 = boundary_law(model, st, sig, kin, a_hat)
    F = m.EI1 * sig.u1ppp_L + f1 - coupling_C(m, st, sig, f2)
    a0 = m.rho2 * m.L2 * s2 + m.rho1 * m.h1 / 2.0 + 0.5 * m.rho2 * m.h2 * c2 * c2
    psi = np.array([v - x[0], s2 * v - x[1]])
    z = x[3] - (a0 * v - x[2])
    P = m.id_p0 * np.array([[x[6], x[7]], [x[7], x[8]]])          # the state holds P / p0
    Ppsi = P @ psi
    inv_n2 = 1.0 / (1.0 + float(psi @ Ppsi) / m.id_rate)
    eps = z - float(psi @ x[4:6])
    dP = m.id_forget * (np.eye(2) - P / m.id_p0) - np.outer(Ppsi, Ppsi) * inv_n2 / m.id_p0
    dx = np.array([lam * (v - x[0]), lam * (s2 * v - x[1]), lam * (a0 * v - x[2]), F - lam * x[3],
                   Ppsi[0] * eps * inv_n2, Ppsi[1] * eps * inv_n2, dP[0, 0], dP[0, 1], dP[1, 1]])
    return Inputs(tau1, tau2, f1, f2, a_hat, dx)


def controller_pd(model: Model, st: State, sig: BeamSignals, kin: Kinematics) -> Inputs:
    """Joint PD only: τ1 = -k1 e1 - k2 ė1, τ2 = -k3 e2 - k4 ė2, f1 = f2 = 0 (â reported as 0)."""
    tau1 = -model.k1 * (st.theta1 - model.theta1d) - model.k2 * st.dtheta1
    tau2 = -model.k3 * (st.theta2 - model.theta2d) - model.k4 * st.dtheta2
    return Inputs(tau1, tau2, 0.0, 0.0, 0.0, _NO_WEIGHTS)


def controller_none(model: Model, st: State, sig: BeamSignals, kin: Kinematics) -> Inputs:
    """No control: all inputs zero (â reported as 0)."""
    return Inputs(0.0, 0.0, 0.0, 0.0, 0.0, _NO_WEIGHTS)


def controller_linear(model: Model, st: State, sig: BeamSignals, kin: Kinematics) -> Inputs:
    """The [linear] section's law on the measurement vector (flexarm.plants.linear_law; â reported as 0)."""
    u, dx = model.linear.evaluate(measurement_values(model, st, sig, kin), st.W)
    return Inputs(float(u[0]), float(u[1]), float(u[2]), float(u[3]), 0.0, dx)


CONTROLLERS: Dict[str, Callable[[Model, State, BeamSignals, Kinematics], Inputs]] = {
    "rbf": controller_rbf,
    "boundary": controller_boundary,
    "adaptive": controller_adaptive,
    "identifier": controller_identifier,
    "pd": controller_pd,
    "none": controller_none,
    "linear": controller_linear,
}


#: The built-in laws, in the core's registry order (tests check it against flexarm._core.CONTROLLERS).
CONTROLLER_KINDS = tuple(CONTROLLERS)


def controller_inputs(model: Model, st: State, sig: BeamSignals, kin: Kinematics) -> Inputs:
    """The inputs (τ1, τ2, f1, f2), â and Ẇ of the configured controller."""
    return CONTROLLERS[model.kind](model, st, sig, kin)

