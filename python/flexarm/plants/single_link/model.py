"""The NumPy twin of the single flexible link, part 1: the model and its signals.

The immutable :class:`Model` of a configuration (:func:`build_model`), the state layout (the same as the
core's, cpp/include/flexarm/plants/single_link/plant.hpp), the disturbances' time courses (the two-link
twin's :class:`~flexarm.plants.two_link.model.Course`, which mirrors cpp/src/core/disturbance.cpp), the
reference (step or quintic, as cpp/src/control/control_stage.cpp), the payload schedule, the curvatures
and moments on the finite-difference grid, the boundary signals a law reads (:class:`Signals`) and the
discrete energy E.

The plant: a hub of inertia Jh at angle theta, one Euler-Bernoulli link of length L (EI, rho) clamped
to it with deflection w(x, t) in the rotating frame, a tip payload of mass mt (and rotary inertia Jt >
0, which adds the tip slope psi = w'(L) as a state), Kelvin-Voigt (kv) and viscous (cv) damping, a hub
torque tau and a tip force f.  The absolute transverse position is y(x, t) = x theta + w.

Grid: N = floor(L/dx + 1/2) cells, h = L/N, nodes x_j = j h, j = 0..N; w_0 = 0 (the clamp), the root
ghost w_{-1} = w_1 (w'(0) = 0), the tip ghost w_{N+1} = 2 w_N - w_{N-1} (free tip, w''(L) = 0) or
w_{N-1} + 2 h psi (rotary tip, psi = w'(L)).

State: y = [theta, w_1..w_N, (psi), dtheta, dw_1..dw_N, (dpsi), law state].

Only NumPy and the standard library (and the two-link twin's NumPy course); never the compiled module.
Everything is in SI units.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Dict, Mapping, NamedTuple, Optional, Tuple

import numpy as np

from ..two_link.model import BLOWUP_LIMIT, NOISE_COMPONENTS, Course

__all__ = ["BLOWUP_LIMIT", "CHANNELS", "Course", "LAWS", "Model", "NOISE_COMPONENTS", "Signals", "build_model",
           "cells", "curvature", "curvature_rate", "node_velocities", "energy", "initial_state", "loads", "moment_curvature", "payload_at",
           "reference", "signals", "state_layout", "trapezoid_weights"]

#: The disturbance channels, in the core's order: hub torque (N m), tip force (N), load along the link (N/m).
CHANNELS = ("tau", "f", "q")
#: The single link's laws (cpp/src/plants/single_link/laws.cpp) and the generic "none" and "linear".
LAWS = ("classical", "pd", "adaptive", "none", "linear")
#: Size of each law's state ("linear": its A's, see build_model).
LAW_STATE_SIZE = {"classical": 0, "pd": 0, "adaptive": 3, "none": 0, "linear": 0}
#: The published measurements, in the core's order (Signals.measurements).
MEASUREMENTS = ("theta", "dtheta", "e", "de", "wL", "yL_dot", "wpp0", "wppL", "wpppL")


# =====================================================================================================
# The model of a configuration
# =====================================================================================================
@dataclass(frozen=True, eq=False)
class Model:
    """Immutable parameters, grid and state layout of one single-link configuration (SI units)."""

    # plant
    L: float               # link length (m)
    EI: float              # flexural rigidity (N m^2)
    rho: float             # linear density (kg/m)
    Jh: float              # hub inertia (kg m^2)
    mt: float              # payload mass at t = 0 (kg)
    Jt: float              # payload rotary inertia (kg m^2); 0: a point mass
    kv: float              # Kelvin-Voigt damping (s): moment EI (w'' + kv w_t'')
    cv: float              # viscous damping (N s/m^2) on the absolute transverse velocity
    mt_schedule: Tuple[Tuple[float, float], ...]  # payload changes (t, mt)
    # target
    theta_d: float         # target hub angle (rad)
    quintic: bool          # profile "quintic" (else the step set-point)
    ramp_time: float       # duration of the quintic (s)
    # law
    law: str               # "classical", "pd", "adaptive", "none" or "linear"
    kp: float
    kd: float
    ks: float
    ka: float
    m_hat: float
    m_min: float
    m_max: float
    gamma: float
    lam: float
    mu: float
    f_max: float           # the actuator's force limit (control.f_max; inf: none)
    # disturbances: the active channels' courses, by channel name
    disturbance: Dict[str, Course]
    # grid
    N: int                 # cells
    h: float               # cell length (m)
    x: np.ndarray          # node positions j h, j = 0..N
    shape: np.ndarray      # the load q's shape factor at each node (1: uniform)
    weights: np.ndarray    # the trapezoid rule's weights at nodes 0..N: h/2, h, ..., h, h/2
    # layout
    rotary: bool           # Jt > 0: psi = w'(L) is a state
    npos: int              # generalised coordinates: theta, w_1..w_N, (psi)
    nc: int                # the law's state
    n_state: int
    # time
    integrator: str
    dt: float
    duration: float
    record_every: float
    newton_tol: float
    # control
    sampled: bool          # control.period > 0 (sampled-data control: not in the twin's runs)
    # "linear": the law of the [linear] section (flexarm.plants.linear_law), else None
    linear: Any = None

    @property
    def damped(self) -> bool:
        """Any structural damping configured (else the dissipation record is 0)."""
        return self.kv != 0.0 or self.cv != 0.0

    @property
    def disturbed(self) -> bool:
        """Any disturbance channel active (else the disturbance power record is 0)."""
        return bool(self.disturbance)

    @property
    def psi(self) -> int:
        """Index of psi in the state (rotary tips), else -1."""
        return 1 + self.N if self.rotary else -1


def _sections(cfg: Any) -> Mapping[str, Mapping[str, Any]]:
    """The nested dict of sections of cfg (a dict, or an object with ``to_dict()``)."""
    if isinstance(cfg, Mapping):
        return cfg
    to_dict = getattr(cfg, "to_dict", None)
    if to_dict is None:
        raise TypeError(f"expected a dict of configuration sections or an object with to_dict(), got "
                        f"{type(cfg).__name__}")
    return to_dict()


def cells(L: float, dx: float) -> int:
    """Cells of a link of length L at grid spacing dx: floor(L/dx + 1/2) (as the core's cells_for)."""
    return int(math.floor(L / dx + 0.5))


def trapezoid_weights(N: int, h: float) -> np.ndarray:
    """The trapezoid rule's weights at nodes 0..N (the lumped masses over rho, the strain weights)."""
    w = np.full(N + 1, h)
    w[0] = w[N] = 0.5 * h
    return w


def _shape(pairs: Any, N: int) -> np.ndarray:
    """The load's shape factor at nodes 0..N: linear between the [x/L, factor] pairs, the end factors
    held beyond them, 1 when there are none (the core's loop, operation for operation)."""
    out = np.ones(N + 1)
    sh = [(float(p[0]), float(p[1])) for p in (pairs or ())]
    if not sh:
        return out
    for j in range(N + 1):
        xi = j / N
        if xi <= sh[0][0]:
            f = sh[0][1]
        elif xi >= sh[-1][0]:
            f = sh[-1][1]
        else:
            i = 1
            while sh[i][0] < xi:
                i += 1
            s = (xi - sh[i - 1][0]) / (sh[i][0] - sh[i - 1][0])
            f = sh[i - 1][1] + s * (sh[i][1] - sh[i - 1][1])
        out[j] = f
    return out


def _courses(d: Mapping[str, Any]) -> Dict[str, Course]:
    """The active disturbance channels (kind not "none", amplitude not 0) and their courses."""
    out: Dict[str, Course] = {}
    for ch in CHANNELS:
        kind, amp = str(d.get(f"{ch}_kind", "none")), float(d.get(f"{ch}_amplitude", 0.0))
        if kind == "none" or amp == 0.0:
            continue
        out[ch] = Course(kind, amp, float(d.get(f"{ch}_frequency", 0.0)), float(d.get(f"{ch}_phase", 0.0)),
                         float(d.get(f"{ch}_time", 0.0)), int(d.get(f"{ch}_seed", 0)),
                         tuple((float(r[0]), float(r[1])) for r in d.get(f"{ch}_series", ())))
    return out


def build_model(cfg: Any) -> Model:
    """The :class:`Model` of a configuration: a nested dict of sections with the defaults filled in (as
    ``flexarm._core.validate_config`` returns it), or any object whose ``to_dict()`` returns one."""
    s = _sections(cfg)
    p, t, c, g, tm = s["plant"], s["target"], s["controller"], s["grid"], s["time"]
    d = s.get("disturbance", {})
    if p.get("kind", "single_link") != "single_link":
        raise ValueError(f"plant.kind: expected 'single_link', got {p.get('kind')!r}")
    law = str(c["kind"])
    if law not in LAWS:
        raise ValueError(f"controller.kind: expected one of {LAWS}, got {law!r}")
    L = float(p["L"])
    N = cells(L, float(g["dx"]))
    if N < 2:
        raise ValueError(f"grid.dx: expected at least 2 cells on the link, got N = {N}")
    h = L / N
    Jt = float(p.get("Jt", 0.0))
    rotary = Jt > 0.0
    npos = 1 + N + (1 if rotary else 0)
    nc = LAW_STATE_SIZE[law]
    linear = None
    if law == "linear":
        from ..linear_law import LinearLaw

        linear = LinearLaw.from_section(s.get("linear", {}), MEASUREMENTS, 2)
        nc = linear.state_size
    return Model(
        L=L, EI=float(p["EI"]), rho=float(p["rho"]), Jh=float(p["Jh"]), mt=float(p["mt"]), Jt=Jt,
        kv=float(p.get("kv", 0.0)), cv=float(p.get("cv", 0.0)),
        mt_schedule=tuple((float(r[0]), float(r[1])) for r in p.get("mt_schedule", ())),
        theta_d=float(t["theta_d"]), quintic=t.get("profile", "step") == "quintic",
        ramp_time=float(t.get("ramp_time", 1.0)),
        law=law, kp=float(c["kp"]), kd=float(c["kd"]), ks=float(c["ks"]), ka=float(c["ka"]),
        m_hat=float(c["m_hat"]), m_min=float(c["m_min"]), m_max=float(c["m_max"]), gamma=float(c["gamma"]),
        lam=float(c["lam"]), mu=float(c["mu"]), f_max=float(s.get("control", {}).get("f_max", float("inf"))),
        disturbance=_courses(d),
        N=N, h=h, x=np.arange(N + 1) * h, shape=_shape(d.get("q_shape", ()), N), weights=trapezoid_weights(N, h),
        rotary=rotary, npos=npos, nc=nc, n_state=2 * npos + nc,
        integrator=str(tm.get("integrator", "trapezoidal")), dt=float(tm["dt"]), duration=float(tm["duration"]),
        record_every=float(tm["record_every"]), newton_tol=float(tm.get("newton_tol", 1e-10)),
        sampled=float(s.get("control", {}).get("period", 0.0)) > 0.0, linear=linear,
    )


# =====================================================================================================
# State layout, initial state
# =====================================================================================================
def state_layout(model: Model) -> Dict[str, slice]:
    """Named segments of the state vector, as the core's blocks (``Simulator.layout``)."""
    N, npos, n = model.N, model.npos, model.n_state
    out = {"theta": slice(0, 1), "w": slice(1, 1 + N)}
    if model.rotary:
        out["psi"] = slice(model.psi, model.psi + 1)
        out["dpsi"] = slice(npos + model.psi, npos + model.psi + 1)
    out.update({"q": slice(0, npos), "rates": slice(npos, 2 * npos), "dtheta": slice(npos, npos + 1),
                "v": slice(npos + 1, npos + 1 + N), "W": slice(2 * npos, n)})
    return out


def initial_state(model: Model) -> np.ndarray:
    """Zero but for the law's state ("adaptive": [vf, zf, m_hat] = [0, 0, controller.m_hat])."""
    y = np.zeros(model.n_state)
    if model.law == "adaptive":
        y[2 * model.npos + 2] = model.m_hat
    if model.law == "linear":
        y[2 * model.npos:] = model.linear.x0
    return y


# =====================================================================================================
# Time courses: payload, reference, disturbances
# =====================================================================================================
def payload_at(model: Model, t: float) -> float:
    """The payload at time t: plant.mt, then each change of plant.mt_schedule from its time on (a change
    at t applies from t on, with the core's relative allowance of 1e-12)."""
    mt = model.mt
    for when, value in model.mt_schedule:
        if t >= when * (1.0 - 1e-12):
            mt = value
    return mt


def reference(model: Model, t: float) -> Tuple[float, float]:
    """The reference (theta_d(t), dtheta_d(t)): the step set-point (theta_d, 0), or the quintic
    s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5, tau = t / ramp_time clipped to [0, 1], from 0 to theta_d."""
    if not model.quintic:
        return model.theta_d, 0.0
    T = model.ramp_time
    tau = min(max(t / T, 0.0), 1.0)
    s = tau * tau * tau * (10.0 + tau * (-15.0 + 6.0 * tau))
    ds = tau * tau * (30.0 + tau * (-60.0 + 30.0 * tau)) / T
    return model.theta_d * s, model.theta_d * ds


def loads(model: Model, t: float) -> Tuple[float, float, float]:
    """The disturbances (tau, f, q) acting at t (0 on inactive channels)."""
    out = [model.disturbance[ch].value(t) if ch in model.disturbance else 0.0 for ch in CHANNELS]
    return out[0], out[1], out[2]


# =====================================================================================================
# Curvatures, moments, signals
# =====================================================================================================
def _differences(model: Model, w: np.ndarray, psi: float) -> np.ndarray:
    """w_{j+1} - 2 w_j + w_{j-1} at nodes 0..N from w_1..w_N (w_0 = 0, the root ghost w_{-1} = w_1, the
    tip ghost of the tip condition; psi: the tip slope, read only for rotary tips)."""
    N, h = model.N, model.h
    d = np.empty(N + 1)
    d[0] = w[0] + w[0]
    d[1] = w[1] - 2.0 * w[0]
    d[2:N] = w[2:N] - 2.0 * w[1:N - 1] + w[0:N - 2]
    ghost = w[N - 2] + 2.0 * h * psi if model.rotary else 2.0 * w[N - 1] - w[N - 2]
    d[N] = ghost - 2.0 * w[N - 1] + w[N - 2]
    return d


def curvature(model: Model, y: np.ndarray) -> np.ndarray:
    """The curvatures kappa_j = w''(x_j) at nodes 0..N."""
    N = model.N
    return _differences(model, y[1:1 + N], float(y[model.psi]) if model.rotary else 0.0) / (model.h * model.h)


def curvature_rate(model: Model, y: np.ndarray) -> np.ndarray:
    """The curvature rates d(kappa_j)/dt at nodes 0..N (the same stencil and ghosts on the rates)."""
    N, npos = model.N, model.npos
    v = y[npos:2 * npos]
    return _differences(model, v[1:1 + N], float(v[model.psi]) if model.rotary else 0.0) / (model.h * model.h)


def moment_curvature(model: Model, y: np.ndarray) -> np.ndarray:
    """The moments over EI, kappa_j + kv d(kappa_j)/dt, at nodes 0..N."""
    k = curvature(model, y)
    if model.kv == 0.0:
        return k
    N, npos = model.N, model.npos
    v = y[npos:2 * npos]
    d = _differences(model, v[1:1 + N], float(v[model.psi]) if model.rotary else 0.0)
    return k + model.kv * d / (model.h * model.h)


class Signals(NamedTuple):
    """The boundary signals of a state: the published measurements (the core's order), the payload in
    effect, and the moments over EI at all nodes (what the accelerations read)."""

    theta: float     # hub angle (rad)
    dtheta: float    # hub rate (rad/s)
    e: float         # tracking error theta - theta_d(t) (rad)
    de: float        # its rate (rad/s)
    wL: float        # tip deflection w(L) (m)
    yL_dot: float    # absolute tip velocity L dtheta + dw(L)/dt (m/s)
    wpp0: float      # root moment / EI, w''(0) (+ kv w_t''(0)) (1/m)
    wppL: float      # tip moment / EI (1/m)
    wpppL: float     # tip shear / EI on the tip's half cell (1/m^2)
    mt: float        # the payload in effect (kg)
    kappa: np.ndarray  # moments / EI at nodes 0..N

    def measurements(self) -> np.ndarray:
        """The published measurement vector (the order of the core's schema)."""
        return np.array([self.theta, self.dtheta, self.e, self.de, self.wL, self.yL_dot, self.wpp0, self.wppL,
                         self.wpppL])


def signals(model: Model, y: np.ndarray, t: float, mt: Optional[float] = None) -> Signals:
    """The signals of state y at time t with the payload mt (default: the payload at t), the tracking
    errors against the reference at t included."""
    N, npos = model.N, model.npos
    v = y[npos:2 * npos]
    k = moment_curvature(model, y)
    theta, dtheta = float(y[0]), float(v[0])
    th_d, dth_d = reference(model, t)
    e = theta - th_d
    de = dtheta - dth_d if model.quintic else dtheta
    return Signals(theta=theta, dtheta=dtheta, e=e, de=de, wL=float(y[N]), yL_dot=model.L * dtheta + float(v[N]),
                   wpp0=float(k[0]), wppL=float(k[N]), wpppL=float((k[N] - k[N - 1]) / model.h),
                   mt=payload_at(model, t) if mt is None else float(mt), kappa=k)


def node_velocities(model: Model, y: np.ndarray) -> np.ndarray:
    """The absolute transverse velocities x_j dtheta + dw_j/dt at nodes 0..N (node 0: 0)."""
    npos = model.npos
    v = y[npos:2 * npos]
    out = model.x * v[0]
    out[1:] += v[1:1 + model.N]
    return out


def energy(model: Model, y: np.ndarray, mt: float) -> float:
    """The discrete energy E (J) with the payload mt: the link's kinetic and strain energy on the trapezoid
    rule's weights (its lumped masses), the hub's, the payload's and its rotary inertia's:

        E = sum_j w_j (rho ydot_j^2 + EI kappa_j^2) / 2 + Jh dtheta^2 / 2 + mt ydot(L)^2 / 2
            (+ Jt (dtheta + dpsi)^2 / 2),

    kappa_j the curvatures alone (no Kelvin-Voigt share)."""
    npos = model.npos
    v = y[npos:2 * npos]
    yd = node_velocities(model, y)
    k = curvature(model, y)
    wt = model.weights
    E = float(np.sum(wt * 0.5 * model.rho * yd * yd + wt * 0.5 * model.EI * k * k))
    yL_dot = model.L * float(v[0]) + float(v[model.N])
    E += 0.5 * model.Jh * float(v[0]) ** 2 + 0.5 * mt * yL_dot * yL_dot
    if model.rotary:
        om = float(v[0]) + float(v[model.psi])
        E += 0.5 * model.Jt * om * om
    return E
