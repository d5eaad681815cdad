"""The NumPy twin of the two-link arm, part 3: the plant's equations (docs/model.md §1, §3, §5, §7).

:func:`build_model` (the :class:`Model` of a configuration), the plant accelerations (7)-(10), (12),
(15) with half-cell tips, the right-hand side ẏ = F(y), the measurements, the Lyapunov function
(65)-(68) without its network terms and the power balance, and :func:`closed_loop_accelerations`, the
paper's closed loop (44)-(50) evaluated directly, so that a test can show that plant + controller equals
the closed loop.
"""
from __future__ import annotations

import math
from typing import Any, Dict, Optional, Tuple

import numpy as np


from ..linear_law import LinearLaw
from .laws import CONTROLLER_KINDS, controller_inputs
from .model import (TIP_MOMENTS, BeamSignals, Inputs, Kinematics, Model, State, _derived, _disturbance_channels,
                    MEASUREMENTS, _lumped_mass_weights, _trapezoid_weights, beam_signals, coupling_C, curvature,
                    kinematics, loads, measurement_values, unpack_state)


def build_model(cfg: Any) -> Model:
    """Build the immutable :class:`Model` of a configuration (validated for what the twin relies on)."""
    p, c = cfg.plant, cfg.controller
    if c.kind not in CONTROLLER_KINDS:
        raise ValueError(f"controller.kind: expected one of {CONTROLLER_KINDS}, got {c.kind!r}")
    if p.tip_moment not in TIP_MOMENTS:
        raise ValueError(f"plant.tip_moment: expected one of {TIP_MOMENTS}, got {p.tip_moment!r}")
    N1, N2 = int(_derived(cfg, "N1")), int(_derived(cfg, "N2"))
    h1, h2 = float(_derived(cfg, "h1")), float(_derived(cfg, "h2"))
    if N1 < 1 or N2 < 1:
        raise ValueError(f"grid.dx: expected at least one cell per link, got N1 = {N1}, N2 = {N2}")
    rotary = p.tip_moment == "rotary"
    sigma = np.asarray(c.sigma, dtype=float).reshape(-1)
    centers = np.asarray(c.centers, dtype=float)
    W0 = np.asarray(c.W0, dtype=float).reshape(-1)
    n_neurons = W0.size
    if centers.shape != (n_neurons, 6) or sigma.shape != (n_neurons,):
        raise ValueError(f"controller: expected centers of shape ({n_neurons}, 6) and sigma of shape "
                         f"({n_neurons},), got {centers.shape} and {sigma.shape}")
    adapt_both = getattr(c, "adapt", "both") == "both"
    linear: Optional[LinearLaw] = None
    if c.kind == "linear":
        section: Any = getattr(cfg, "linear", None)
        section = section.to_dict() if hasattr(section, "to_dict") else dict(section or {})
        linear = LinearLaw.from_section(section, MEASUREMENTS, 4)
    if c.kind == "rbf":
        x0 = W0
    elif linear is not None:
        x0 = linear.x0
    elif c.kind == "adaptive":
        x0 = np.array([c.m2_hat, c.mt_hat] if adapt_both else [c.mt_hat], dtype=float)
    elif c.kind == "identifier":
        x0 = np.array([0.0, 0.0, 0.0, 0.0, c.m2_hat, c.mt_hat, 1.0, 0.0, 1.0], dtype=float)
    else:
        x0 = np.zeros(0)
    K = x0.size
    d = getattr(cfg, "disturbance", None)

    def shape(name: str, N: int) -> np.ndarray:   # linear between the [x/L, factor] pairs, ends held
        pairs = getattr(d, name, ()) if d is not None else ()
        if not pairs:
            return np.ones(N + 1)
        return np.interp(np.arange(N + 1) / N, [q[0] for q in pairs], [q[1] for q in pairs])

    shape1, shape2 = shape("q1_shape", N1), shape("q2_shape", N2)
    loaded2 = float(p.L2) - h2 / 2.0
    q2_shape: Tuple[Any, ...] = tuple(getattr(d, "q2_shape", ())) if d is not None else ()
    if q2_shape:
        loaded2 = float((_lumped_mass_weights(N2, h2) * shape2)[1:].sum())  # nodes 1..N
    npos = 2 + N1 + N2 + (2 if rotary else 0)
    n_state = 2 * npos + 2 + K
    return Model(
        L1=float(p.L1), L2=float(p.L2), EI1=float(p.EI1), EI2=float(p.EI2),
        rho1=float(p.rho1), rho2=float(p.rho2), Jm1=float(p.Jm1), Jm2=float(p.Jm2),
        Jt1=float(p.Jt1), Jt2=float(p.Jt2), m2=float(p.m2), mt=float(p.mt), rotary=rotary,
        kv1=float(getattr(p, "kv1", 0.0)), kv2=float(getattr(p, "kv2", 0.0)),
        cv1=float(getattr(p, "cv1", 0.0)), cv2=float(getattr(p, "cv2", 0.0)),
        mt_schedule=tuple((float(t), float(v)) for t, v in getattr(p, "mt_schedule", ())),
        disturbance=_disturbance_channels(cfg),
        theta1d=float(cfg.target.theta1d), theta2d=float(cfg.target.theta2d),
        kind=c.kind, k1=float(c.k1), k2=float(c.k2), k3=float(c.k3), k4=float(c.k4),
        k5=float(c.k5), k6=float(c.k6), alpha=float(c.alpha), beta=float(c.beta),
        sigma=sigma, centers=centers, W0=W0, m2_hat=float(c.m2_hat), mt_hat=float(c.mt_hat),
        gamma=float(getattr(c, "gamma", 0.0)), m2_max=float(getattr(c, "m2_max", 1.0)),
        mt_max=float(c.mt_max), adapt_both=adapt_both, m2_min=float(c.m2_min),
        id_lambda=float(getattr(c, "id_lambda", 0.2)), id_p0=float(getattr(c, "id_p0", 1e5)),
        id_forget=float(getattr(c, "id_forget", 0.0)), id_rate=float(getattr(c, "id_rate", 200.0)),
        x0=x0, K=K, linear=linear,
        N1=N1, N2=N2, h1=h1, h2=h2, x1=h1 * np.arange(N1 + 1), x2=h2 * np.arange(N2 + 1),
        shape1=shape1, shape2=shape2, loaded2=loaded2,
        npos=npos, n_state=n_state)


# =====================================================================================================
# 6. Plant accelerations and right-hand side (docs/model.md §3, §5)
# =====================================================================================================
def plant_accelerations(model: Model, st: State, sig: BeamSignals, kin: Kinematics, inp: Inputs,
                        load: Optional[Dict[str, float]] = None):
    """Open-loop accelerations for given inputs (and disturbances ``load``, from :func:`loads`);
    returns (acc (npos,), İ1, İ2).

    acc is laid out like the positions: [θ̈1, θ̈2, ü1[1..N1], ü2[1..N2], (ψ̈1, ψ̈2)].
    """
    m = model
    N1, N2 = m.N1, m.N2
    acc = np.empty(m.npos)
    c2, s2 = math.cos(st.theta2), math.sin(st.theta2)
    law_f2 = inp.f2
    q1 = q2 = D2 = 0.0
    loaded = m.loaded2             # link 2's nodes 1..N (its root half cell rides on link 1's tip)
    if load is not None:  # what acts is the law's inputs plus the disturbances, which no law sees
        inp = inp._replace(tau1=inp.tau1 + load["tau1"], tau2=inp.tau2 + load["tau2"], f1=inp.f1 + load["f1"],
                           f2=inp.f2 + load["f2"])
        q1, q2 = load["q1"], load["q2"]
        D2 = load["f2_integral"] + load["q2_integral"] * loaded   # link 2's momentum: EI2 I1 + I2 + D2
    # joints (9), (10)
    dd1 = (m.EI1 * sig.u1pp_0 + inp.tau1) / m.Jm1                                            # (9)
    dd2 = ((m.Jm2 * m.EI1 * sig.u1pp_L + m.Jt1 * m.EI2 * sig.u2pp_L - m.Jt1 * m.L1 * inp.f1   # (10)
            + (m.Jt1 + m.Jm2) * inp.tau2) / (m.Jt1 * m.Jm2))
    acc[0] = dd1
    acc[1] = dd2
    # link-1 tip, shear balance on the half cell (12)
    C = coupling_C(m, st, sig, inp.f2) + c2 * q2 * loaded - s2 * st.dtheta2 * D2
    # link 2's root half cell rides on link 1's tip: mass mu = rho2 h2/2 cos²θ2 (docs/model.md §5)
    mu, mu_dot = root_half_cell(m, st)
    # viscous damping on the absolute transverse velocities: link 1's tip half cell and link 2's root
    # half cell (projected as its mass), the interior nodes, link 2's tip half cell (docs/model.md §3)
    drag1 = ((m.cv1 * m.h1 / 2.0 + m.cv2 * m.h2 / 2.0 * c2 * c2) * kin.z1E_dot
             - q1 * m.h1 / 2.0 * m.shape1[N1] - q2 * m.h2 / 2.0 * m.shape2[0] * c2)   # and the loads on the two half cells
    z1E_ddot = ((m.EI1 * sig.u1ppp_L + inp.f1 - C - (kin.a_dot + mu_dot) * kin.z1E_dot - drag1)  # (12)
                / (kin.a + m.rho1 * m.h1 / 2.0 + mu))
    # link 1 (7): interior nodes, then the tip
    acc[2:1 + N1] = -sig.S1 / m.rho1 - m.x1[1:N1] * dd1                                      # (7)
    if m.cv1:
        acc[2:1 + N1] -= m.cv1 / m.rho1 * (m.x1[1:N1] * st.dtheta1 + st.v1[:N1 - 1])
    if q1:
        acc[2:1 + N1] += q1 * m.shape1[1:N1] / m.rho1
    acc[1 + N1] = z1E_ddot - m.L1 * dd1
    # link 2 (8): transverse acceleration of its root, interior nodes, tip (15)
    G3 = z1E_ddot * c2 - kin.z1E_dot * st.dtheta2 * s2
    dd12 = dd1 + dd2
    acc[2 + N1:1 + N1 + N2] = -sig.S2 / m.rho2 - m.x2[1:N2] * dd12 - G3                       # (8)
    if m.cv2:
        acc[2 + N1:1 + N1 + N2] -= m.cv2 / m.rho2 * (m.x2[1:N2] * (st.dtheta1 + st.dtheta2) + st.v2[:N2 - 1]
                                                     + kin.z1E_dot * c2)
    if q2:
        acc[2 + N1:1 + N1 + N2] += q2 * m.shape2[1:N2] / m.rho2
    z2E_ddot = ((m.EI2 * sig.u2ppp_L + inp.f2 - m.cv2 * m.h2 / 2.0 * kin.z2E_dot + q2 * m.h2 / 2.0 * m.shape2[N2])   # (15)
                / (m.mt + m.rho2 * m.h2 / 2.0))
    acc[1 + N1 + N2] = z2E_ddot - m.L2 * dd12 - G3
    # rotary tips (docs/model.md §3): Jt1 (θ̈1 + ψ̈1) = -M1_N, Jt2 (θ̈1 + θ̈2 + ψ̈2) = -M2_N
    if m.rotary:
        acc[2 + N1 + N2] = -float(sig.M1[N1]) / m.Jt1 - dd1
        acc[3 + N1 + N2] = -float(sig.M2[N2]) / m.Jt2 - dd12
    return acc, sig.u2ppp_0, law_f2


def evaluate(model: Model, y: np.ndarray):
    """All intermediate stages at a state: (State, BeamSignals, Kinematics, Inputs)."""
    st = unpack_state(model, y)
    sig = beam_signals(model, st)
    kin = kinematics(model, st)
    inp = controller_inputs(model, st, sig, kin)
    return st, sig, kin, inp


def rhs(model: Model, y: np.ndarray, t: float = 0.0) -> np.ndarray:
    """ẏ = F(t, y) = [rates, accelerations, İ1 = u2'''(0), İ2 = f2, Ẇ] (a new array); t matters only
    for the disturbances."""
    st, sig, kin, inp = evaluate(model, y)
    acc, dI1, dI2 = plant_accelerations(model, st, sig, kin, inp, loads(model, t) if model.disturbance else None)
    npos = model.npos
    ydot = np.empty(model.n_state)
    ydot[:npos] = y[npos:2 * npos]
    ydot[npos:2 * npos] = acc
    ydot[2 * npos] = dI1
    ydot[2 * npos + 1] = dI2
    if model.K:
        ydot[2 * npos + 2:] = inp.dW
    return ydot


def inputs(model: Model, y: np.ndarray) -> Dict[str, float]:
    """Controller inputs and signals at a state: tau1, tau2, f1, f2, a, a_hat, z1E_dot, z2E_dot."""
    _, _, kin, inp = evaluate(model, y)
    return dict(tau1=inp.tau1, tau2=inp.tau2, f1=inp.f1, f2=inp.f2, a=kin.a, a_hat=inp.a_hat,
                z1E_dot=kin.z1E_dot, z2E_dot=kin.z2E_dot)


def measurements(model: Model, y: np.ndarray) -> np.ndarray:
    """The measurement vector of :data:`MEASUREMENTS` at a state (step reference: ė = θ̇)."""
    st = unpack_state(model, y)
    return measurement_values(model, st, beam_signals(model, st), kinematics(model, st))


# =====================================================================================================
# 7. Lyapunov function (65)-(68) without its network terms (docs/model.md §7)
# =====================================================================================================

def root_half_cell(model: Model, st: State):
    """μ = rho2 h2/2 cos²θ2 and μ̇: the part of link 2's root half cell that link 1's tip carries across
    its own direction (the cell moves across link 2 at ż1E cos θ2; docs/model.md §5)."""
    c, s = math.cos(st.theta2), math.sin(st.theta2)
    return 0.5 * model.rho2 * model.h2 * c * c, -model.rho2 * model.h2 * c * s * st.dtheta2


def lyapunov(model: Model, y: np.ndarray) -> float:
    """V = V1 + V2 + ½ k1 e1² + ½ k3 e2² on the grid (trapezoid rule over nodes 0..N)."""
    m = model
    st = unpack_state(m, y)
    sig = beam_signals(m, st)
    kin = kinematics(m, st)
    w1, w2 = _trapezoid_weights(m.N1, m.h1), _trapezoid_weights(m.N2, m.h2)     # strain energy
    k1, k2 = _lumped_mass_weights(m.N1, m.h1), _lumped_mass_weights(m.N2, m.h2)  # kinetic energy
    zd1 = m.x1 * st.dtheta1                                                 # ż1(x_j), v1_0 = 0
    zd1[1:] += st.v1
    zd2 = m.x2 * (st.dtheta1 + st.dtheta2) + kin.z1E_dot * math.cos(st.theta2)
    zd2[1:] += st.v2
    V1 = (0.5 * m.rho1 * float(k1 @ (zd1 * zd1)) + 0.5 * m.EI1 * float(w1 @ (sig.strain1 ** 2))  # (66)
          + 0.5 * m.rho2 * float(k2 @ (zd2 * zd2)) + 0.5 * m.EI2 * float(w2 @ (sig.strain2 ** 2)))
    V2 = (0.5 * m.Jm1 * st.dtheta1 ** 2                                                       # (67)
          + m.Jm2 * m.Jt1 / (2.0 * (m.Jm2 + m.Jt1)) * st.dtheta2 ** 2
          + 0.5 * m.mt * kin.z2E_dot ** 2 + 0.5 * kin.a * kin.z1E_dot ** 2)
    e1, e2 = st.theta1 - m.theta1d, st.theta2 - m.theta2d
    return V1 + V2 + 0.5 * m.k1 * e1 * e1 + 0.5 * m.k3 * e2 * e2                               # (68)


def dissipation(model: Model, y: np.ndarray) -> float:
    """The power the structural damping takes out of V at a state (W, >= 0; docs/model.md §7):
    Kelvin-Voigt Σ_j w_j EI kv κ̇_j² on the strain weights (the trapezoid rule, as in V), and the drag
    Σ_j cv w_j ż_j² on the lumped masses of V's kinetic energy (link 2's root node moving across link 2 at
    ż1E cos θ2).  With free tips dV/dt = (70) without the network terms - dissipation, exactly."""
    m = model
    st = unpack_state(m, y)
    kin = kinematics(m, st)
    out = 0.0
    for kv, EI, v, h, N, dpsi in ((m.kv1, m.EI1, st.v1, m.h1, m.N1, st.dpsi1), (m.kv2, m.EI2, st.v2, m.h2, m.N2, st.dpsi2)):
        if kv:
            rate = curvature(v, h, dpsi if m.rotary else None)
            out += kv * EI * float(_trapezoid_weights(N, h) @ (rate * rate))
    if m.cv1:
        zd1 = m.x1 * st.dtheta1
        zd1[1:] += st.v1
        out += m.cv1 * float(_lumped_mass_weights(m.N1, m.h1) @ (zd1 * zd1))
    if m.cv2:
        zd2 = m.x2 * (st.dtheta1 + st.dtheta2) + kin.z1E_dot * math.cos(st.theta2)
        zd2[1:] += st.v2
        out += m.cv2 * float(_lumped_mass_weights(m.N2, m.h2) @ (zd2 * zd2))
    return out


def disturbance_power(model: Model, y: np.ndarray, t: float = 0.0) -> float:
    """The power the disturbances put into V at (t, y) (W; docs/model.md §7): each load times the
    velocity it works on in V's kinetic energy,

        d_τ1 θ̇1 + d_τ2 θ̇2 + d_f1 (ż1E - Jt1 L1/(Jt1 + Jm2) θ̇2) + d_f2 ż2E + q1 Σ m_j ż1(x_j) + q2 Σ m_j ż2(x_j)

    (m_j the lumped masses over rho), less what the coupling force C carries of link 2's loads to link
    1's tip, ż1E (cos θ2 (d_f2 + Q2) - sin θ2 θ̇2 D2), Q2 = q2 (L2 - h2/2), D2 its impulse since t = 0.
    With free tips dV/dt = (70) without the network terms - dissipation + this, exactly."""
    m = model
    if not m.disturbance:
        return 0.0
    d = loads(m, t)
    st = unpack_state(m, y)
    kin = kinematics(m, st)
    c2, s2 = math.cos(st.theta2), math.sin(st.theta2)
    P = (d["tau1"] * st.dtheta1 + d["tau2"] * st.dtheta2
         + d["f1"] * (kin.z1E_dot - m.Jt1 * m.L1 / (m.Jt1 + m.Jm2) * st.dtheta2) + d["f2"] * kin.z2E_dot)
    if d["q1"]:
        zd1 = m.x1 * st.dtheta1
        zd1[1:] += st.v1
        P += d["q1"] * float((_lumped_mass_weights(m.N1, m.h1) * m.shape1) @ zd1)
    if d["q2"]:
        zd2 = m.x2 * (st.dtheta1 + st.dtheta2) + kin.z1E_dot * c2
        zd2[1:] += st.v2
        P += d["q2"] * float((_lumped_mass_weights(m.N2, m.h2) * m.shape2) @ zd2)
    loaded = m.loaded2
    D2 = d["f2_integral"] + d["q2_integral"] * loaded
    return P - kin.z1E_dot * (c2 * (d["f2"] + d["q2"] * loaded) - s2 * st.dtheta2 * D2)


# =====================================================================================================
# Closed loop (44)-(50), written directly from the paper's equations
# =====================================================================================================
def closed_loop_accelerations(cfg: Any, y: np.ndarray) -> np.ndarray:
    """Accelerations of the paper's closed loop (44)-(50) evaluated directly at a state.

    Uses the discrete signals of docs/model.md §5 and the half-cell tips (a + rho1 h1/2 + μ in place of a,
    ȧ + μ̇ in place of ȧ in (46) and (50), with μ link 2's root half cell, and mt + rho2 h2/2 in (47));
    does not call the controller or plant functions.  Returns the
    layout of the velocity part of ``rhs``: [θ̈1, θ̈2, ü1[1..N1], ü2[1..N2], (ψ̈1, ψ̈2)].
    Only for the controllers that give this closed loop, ``"rbf"`` and ``"boundary"``.
    """
    m = build_model(cfg)
    if m.kind not in ("rbf", "boundary"):
        raise ValueError(f"controller.kind: the closed loop (44)-(50) needs 'rbf' or 'boundary', "
                         f"got {m.kind!r}")
    y = np.asarray(y, dtype=float)
    st = unpack_state(m, y)
    sig = beam_signals(m, st)
    N1, N2 = m.N1, m.N2
    e1, e2 = st.theta1 - m.theta1d, st.theta2 - m.theta2d
    de1, de2 = st.dtheta1, st.dtheta2
    s2, c2 = math.sin(st.theta2), math.cos(st.theta2)
    z1 = m.L1 * de1 + float(st.v1[-1])                                              # (5)
    z2 = m.L2 * (de1 + de2) + float(st.v2[-1]) + z1 * c2                            # (6), (26)
    a = m.rho2 * m.L2 * s2 ** 2 + m.m2 + m.mt * s2 ** 2                              # (17)
    a_dot = (m.rho2 * m.L2 + m.mt) * math.sin(2.0 * st.theta2) * de2
    if m.kind == "rbf":
        p = np.array([e1, e2, de1, de2, float(st.u1[-1]), float(st.u2[-1])])          # (40)
        phi = np.exp(-np.sum((p - m.centers) ** 2, axis=1) / (2.0 * m.sigma ** 2))
        a_hat = float(np.dot(st.W, phi))                                             # (37)
    else:
        a_hat = m.rho2 * m.L2 * s2 ** 2 + m.m2_hat + m.mt_hat * s2 ** 2
    a_tilde = a - a_hat                                                              # (38)

    th1_dd = (m.EI1 * sig.u1pp_0 + m.EI2 * sig.u2pp_0 - m.k1 * e1 - m.k2 * de1) / m.Jm1      # (44)
    th2_dd = (m.Jt1 + m.Jm2) / (m.Jm2 * m.Jt1) * (m.EI2 * sig.u2pp_0 - m.k3 * e2 - m.k4 * de2)  # (45)
    r = (m.EI1 * sig.u1ppp_L - m.k5 * a * z1 - m.EI1 / m.L1 * sig.u1pp_L                       # (48)
         + m.EI2 / m.L2 * sig.u2pp_L * c2 - m.EI2 * sig.u2ppp_0 * c2 + m.k5 * a_tilde * z1)
    mu = 0.5 * m.rho2 * m.h2 * c2 * c2                       # link 2's root half cell, docs/model.md §5
    mu_dot = -m.rho2 * m.h2 * c2 * s2 * de2
    z1_dd = (r - (a_dot + mu_dot) * z1) / (a + m.rho1 * m.h1 / 2.0 + mu)                     # (46)
    z2_dd = ((-m.k6 * z2 - m.EI2 / m.L2 * sig.u2pp_L + m.EI2 * sig.u2ppp_L)                    # (47)
             / (m.mt + m.rho2 * m.h2 / 2.0))

    acc = np.empty(m.npos)
    acc[0] = th1_dd
    acc[1] = th2_dd
    x1, x2 = m.x1[1:N1], m.x2[1:N2]
    acc[2:1 + N1] = -sig.S1 / m.rho1 - x1 * th1_dd                                             # (49)
    acc[1 + N1] = z1_dd - m.L1 * th1_dd
    acc[2 + N1:1 + N1 + N2] = (-sig.S2 / m.rho2 - x2 * th1_dd - th2_dd * x2                    # (50)
                               - z1_dd * c2 + z1 * s2 * de2)
    acc[1 + N1 + N2] = z2_dd - m.L2 * (th1_dd + th2_dd) - z1_dd * c2 + z1 * s2 * de2
    if m.rotary:   # not part of (44)-(50): the rotary tips of docs/model.md §3 with (44), (45)
        acc[2 + N1 + N2] = -m.EI1 * float(sig.kappa1[N1]) / m.Jt1 - th1_dd
        acc[3 + N1 + N2] = -m.EI2 * float(sig.kappa2[N2]) / m.Jt2 - th1_dd - th2_dd
    return acc


