"""Pure-NumPy reference implementation of the flexarm model (the NumPy twin).

This module is the oracle against which the compiled core is checked to round-off.  It implements the
discrete equations of the model contract literally, stage by stage, under the same names as the core:

1. model: parameters and grid built once from a :class:`flexarm.config.Config`;
2. state layout: named segments of the one state vector;
3. grid / curvature helpers: curvature κ_j, moments M_j, the fourth-difference stencil S_j and the
   boundary signals u''(0), u''(L), u'''(L), u2'''(0) the controllers read;
4. kinematics: ż1E (5), ż2E (6), a (17), ȧ, C(t) = EI2 ḃ1 + ḃ2 (18)-(19);
5. controllers: ``"rbf"`` (31)-(34) with the network (35)-(41), ``"boundary"``, ``"pd"``, ``"none"``;
6. plant accelerations (7)-(10), (12), (15) with half-cell tips, and the right-hand side ẏ = F(y);
7. the Lyapunov function (65)-(68) without its network terms;
8. integrators: explicit (symplectic Euler) and implicit trapezoidal with a simplified Newton;
9. the explicit stability limit, blow-up detection, recording and the :class:`Simulator`.

:func:`closed_loop_accelerations` evaluates the paper's closed loop (44)-(50) directly, so that a test can
show that plant + controller equals the closed loop.

It imports only NumPy, the standard library and the pure-Python ``flexarm.config`` / ``flexarm.results`` / ``flexarm.errors``
modules, never the compiled module.  Everything is in SI units.
"""
from __future__ import annotations

import dataclasses
import math
import time as _time
from dataclasses import dataclass
from typing import Any, Callable, Dict, List, NamedTuple, Optional, Tuple

import numpy as np

from flexarm.errors import NumericalInstabilityError

__all__ = [
    "NumericalInstabilityError",
    "Model",
    "build_model",
    "state_layout",
    "component_names",
    "initial_state",
    "curvature",
    "moments",
    "stencil",
    "beam_signals",
    "z1E_dot",
    "z2E_dot",
    "effective_mass",
    "effective_mass_rate",
    "coupling_C",
    "kinematics",
    "rbf_phi",
    "rbf_input",
    "boundary_law",
    "controller_inputs",
    "plant_accelerations",
    "rhs",
    "inputs",
    "lyapunov",
    "finite_difference_jacobian",
    "amplification_matrix",
    "spectral_radius",
    "explicit_stability_limit",
    "explicit_stable",
    "ExplicitIntegrator",
    "TrapezoidalIntegrator",
    "closed_loop_accelerations",
    "Simulator",
]

#: sqrt(machine epsilon), the relative step of the finite-difference Jacobian.
EPS = float(np.finfo(float).eps)
SQRT_EPS = math.sqrt(EPS)
#: A state component above this magnitude counts as a blow-up.
BLOWUP_LIMIT = 1e6
#: Spectral-radius tolerance of the explicit stability test: rho(M(dt)) <= 1 + STABILITY_TOL.
STABILITY_TOL = 1e-4
#: Relative width of the bisection of the explicit stability limit.
STABILITY_RTOL = 1e-6
#: Simplified Newton of the trapezoidal rule: iteration cap, contraction bound, staleness threshold.
NEWTON_MAX_ITERATIONS = 10
NEWTON_CONTRACTION = 0.9
NEWTON_STALE_AFTER = 2

INTEGRATORS = ("trapezoidal", "explicit", "adaptive")
TIP_MOMENTS = ("free", "rotary")


# =====================================================================================================
# 1. Model: parameters and grid (docs/model.md §1, §5)
# =====================================================================================================
@dataclass(frozen=True, eq=False)
class Model:
    """Immutable parameters, grid and state layout of one configuration."""

    # plant (docs/model.md §1)
    L1: float
    L2: float
    EI1: float
    EI2: float
    rho1: float
    rho2: float
    Jm1: float
    Jm2: float
    Jt1: float
    Jt2: float
    m2: float
    mt: float
    rotary: bool
    kv1: float             # Kelvin-Voigt damping (s): moment EI (κ + kv κ̇)
    kv2: float
    cv1: float             # viscous damping (N s/m²) on the absolute transverse velocity
    cv2: float
    mt_schedule: Tuple[Tuple[float, float], ...]   # payload changes (t, mt); mt is the payload at t = 0
    # disturbances (docs/model.md §3): channel -> its time course
    disturbance: Dict[str, "Course"]
    # target
    theta1d: float
    theta2d: float
    # controller
    kind: str
    k1: float
    k2: float
    k3: float
    k4: float
    k5: float
    k6: float
    alpha: float
    beta: float
    sigma: np.ndarray      # (K,)
    centers: np.ndarray    # (K, 6), centers[j] = c_j
    W0: np.ndarray         # (K,)
    m2_hat: float
    mt_hat: float
    gamma: float           # adaptation gain of "adaptive"
    m2_max: float          # upper bounds of the adapted masses of "adaptive"
    mt_max: float
    adapt_both: bool       # "adaptive" adapts (m2_hat, mt_hat), else mt_hat only
    m2_min: float          # lower bound of m2 ((72); the identifier's range of m2_hat)
    id_lambda: float       # "identifier": filter bandwidth (1/s)
    id_p0: float           # "identifier": initial covariance (s/m²)
    id_forget: float       # "identifier": covariance resetting rate (1/s)
    id_rate: float         # "identifier": normalisation rate ν (1/s)
    x0: np.ndarray         # the law's initial state (W0 for "rbf")
    K: int                 # size of the law's state: neurons ("rbf"), masses ("adaptive"), 9 ("identifier")
    # grid (docs/model.md §5)
    N1: int
    N2: int
    h1: float
    h2: float
    x1: np.ndarray         # node positions j h1, j = 0..N1
    x2: np.ndarray         # node positions j h2, j = 0..N2
    shape1: np.ndarray     # the load q1's shape factor at each node (1: uniform)
    shape2: np.ndarray     # the load q2's
    loaded2: float         # Σ over link 2's nodes 1..N of cell × shape: Q2 = q2 loaded2 (L2 - h2/2 if uniform)
    # layout
    npos: int
    n_state: int


def _derived(cfg: Any, name: str) -> Any:
    """A derived grid quantity (N1, N2, h1, h2) from the config, wherever the config exposes it."""
    if hasattr(cfg, name):
        return getattr(cfg, name)
    return getattr(cfg.grid, name)


DISTURBANCE_CHANNELS = ("tau1", "tau2", "f1", "f2", "q1", "q2")


#: Components of a "noise" disturbance (as the core's kNoiseComponents).
NOISE_COMPONENTS = 32


def _splitmix(state: int) -> Tuple[int, int]:
    """splitmix64: (new state, next number), as the core draws the noise phases."""
    mask = (1 << 64) - 1
    state = (state + 0x9E3779B97F4A7C15) & mask
    z = state
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & mask
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & mask
    return state, z ^ (z >> 31)


@dataclass(frozen=True)
class Course:
    """One disturbance channel's time course (docs/model.md §3): its value at t and its integral from 0."""

    kind: str
    amplitude: float
    frequency: float
    phase: float
    start: float
    seed: int = 0
    series: Tuple[Tuple[float, float], ...] = ()

    def __post_init__(self) -> None:
        # computed once (frozen: set through object.__setattr__): the noise's frequencies and phases,
        # the series' knots and values
        w = 2.0 * math.pi * self.frequency * np.arange(1, NOISE_COMPONENTS + 1) / NOISE_COMPONENTS
        state, phases = self.seed, []
        for _ in range(NOISE_COMPONENTS if self.kind == "noise" else 0):
            state, z = _splitmix(state)
            phases.append(2.0 * math.pi * ((z >> 11) * (1.0 / 9007199254740992.0)))
        object.__setattr__(self, "_w", w)
        object.__setattr__(self, "_phases", np.array(phases))
        object.__setattr__(self, "_ts", np.array([q[0] for q in self.series], dtype=float))
        object.__setattr__(self, "_vs", np.array([q[1] for q in self.series], dtype=float))

    def _noise(self) -> Tuple[np.ndarray, np.ndarray]:
        return self._w, self._phases  # type: ignore[attr-defined]

    def breaks(self) -> Tuple[float, ...]:
        """The times after 0 at which the course is not smooth (as the core's)."""
        if self.kind == "series":
            times: Tuple[float, ...] = (self.series[0][0], self.series[-1][0])
        elif self.kind in ("step", "sine", "noise"):
            times = (self.start,)
        else:
            times = ()
        return tuple(t for t in times if t > 0.0)

    def value(self, t: float) -> float:
        kind, amp = self.kind, self.amplitude
        if kind == "constant":
            return amp
        if kind == "series":
            ts = self._ts  # type: ignore[attr-defined]
            if t < ts[0] or t > ts[-1]:
                return 0.0
            return amp * float(np.interp(t, ts, self._vs))  # type: ignore[attr-defined]
        if t < self.start:
            return 0.0
        if kind == "step":
            return amp
        if kind == "noise":
            w, ph = self._noise()
            return amp * math.sqrt(2.0 / NOISE_COMPONENTS) * float(np.sum(np.sin(w * (t - self.start) + ph)))
        return amp * math.sin(2.0 * math.pi * self.frequency * (t - self.start) + self.phase)

    def integral(self, t: float) -> float:
        kind, amp = self.kind, self.amplitude
        if kind == "constant":
            return amp * t
        if kind == "series":
            ts, vs = self._ts, self._vs  # type: ignore[attr-defined]
            if t <= ts[0]:
                return 0.0
            upto = min(t, float(ts[-1]))
            keep = ts < upto
            knots = np.append(ts[keep], upto)
            vals = np.interp(knots, ts, vs)
            return amp * float(np.sum(0.5 * (vals[1:] + vals[:-1]) * np.diff(knots)))
        if t <= self.start:
            return 0.0
        if kind == "step":
            return amp * (t - self.start)
        if kind == "noise":
            wk, ph = self._noise()
            return amp * math.sqrt(2.0 / NOISE_COMPONENTS) * float(np.sum((np.cos(ph) - np.cos(wk * (t - self.start) + ph)) / wk))
        w = 2.0 * math.pi * self.frequency
        if w == 0.0:
            return amp * math.sin(self.phase) * (t - self.start)
        return amp * (math.cos(self.phase) - math.cos(w * (t - self.start) + self.phase)) / w


def _disturbance_channels(cfg: Any) -> Dict[str, Course]:
    """The active disturbance channels of a configuration."""
    d = getattr(cfg, "disturbance", None)
    if d is None:
        return {}
    return {ch: Course(getattr(d, f"{ch}_kind"), float(getattr(d, f"{ch}_amplitude")),
                       float(getattr(d, f"{ch}_frequency")), float(getattr(d, f"{ch}_phase")),
                       float(getattr(d, f"{ch}_time")), int(getattr(d, f"{ch}_seed", 0)),
                       tuple((float(r[0]), float(r[1])) for r in getattr(d, f"{ch}_series", ())))
            for ch in d.active()}


def loads(model: Model, t: float) -> Dict[str, float]:
    """The disturbances at t, and the integrals of f2 and q2 since t = 0 (from which the plant forms
    D2, the impulse given to link 2's nodes)."""
    out = {ch: model.disturbance[ch].value(t) if ch in model.disturbance else 0.0
           for ch in DISTURBANCE_CHANNELS}
    for ch in ("f2", "q2"):
        out[f"{ch}_integral"] = model.disturbance[ch].integral(t) if ch in model.disturbance else 0.0
    return out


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
    if c.kind == "rbf":
        x0 = W0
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
        x0=x0, K=K,
        N1=N1, N2=N2, h1=h1, h2=h2, x1=h1 * np.arange(N1 + 1), x2=h2 * np.arange(N2 + 1),
        shape1=shape1, shape2=shape2, loaded2=loaded2,
        npos=npos, n_state=n_state)


# =====================================================================================================
# 2. State layout (the same as the core's, cpp/include/flexarm/model.hpp)
# =====================================================================================================
def payload_at(model: Model, t: float) -> float:
    """The payload at time t: plant.mt, then each change of plant.mt_schedule from its time on."""
    mt = model.mt
    for when, value in model.mt_schedule:
        if t >= when * (1.0 - 1e-12):
            mt = value
    return mt


def with_payload(model: Model, mt: float) -> Model:
    """The same model carrying the payload mt (the schedule's masses enter a(t), ȧ, (15) and V)."""
    return model if mt == model.mt else dataclasses.replace(model, mt=mt)


def state_layout(model: Model) -> Dict[str, slice]:
    """Named segments of the state vector.

    y = [θ1, θ2, u1[1..N1], u2[1..N2], (ψ1, ψ2), θ̇1, θ̇2, v1[1..N1], v2[1..N2], (ψ̇1, ψ̇2), I1, I2, W].
    ``q`` and ``rates`` span the first and second halves of the mechanical state; segments that
    a configuration does not have (ψ for free tips, W without the network) are empty slices.
    """
    N1, N2, npos = model.N1, model.N2, model.npos
    r = 2 if model.rotary else 0
    zs = 2 * npos
    return {
        "q": slice(0, npos),
        "rates": slice(npos, 2 * npos),
        "theta": slice(0, 2),
        "u1": slice(2, 2 + N1),
        "u2": slice(2 + N1, 2 + N1 + N2),
        "psi": slice(2 + N1 + N2, 2 + N1 + N2 + r),
        "dtheta": slice(npos, npos + 2),
        "v1": slice(npos + 2, npos + 2 + N1),
        "v2": slice(npos + 2 + N1, npos + 2 + N1 + N2),
        "dpsi": slice(npos + 2 + N1 + N2, npos + 2 + N1 + N2 + r),
        "I": slice(zs, zs + 2),
        "W": slice(zs + 2, zs + 2 + model.K),
    }


def component_names(model: Model) -> List[str]:
    """Name of every state component, as used in error messages (``u2[13]``, ``W[0]``, ...)."""
    names = ["theta1", "theta2"]
    names += [f"u1[{j}]" for j in range(1, model.N1 + 1)]
    names += [f"u2[{j}]" for j in range(1, model.N2 + 1)]
    if model.rotary:
        names += ["psi1", "psi2"]
    names += ["dtheta1", "dtheta2"]
    names += [f"du1[{j}]" for j in range(1, model.N1 + 1)]
    names += [f"du2[{j}]" for j in range(1, model.N2 + 1)]
    if model.rotary:
        names += ["dpsi1", "dpsi2"]
    names += ["I1", "I2"]
    names += [f"W[{j}]" for j in range(model.K)]
    return names


def initial_state(model: Model) -> np.ndarray:
    """The initial state of docs/model.md §1: everything zero except the law's state (W = W0)."""
    y = np.zeros(model.n_state)
    if model.K:
        y[state_layout(model)["W"]] = model.x0
    return y


class State(NamedTuple):
    """Views and scalars of one state vector (scalars as Python floats)."""

    theta1: float
    theta2: float
    u1: np.ndarray     # u1[1..N1]
    u2: np.ndarray     # u2[1..N2]
    psi1: float        # tip slopes (rotary tips only, else 0)
    psi2: float
    dtheta1: float
    dtheta2: float
    v1: np.ndarray     # du1/dt [1..N1]
    v2: np.ndarray
    dpsi1: float
    dpsi2: float
    I1: float          # ∫ u2'''(0) dt
    I2: float          # ∫ f2 dt
    W: np.ndarray      # RBF weights (K,), empty unless "rbf"


def unpack_state(model: Model, y: np.ndarray) -> State:
    """Split a state vector into its named parts (arrays are views of ``y``)."""
    N1, N2, npos = model.N1, model.N2, model.npos
    b = npos
    if model.rotary:
        psi1, psi2 = float(y[2 + N1 + N2]), float(y[3 + N1 + N2])
        dpsi1, dpsi2 = float(y[b + 2 + N1 + N2]), float(y[b + 3 + N1 + N2])
    else:
        psi1 = psi2 = dpsi1 = dpsi2 = 0.0
    zs = 2 * npos
    return State(
        theta1=float(y[0]), theta2=float(y[1]),
        u1=y[2:2 + N1], u2=y[2 + N1:2 + N1 + N2], psi1=psi1, psi2=psi2,
        dtheta1=float(y[b]), dtheta2=float(y[b + 1]),
        v1=y[b + 2:b + 2 + N1], v2=y[b + 2 + N1:b + 2 + N1 + N2], dpsi1=dpsi1, dpsi2=dpsi2,
        I1=float(y[zs]), I2=float(y[zs + 1]), W=y[zs + 2:zs + 2 + model.K])


# =====================================================================================================
# 3. Grid / curvature helpers (docs/model.md §5)
# =====================================================================================================
def curvature(u: np.ndarray, h: float, psi: Optional[float] = None) -> np.ndarray:
    """Curvature κ_j = (u_{j+1} - 2u_j + u_{j-1}) / h², j = 0..N, of one link.

    ``u`` holds u_1..u_N (u_0 = 0 is clamped).  Ghosts: clamp u_{-1} = u_1 (so κ_0 = 2u_1/h²); free tip
    (``psi`` None) u_{N+1} = 2u_N - u_{N-1}, i.e. κ_N = 0 exactly; rotary tip u_{N+1} = u_{N-1} + 2h ψ.
    """
    N = u.shape[0]
    ext = np.empty(N + 3)              # ext[j + 1] = u_j, j = -1..N+1
    ext[0] = u[0]
    ext[1] = 0.0
    ext[2:N + 2] = u
    u_Nm1 = ext[N]
    ext[N + 2] = 2.0 * u[N - 1] - u_Nm1 if psi is None else u_Nm1 + 2.0 * h * psi
    kappa = (ext[2:] - 2.0 * ext[1:-1] + ext[:-2]) / (h * h)
    if psi is None:
        kappa[N] = 0.0                 # free tip: zero moment
    return kappa


def moments(kappa: np.ndarray, EI: float) -> np.ndarray:
    """Bending moments M_j = EI κ_j, j = 0..N."""
    return EI * kappa


def stencil(M: np.ndarray, h: float) -> np.ndarray:
    """S_j = (M_{j+1} - 2M_j + M_{j-1}) / h² for the interior nodes j = 1..N-1 (≈ EI u'''')."""
    return (M[2:] - 2.0 * M[1:-1] + M[:-2]) / (h * h)


class BeamSignals(NamedTuple):
    """Discrete curvature, moments, stencils and the boundary signals of both links.

    ``kappa1``, ``kappa2`` are the moments over EI, κ + kv κ̇ (Kelvin-Voigt damping; the curvature when
    kv = 0), which the boundary signals read; ``strain1``, ``strain2`` the curvatures κ (strain energy).
    """

    kappa1: np.ndarray   # (N1+1,)
    kappa2: np.ndarray   # (N2+1,)
    M1: np.ndarray
    M2: np.ndarray
    S1: np.ndarray       # (N1-1,)
    S2: np.ndarray       # (N2-1,)
    u1pp_0: float        # u1''(0)   = κ1_0
    u1pp_L: float        # u1''(L1)  = κ1_N
    u1ppp_L: float       # u1'''(L1) = (κ1_N - κ1_{N-1}) / h1
    u2pp_0: float        # u2''(0)   = κ2_0
    u2pp_L: float        # u2''(L2)  = κ2_N
    u2ppp_L: float       # u2'''(L2) = (κ2_N - κ2_{N-1}) / h2
    u2ppp_0: float       # u2'''(0)  = (κ2_1 - κ2_0) / h2
    strain1: np.ndarray  # κ1 (N1+1,)
    strain2: np.ndarray  # κ2 (N2+1,)


def beam_signals(model: Model, st: State) -> BeamSignals:
    """Curvatures, moments, stencils and boundary signals of both links (docs/model.md §5)."""
    psi1 = st.psi1 if model.rotary else None
    psi2 = st.psi2 if model.rotary else None
    strain1 = curvature(st.u1, model.h1, psi1)
    strain2 = curvature(st.u2, model.h2, psi2)
    kappa1, kappa2 = strain1, strain2
    if model.kv1:  # Kelvin-Voigt: the moment of the strain rate, the same stencil on the rates
        kappa1 = strain1 + model.kv1 * curvature(st.v1, model.h1, st.dpsi1 if model.rotary else None)
    if model.kv2:
        kappa2 = strain2 + model.kv2 * curvature(st.v2, model.h2, st.dpsi2 if model.rotary else None)
    M1 = moments(kappa1, model.EI1)
    M2 = moments(kappa2, model.EI2)
    N1, N2 = model.N1, model.N2
    return BeamSignals(
        kappa1=kappa1, kappa2=kappa2, M1=M1, M2=M2,
        S1=stencil(M1, model.h1), S2=stencil(M2, model.h2),
        u1pp_0=float(kappa1[0]), u1pp_L=float(kappa1[N1]),
        u1ppp_L=float((kappa1[N1] - kappa1[N1 - 1]) / model.h1),
        u2pp_0=float(kappa2[0]), u2pp_L=float(kappa2[N2]),
        u2ppp_L=float((kappa2[N2] - kappa2[N2 - 1]) / model.h2),
        u2ppp_0=float((kappa2[1] - kappa2[0]) / model.h2), strain1=strain1, strain2=strain2)


# =====================================================================================================
# 4. Kinematics (docs/model.md §2)
# =====================================================================================================
def z1E_dot(model: Model, st: State) -> float:
    """Absolute transverse tip velocity of link 1, ż1E = L1 θ̇1 + u̇1(L1)  (5)."""
    return model.L1 * st.dtheta1 + float(st.v1[-1])


def z2E_dot(model: Model, st: State, z1E_dot_value: float) -> float:
    """Absolute tip velocity of link 2, ż2E = L2 (θ̇1 + θ̇2) + u̇2(L2) + ż1E cos θ2  (6), (26)."""
    return (model.L2 * (st.dtheta1 + st.dtheta2) + float(st.v2[-1])
            + z1E_dot_value * math.cos(st.theta2))


def effective_mass(model: Model, theta2: float) -> float:
    """a = rho2 L2 sin²θ2 + m2 + mt sin²θ2 with the TRUE m2, mt  (17)."""
    s = math.sin(theta2)
    return model.rho2 * model.L2 * s * s + model.m2 + model.mt * s * s


def effective_mass_rate(model: Model, theta2: float, dtheta2: float) -> float:
    """ȧ = (rho2 L2 + mt) sin 2θ2 θ̇2 (time derivative of (17))."""
    return (model.rho2 * model.L2 + model.mt) * math.sin(2.0 * theta2) * dtheta2


def coupling_C(model: Model, st: State, sig: BeamSignals, f2: float) -> float:
    """C(t) = EI2 ḃ1 + ḃ2 = cos θ2 (EI2 u2'''(0) + f2) - sin θ2 θ̇2 (EI2 I1 + I2)  from (18)-(19)."""
    return (math.cos(st.theta2) * (model.EI2 * sig.u2ppp_0 + f2)
            - math.sin(st.theta2) * st.dtheta2 * (model.EI2 * st.I1 + st.I2))


class Kinematics(NamedTuple):
    z1E_dot: float
    z2E_dot: float
    a: float
    a_dot: float


def kinematics(model: Model, st: State) -> Kinematics:
    """Tip velocities (5)-(6), a (17) and ȧ at one state."""
    z1 = z1E_dot(model, st)
    return Kinematics(z1E_dot=z1, z2E_dot=z2E_dot(model, st, z1),
                      a=effective_mass(model, st.theta2),
                      a_dot=effective_mass_rate(model, st.theta2, st.dtheta2))


# =====================================================================================================
# 5. Controllers (docs/model.md §4): algebraic in the state; f2, then f1, then τ1, τ2
# =====================================================================================================
class Inputs(NamedTuple):
    tau1: float
    tau2: float
    f1: float
    f2: float
    a_hat: float
    dW: np.ndarray     # Ẇ (K,), empty unless "rbf"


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


CONTROLLERS: Dict[str, Callable[[Model, State, BeamSignals, Kinematics], Inputs]] = {
    "rbf": controller_rbf,
    "boundary": controller_boundary,
    "adaptive": controller_adaptive,
    "identifier": controller_identifier,
    "pd": controller_pd,
    "none": controller_none,
}


#: The built-in laws, in the core's registry order (tests check it against flexarm._core.CONTROLLERS).
CONTROLLER_KINDS = tuple(CONTROLLERS)


def controller_inputs(model: Model, st: State, sig: BeamSignals, kin: Kinematics) -> Inputs:
    """The inputs (τ1, τ2, f1, f2), â and Ẇ of the configured controller."""
    return CONTROLLERS[model.kind](model, st, sig, kin)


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


#: The measurement vector a law from outside the core reads, in the core's order (tests check the
#: two agree: flexarm._core.MEASUREMENTS).
MEASUREMENTS = ("theta1", "theta2", "dtheta1", "dtheta2", "e1", "e2", "de1", "de2", "u1E", "u2E",
                "z1E_dot", "z2E_dot", "u1pp0", "u1ppL", "u1pppL", "u2pp0", "u2ppL", "u2pppL", "u2ppp0",
                "I1", "I2", "b1", "b2", "a", "a_dot")


def measurements(model: Model, y: np.ndarray) -> np.ndarray:
    """The measurement vector of :data:`MEASUREMENTS` at a state (step reference: ė = θ̇)."""
    st = unpack_state(model, y)
    sig = beam_signals(model, st)
    kin = kinematics(model, st)
    c2 = math.cos(st.theta2)
    values = dict(theta1=st.theta1, theta2=st.theta2, dtheta1=st.dtheta1, dtheta2=st.dtheta2,
                  e1=st.theta1 - model.theta1d, e2=st.theta2 - model.theta2d, de1=st.dtheta1, de2=st.dtheta2,
                  u1E=float(st.u1[-1]), u2E=float(st.u2[-1]), z1E_dot=kin.z1E_dot, z2E_dot=kin.z2E_dot,
                  u1pp0=sig.u1pp_0, u1ppL=sig.u1pp_L, u1pppL=sig.u1ppp_L, u2pp0=sig.u2pp_0,
                  u2ppL=sig.u2pp_L, u2pppL=sig.u2ppp_L, u2ppp0=sig.u2ppp_0, I1=st.I1, I2=st.I2,
                  b1=c2 * st.I1, b2=c2 * st.I2, a=kin.a, a_dot=kin.a_dot)
    return np.array([values[name] for name in MEASUREMENTS])


# =====================================================================================================
# 7. Lyapunov function (65)-(68) without its network terms (docs/model.md §7)
# =====================================================================================================
def _trapezoid_weights(N: int, h: float) -> np.ndarray:
    w = np.full(N + 1, h)
    w[0] = w[N] = h / 2.0
    return w


def _lumped_mass_weights(N: int, h: float) -> np.ndarray:
    """Kinetic-energy weights = the plant's lumped masses / rho: h inside, h/2 at both ends.

    Link 2's root half cell rides on link 1's tip (its mass is in the tip equation (12), see
    :func:`root_half_cell`); link 1's root does not move.  With these weights dV/dt is exactly the
    discrete (70), with ȧ + μ̇ in place of ȧ.
    """
    w = np.full(N + 1, h)
    w[0] = h / 2.0
    w[N] = h / 2.0
    return w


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
# 8. Jacobian and integrators (docs/model.md §6)
# =====================================================================================================
def finite_difference_jacobian(F: Callable[[np.ndarray], np.ndarray], y: np.ndarray,
                               F0: Optional[np.ndarray] = None) -> np.ndarray:
    """Dense forward-difference Jacobian; column i uses the step d_i = sqrt(eps) max(1, |y_i|)."""
    y = np.asarray(y, dtype=float)
    f0 = F(y) if F0 is None else F0
    n = y.size
    J = np.empty((f0.size, n))
    yp = y.copy()
    for i in range(n):
        d = SQRT_EPS * max(1.0, abs(float(y[i])))
        yp[i] = y[i] + d
        J[:, i] = (F(yp) - f0) / d
        yp[i] = y[i]
    return J


class ExplicitIntegrator:
    """Symplectic Euler: rates with the accelerations at y_n, then positions with the new rates;
    the first-order states (I, W) by forward Euler with their rates at y_n."""

    name = "explicit"

    def __init__(self, model: Model, dt: float) -> None:
        self.model = model
        self.dt = dt
        self.newton_iterations = 0
        self.jacobian_updates = 0
        self.max_newton_iterations = 0

    def invalidate(self) -> None:
        """The state was changed from outside (nothing is cached)."""

    def step(self, y: np.ndarray, time: float, step: int) -> None:
        """Advance ``y`` (in place) by one step."""
        npos, dt = self.model.npos, self.dt
        F = rhs(self.model, y, time)
        y[npos:2 * npos] += dt * F[npos:2 * npos]      # rates_{n+1} = rates_n + dt acc(y_n)
        y[:npos] += dt * y[npos:2 * npos]              # positions_{n+1} = positions_n + dt rates_{n+1}
        y[2 * npos:] += dt * F[2 * npos:]              # I, W: forward Euler


class TrapezoidalIntegrator:
    """Implicit trapezoidal rule y_{n+1} = y_n + dt/2 (F(y_n) + F(y_{n+1})) solved by a simplified Newton.

    The iteration matrix A = I - dt/2 J (J a finite-difference Jacobian) is factorised (here: inverted)
    once and kept across steps; it is refreshed at y_n when the Newton iteration fails with a Jacobian
    that was not evaluated at y_n in this step, and at the start of the next step after a convergence
    that took more than 2 iterations.  The predictor is one linearly implicit Euler step,
    y_n + A^-1 dt F_n.  The iteration stops when the estimated remaining error eta |delta|, with
    eta = theta/(1 - theta) from the observed contraction theta (the previous step's eta^0.8 on the
    first iteration), is below tol (1 + |y|); it fails when theta >= 0.9.  F(y_{n+1}) is cached as the
    next step's F_n.
    """

    name = "trapezoidal"

    def __init__(self, model: Model, dt: float, tol: float) -> None:
        self.model = model
        self.dt = dt
        self.tol = tol
        self.newton_iterations = 0
        self.jacobian_updates = 0
        self.max_newton_iterations = 0
        self._A_inv: Optional[np.ndarray] = None
        self._stale = True                 # the first step evaluates J at y_0
        self._F_n: Optional[np.ndarray] = None
        self._y_of_F_n: Optional[np.ndarray] = None
        self._eta = 1.0                    # Newton contraction estimate theta/(1-theta), across steps

    def invalidate(self) -> None:
        """The state was changed from outside: drop the cached F_n and refresh J at the next step."""
        self._F_n = None
        self._y_of_F_n = None
        self._stale = True

    def _F(self, y: np.ndarray, t: float) -> np.ndarray:
        return rhs(self.model, y, t)

    def _update_jacobian(self, y_n: np.ndarray, F_n: np.ndarray, t: float) -> None:
        J = finite_difference_jacobian(lambda v: self._F(v, t), y_n, F_n)
        A = np.eye(y_n.size) - 0.5 * self.dt * J
        self._A_inv = np.linalg.inv(A)
        self._stale = False
        self.jacobian_updates += 1

    def step(self, y: np.ndarray, time: float, step: int) -> None:
        """Advance ``y`` (in place) by one step; raises NumericalInstabilityError if Newton fails."""
        dt, tol = self.dt, self.tol
        y_n = y.copy()
        if self._F_n is None or self._y_of_F_n is None or not np.array_equal(self._y_of_F_n, y_n):
            self._F_n = self._F(y_n, time)  # the state was written from outside since the last step
        F_n = self._F_n
        fresh = False                      # J evaluated at y_n in this step?
        if self._stale or self._A_inv is None:
            self._update_jacobian(y_n, F_n, time)
            fresh = True
        iterations = 0
        while True:
            # predictor: one linearly implicit Euler step = the first simplified-Newton iterate from
            # y_n, whose residual -dt F_n is known (a solve, no evaluation of F)
            assert self._A_inv is not None
            yk = y_n + self._A_inv @ (dt * F_n)
            eta = max(self._eta, EPS) ** 0.8   # contraction estimate carried over from the last step
            converged = False
            previous = math.inf
            k = 0
            norm = math.inf
            for k in range(1, NEWTON_MAX_ITERATIONS + 1):
                G = yk - y_n - 0.5 * dt * (F_n + self._F(yk, time + dt))
                delta = -(self._A_inv @ G)
                yk += delta
                iterations += 1
                norm = float(np.abs(delta).max())
                scaled = norm / (tol * (1.0 + float(np.abs(yk).max())))
                if not math.isfinite(scaled):
                    break
                if k >= 2:
                    theta = scaled / previous
                    if theta >= NEWTON_CONTRACTION:
                        break
                    eta = theta / (1.0 - theta)
                if eta * scaled <= 1.0:     # estimated remaining error eta |delta| <= tol (1 + |y|)
                    converged = True
                    self._eta = eta
                    break
                previous = scaled
            if converged:
                break
            if not fresh:
                self._update_jacobian(y_n, F_n, time)
                fresh = True
                continue
            self.newton_iterations += iterations
            self.max_newton_iterations = max(self.max_newton_iterations, iterations)
            raise NumericalInstabilityError(
                f"Newton iteration did not converge in the step from t = {time:.6g} s (step {step}): "
                f"last correction |delta| = {norm:.3g} after {k} iterations with a fresh Jacobian; "
                f"hint: reduce time.dt", time=time, step=step, component="newton", value=norm)
        self.newton_iterations += iterations
        self.max_newton_iterations = max(self.max_newton_iterations, iterations)
        if k > NEWTON_STALE_AFTER:
            self._stale = True
        y[:] = yk
        self._F_n = self._F(y, time + dt)  # F_{n+1}, the next step's F_n
        self._y_of_F_n = y.copy()


class AdaptiveIntegrator:
    """TR-BDF2 with error control, the twin of the core's AdaptiveIntegrator (docs/model.md §6).

    As a stiffly accurate ESDIRK with d = 1 - √2/2 and w = √2/4: c = (0, 2d, 1),
    A = [[0, 0, 0], [d, d, 0], [w, w, d]], b = (w, w, d); the third-order bhat = ((1 - w)/3,
    (3w + 1)/3, d/3) gives the error estimate h Σ (b - bhat)_i k_i, filtered through (I - d h J)^-1
    and measured in the weighted RMS norm with weights 1/(atol + rtol max(|y_n|, |y_n+1|)); a step is
    accepted when it is at most 1.  Each implicit stage is solved by a simplified Newton iteration
    with A = I - d h J, converged when the estimated remaining error eta |dz| (eta = theta/(1 - theta))
    is below kappa = max(10 eps/rtol, min(0.03, sqrt(rtol))) in the norm with the step's starting
    weights.  J is kept across steps and refreshed (at the step's start, with F evaluated afresh) when
    an iteration contracts slowly (theta > 0.5 or more than 3 iterations) or fails with an older J;
    a failure with a fresh J quarters the step.  The next step size is PI-controlled,
    h (0.9 err^(-0.7/3) err_prev^(0.4/3)) within [0.2, 5], never growing after a rejection, kept
    when the factor lies in [0.8, 1.2] (so A need not be factorised again).  Dense output is the cubic
    Hermite interpolant of the step's end values and slopes.
    """

    name = "adaptive"
    D = 1.0 - math.sqrt(2.0) / 2.0
    W = math.sqrt(2.0) / 4.0
    B = (W, W, D)
    B_HAT = ((1.0 - W) / 3.0, (3.0 * W + 1.0) / 3.0, D / 3.0)
    ORDER = 3.0

    def __init__(self, model: Model, dt: float, rtol: float, atol: float, max_step: float) -> None:
        self.model = model
        self.dt = dt
        self.rtol, self.atol = float(rtol), float(atol)
        self.max_step = float(max_step) if max_step > 0 else math.inf
        self.kappa = max(10.0 * EPS / self.rtol, min(0.03, math.sqrt(self.rtol)))
        self.h = float(dt)                 # the proposed next step
        self.err_prev = 1e-4
        self.eta = 1.0
        self.rejected_last = False
        self.fresh_j = False
        self.stale_j = True
        self.t = 0.0
        self.t_prev = 0.0
        self._J: Optional[np.ndarray] = None
        self._A_inv: Optional[np.ndarray] = None
        self._c: Optional[float] = None
        self._ends: Optional[Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = None
        self.step_ends: List[float] = []
        self.step_sizes: List[float] = []
        self.newton_iterations = 0
        self.jacobian_updates = 0
        self.factorizations = 0
        self.max_newton_iterations = 0
        self.retries = 0
        self.accepted = 0
        self.rejected = 0

    def invalidate(self) -> None:
        """Nothing cached: every advance evaluates F at its start."""

    def _F(self, y: np.ndarray, t: float) -> np.ndarray:
        return rhs(self.model, y, t)

    def _refresh_jacobian(self, y: np.ndarray, t: float) -> None:
        f = self._F(y, t)
        self._J = finite_difference_jacobian(lambda v: self._F(v, t), y, f)
        self._A_inv = None
        self.jacobian_updates += 1
        self.fresh_j, self.stale_j = True, False
        self.eta = 1.0

    def _factor(self, h: float) -> None:
        c = self.D * h
        if self._A_inv is not None and self._c == c:
            return
        assert self._J is not None
        self.factorizations += 1
        self.eta = 1.0
        self._A_inv = np.linalg.inv(np.eye(self._J.shape[0]) - c * self._J)
        self._c = c

    def _wrms(self, v: np.ndarray, w: np.ndarray) -> float:
        return float(np.sqrt(np.mean((v * w) ** 2)))

    def _stage(self, t: float, h: float, base: np.ndarray, z: np.ndarray, w: np.ndarray) -> bool:
        eta = max(self.eta, EPS) ** 0.8
        prev = 0.0
        dh = self.D * h
        assert self._A_inv is not None
        for k in range(1, NEWTON_MAX_ITERATIONS + 1):
            g = z - base - dh * self._F(z, t)
            delta = self._A_inv @ g
            z -= delta
            self.newton_iterations += 1
            dn = self._wrms(delta, w) / self.kappa
            if not math.isfinite(dn):
                return False
            if k >= 2:
                theta = dn / prev
                if theta >= NEWTON_CONTRACTION:
                    return False
                if theta > 0.5:
                    self.stale_j = True
                eta = theta / (1.0 - theta)
            if eta * dn <= 1.0:
                self.eta = eta
                self.max_newton_iterations = max(self.max_newton_iterations, k)
                if k > 3:
                    self.stale_j = True
                return True
            prev = dn
        return False

    def _attempt(self, y: np.ndarray, t: float, h: float, k1: np.ndarray):
        """One step from (t, y): (status, err, y_new, k3) with status 'accepted', 'rejected' or 'newton'."""
        self._factor(h)
        w = 1.0 / (self.atol + self.rtol * np.abs(y))
        dh = self.D * h
        base = y + dh * k1
        z = base + dh * k1
        if not self._stage(t + 2.0 * dh, h, base, z, w):
            return "newton", math.nan, None, None
        k2 = (z - base) / dh
        base = y + (self.W * h) * (k1 + k2)
        z = base + dh * k2
        if not self._stage(t + h, h, base, z, w):
            return "newton", math.nan, None, None
        k3 = (z - base) / dh
        e = [b - bh for b, bh in zip(self.B, self.B_HAT)]
        est = h * (e[0] * k1 + e[1] * k2 + e[2] * k3)
        assert self._A_inv is not None
        filt = self._A_inv @ est
        w = 1.0 / (self.atol + self.rtol * np.maximum(np.abs(y), np.abs(z)))
        err = self._wrms(filt, w)
        return ("accepted" if err <= 1.0 else "rejected"), err, z, k3

    def advance(self, y: np.ndarray, t: float, t_end: float,
                on_step: Optional[Callable[[float, float], bool]] = None) -> bool:
        """Advance y (in place) from t to exactly t_end; ``on_step(t0, t1)`` after each accepted step
        (returning False stops).  Raises NumericalInstabilityError when the step size underflows."""
        self.t = t
        if not t_end > t:
            return True
        k1 = self._F(y, t)
        if self._J is None or self.stale_j:
            self._refresh_jacobian(y, t)
        else:
            self.fresh_j = False
        while self.t < t_end:
            if self.stale_j:
                self._refresh_jacobian(y, self.t)
            remaining = t_end - self.t
            h = min(self.h, self.max_step)
            last = False
            if h >= remaining * (1.0 - 1e-12):
                h, last = remaining, True
            elif h > 0.5 * remaining:
                h = 0.5 * remaining
            shortened = h < min(self.h, self.max_step)
            status, err, y_new, k3 = self._attempt(y, self.t, h, k1)
            if status != "accepted":
                self.rejected += 1
                if status == "newton" and not self.fresh_j:
                    self.retries += 1
                    self._refresh_jacobian(y, self.t)
                    continue
                fac = 0.25 if status == "newton" or not math.isfinite(err) else \
                    max(0.2, 0.9 * err ** (-1.0 / self.ORDER))
                self.h = h * min(fac, 0.9)
                self.rejected_last = True
                if self.h < max(1e-12, 64.0 * EPS * abs(self.t)):
                    why = ("the Newton iteration does not converge" if status == "newton"
                           else f"the error test cannot be met (error norm {err:g})")
                    raise NumericalInstabilityError(
                        f"the adaptive step size fell to {self.h:g} s at t = {self.t:.6g} s: {why}; "
                        f"check the gains, or loosen time.rtol / time.atol",
                        time=self.t, step=-1, component="step_size", value=self.h)
                continue
            assert y_new is not None and k3 is not None
            self.accepted += 1
            self._ends = (y.copy(), k1, y_new.copy(), k3)
            y[:] = y_new
            k1 = k3
            self.t_prev = self.t
            self.t = t_end if last else self.t + h
            self.step_ends.append(self.t)
            self.step_sizes.append(h)
            e = max(err, 1e-10)
            fac = 0.9 * e ** (-0.7 / self.ORDER) * self.err_prev ** (0.4 / self.ORDER)
            fac = min(5.0, max(0.2, fac))
            if self.rejected_last:
                fac = min(fac, 1.0)
            hn = h * fac
            if 0.8 * h <= hn <= 1.2 * h:
                hn = h
            self.h = max(hn, self.h) if shortened else hn
            self.err_prev = max(err, 1e-4)
            self.rejected_last = False
            self.fresh_j = False
            if on_step is not None and on_step(self.t_prev, self.t) is False:
                return False
        return True

    def interpolate(self, tq: float) -> np.ndarray:
        """The dense output at tq in the last accepted step (cubic Hermite)."""
        assert self._ends is not None
        y0, f0, y1, f1 = self._ends
        h = self.t - self.t_prev
        s = (tq - self.t_prev) / h if h > 0 else 1.0
        h00, h10 = (1 + 2 * s) * (1 - s) ** 2, s * (1 - s) ** 2
        h01, h11 = s * s * (3 - 2 * s), s * s * (s - 1)
        return h00 * y0 + h10 * h * f0 + h01 * y1 + h11 * h * f1

    def step(self, y: np.ndarray, time: float, step: int) -> None:
        """One grid interval [time, time + dt] by as many accepted steps as the error control needs."""
        self.advance(y, time, time + self.dt)


# =====================================================================================================
# 9. Explicit stability limit (docs/model.md §6)
# =====================================================================================================
def amplification_matrix(model: Model, J0: np.ndarray, dt: float) -> np.ndarray:
    """One-step amplification matrix M(dt) of the explicit scheme linearised with J0 = dF/dy.

    With q = positions, v = rates, z = (I, W) and the blocks a_q a_v a_z (acceleration rows) and
    c_q c_v c_z (z rows):
        M = [[I + dt² a_q, dt I + dt² a_v, dt² a_z],
             [dt a_q,      I + dt a_v,     dt a_z ],
             [dt c_q,      dt c_v,         I + dt c_z]]
    """
    npos, n = model.npos, model.n_state
    q, v, z = slice(0, npos), slice(npos, 2 * npos), slice(2 * npos, n)
    a_q, a_v, a_z = J0[v, q], J0[v, v], J0[v, z]
    c_q, c_v, c_z = J0[z, q], J0[z, v], J0[z, z]
    Ip, Iz = np.eye(npos), np.eye(n - 2 * npos)
    M = np.empty((n, n))
    M[q, q] = Ip + dt * dt * a_q
    M[q, v] = dt * Ip + dt * dt * a_v
    M[q, z] = dt * dt * a_z
    M[v, q] = dt * a_q
    M[v, v] = Ip + dt * a_v
    M[v, z] = dt * a_z
    M[z, q] = dt * c_q
    M[z, v] = dt * c_v
    M[z, z] = Iz + dt * c_z
    return M


def spectral_radius(model: Model, J0: np.ndarray, dt: float) -> float:
    """rho(M(dt)) by numpy.linalg.eigvals."""
    return float(np.max(np.abs(np.linalg.eigvals(amplification_matrix(model, J0, dt)))))


def explicit_stable(model: Model, J0: np.ndarray, dt: float) -> bool:
    """Is dt stable for the explicit scheme: rho(M(dt)) <= (1 + 1e-4) exp(g dt), with g as in
    :func:`explicit_stability_limit`?  One eigenvalue problem when rho <= 1 + 1e-4 (enough whatever
    g >= 0), one more for g otherwise."""
    r = math.log(spectral_radius(model, J0, dt))
    if r <= math.log1p(STABILITY_TOL):
        return True
    growth = max(0.0, float(np.max(np.linalg.eigvals(J0).real)))
    return r <= math.log1p(STABILITY_TOL) + growth * dt


def explicit_stability_limit(model: Model, J0: np.ndarray) -> float:
    """Largest dt with rho(M(dt)) <= (1 + 1e-4) exp(g dt): bracket by doubling or halving from
    2 / max|eig(J0)|, then bisect to a relative width of 1e-6.  g = max(0, max Re eig(J0)) is the linearisation's own growth rate
    (zero for the controlled cases; positive, e.g., for rotary tips under "pd"), so the test asks that
    the scheme not amplify faster than the dynamics do.  Returns 0.0 below 1e-12 s and inf beyond 1e6 s."""
    growth = max(0.0, float(np.max(np.linalg.eigvals(J0).real)))   # an unstable linearisation may grow

    def stable(dt: float) -> bool:
        return math.log(spectral_radius(model, J0, dt)) <= math.log1p(STABILITY_TOL) + growth * dt

    # bracket around 2 / max|eig(J0)| (the limit of an undamped oscillator), then bisect
    eig = np.linalg.eigvals(J0)
    fastest = float(np.max(np.abs(eig)))
    guess = 2.0 / fastest if fastest > 0 else 1.0
    if stable(guess):
        lo, hi = guess, 2.0 * guess
        while stable(hi):
            lo, hi = hi, 2.0 * hi
            if hi > 1e6:               # stable for every step size tried
                return math.inf
    else:
        lo, hi = 0.5 * guess, guess
        while not stable(lo):
            lo, hi = 0.5 * lo, lo
            if lo < 1e-12:
                return 0.0
    while hi - lo > STABILITY_RTOL * lo:
        mid = 0.5 * (lo + hi)
        if stable(mid):
            lo = mid
        else:
            hi = mid
    return lo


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


# =====================================================================================================
# Recording (docs/model.md §7; flexarm.results)
# =====================================================================================================
class _Recorder:
    """Preallocated record rows of one run."""

    def __init__(self, model: Model, rows: int) -> None:
        K = model.K
        self.model = model
        self.n = 0
        self.t = np.zeros(rows)
        self.theta = np.zeros((rows, 2))
        self.dtheta = np.zeros((rows, 2))
        self.u1 = np.zeros((rows, model.N1 + 1))
        self.u2 = np.zeros((rows, model.N2 + 1))
        self.tip = np.zeros((rows, 2))
        self.tip_velocity = np.zeros((rows, 2))
        self.tau = np.zeros((rows, 2))
        self.f = np.zeros((rows, 2))
        self.a = np.zeros(rows)
        self.a_hat = np.zeros(rows)
        self.W = np.zeros((rows, K))
        self.b = np.zeros((rows, 2))
        self.V = np.zeros(rows)
        self.dissipation = np.zeros(rows)
        self.disturbance_power = np.zeros(rows)

    def record(self, y: np.ndarray, time: float) -> None:
        m, i = self.model, self.n
        st, _, kin, inp = evaluate(m, y)
        self.t[i] = time
        self.theta[i] = (st.theta1, st.theta2)
        self.dtheta[i] = (st.dtheta1, st.dtheta2)
        self.u1[i, 1:] = st.u1
        self.u2[i, 1:] = st.u2
        self.tip[i] = (st.u1[-1], st.u2[-1])
        self.tip_velocity[i] = (kin.z1E_dot, kin.z2E_dot)
        self.tau[i] = (inp.tau1, inp.tau2)
        self.f[i] = (inp.f1, inp.f2)
        self.a[i] = kin.a
        self.a_hat[i] = inp.a_hat
        self.W[i] = st.W
        c2 = math.cos(st.theta2)
        self.b[i] = (c2 * st.I1, c2 * st.I2)                       # (18), (19)
        self.V[i] = lyapunov(m, y)
        self.dissipation[i] = dissipation(m, y)
        self.disturbance_power[i] = disturbance_power(m, y, time)
        self.n = i + 1

    def results(self, config: Any, diagnostics: Dict[str, Any]):
        from flexarm.results import Results

        n = self.n
        return Results(
            t=self.t[:n], theta=self.theta[:n], dtheta=self.dtheta[:n],
            x1=self.model.x1.copy(), x2=self.model.x2.copy(), u1=self.u1[:n], u2=self.u2[:n],
            tip=self.tip[:n], tip_velocity=self.tip_velocity[:n], tau=self.tau[:n], f=self.f[:n],
            a=self.a[:n], a_hat=self.a_hat[:n], W=self.W[:n], b=self.b[:n], V=self.V[:n],
            dissipation=self.dissipation[:n], disturbance_power=self.disturbance_power[:n],
            config=config, diagnostics=diagnostics)


# =====================================================================================================
# Simulator (the interface of flexarm.Simulator)
# =====================================================================================================
class Simulator:
    """NumPy twin of the compiled simulator: same interface, same discrete equations.

    ``Simulator(config, check_stability=True)``; with the explicit integrator an unstable ``time.dt``
    (:func:`explicit_stable` at the linearisation at the initial state) raises ``ValueError``, which
    states the stability limit, unless ``check_stability=False``.
    """

    def __init__(self, config: Any, check_stability: bool = True) -> None:
        ctl = getattr(config, "control", None)
        if (ctl is not None and (ctl.period > 0 or ctl.tau_max != math.inf or ctl.f_max != math.inf)) or \
                getattr(config.target, "profile", "step") != "step":
            raise ValueError("the NumPy reference implements the paper's continuous-time law with a "
                             "step reference only: control.period = 0, no saturation limits, "
                             "target.profile = 'step' (use flexarm.Simulator for sampled-data control)")
        self._config = config
        self._model = build_model(config)
        self._payload_models: Dict[float, Model] = {self._model.mt: self._model}
        self._layout = state_layout(self._model)
        self._names = component_names(self._model)
        tcfg = config.time
        if tcfg.integrator not in INTEGRATORS:
            raise ValueError(f"time.integrator: expected one of {INTEGRATORS}, got {tcfg.integrator!r}")
        self._dt = float(tcfg.dt)
        if not (self._dt > 0.0 and math.isfinite(self._dt)):
            raise ValueError(f"time.dt: expected a positive finite step (s), got {tcfg.dt!r}")
        stride = getattr(config, "record_stride", None)
        if stride is None:
            stride = round(float(tcfg.record_every) / self._dt)
        self._stride = max(1, int(stride))
        self._y0 = initial_state(self._model)
        self._y = self._y0.copy()
        self._time = 0.0
        self._steps = 0
        self._t_ref, self._steps_ref = 0.0, 0      # time = t_ref + (steps - steps_ref) dt
        self._limit: Optional[float] = None
        self._J0: Optional[np.ndarray] = None
        self._onsets: List[float] = []
        if tcfg.integrator == "explicit":
            self._integrator: Any = ExplicitIntegrator(self._model, self._dt)
            # the step itself is tested (one eigenvalue problem); the limit only words the error
            if check_stability and not all(explicit_stable(m, self._jacobian_of(m), self._dt)
                                           for m in self._payload_variants()):
                limit = self.stability_limit()
                if self._dt > limit:
                    raise ValueError(
                        f"time.dt = {self._dt:g} s exceeds the stability limit {limit:.6g} s of the "
                        f"explicit scheme (linearisation at the initial state); hint: use "
                        f"time.dt <= {limit:.6g} s or time.integrator = 'trapezoidal'")
                radius = spectral_radius(self._model, self._initial_jacobian(), self._dt)
                raise ValueError(
                    f"time.dt = {self._dt:g} s is unstable for the explicit scheme (spectral radius "
                    f"{radius:.6g} of its one-step amplification matrix) although dt = {limit:.6g} s "
                    f"is stable (linearisation at the initial state); hint: use another time.dt or "
                    f"time.integrator = 'trapezoidal'")
        elif tcfg.integrator == "adaptive":
            self._integrator = AdaptiveIntegrator(self._model, self._dt, float(tcfg.rtol), float(tcfg.atol),
                                                  float(tcfg.max_step))
            self._onsets = sorted(t for c in self._model.disturbance.values() for t in c.breaks())
        else:
            self._integrator = TrapezoidalIntegrator(self._model, self._dt, float(tcfg.newton_tol))

    # ------------------------------------------------------------------ properties
    @property
    def config(self) -> Any:
        return self._config

    @property
    def model(self) -> Model:
        return self._model

    @property
    def n_state(self) -> int:
        return self._model.n_state

    @property
    def layout(self) -> Dict[str, slice]:
        return dict(self._layout)

    @property
    def component_names(self) -> List[str]:
        return list(self._names)

    @property
    def time(self) -> float:
        return self._time

    @property
    def steps(self) -> int:
        return self._steps

    @property
    def state(self) -> np.ndarray:
        """The whole state vector (a view: writing to it changes the simulation)."""
        return self._y

    @property
    def theta(self) -> np.ndarray:
        return self._y[self._layout["theta"]]

    @property
    def dtheta(self) -> np.ndarray:
        return self._y[self._layout["dtheta"]]

    @property
    def u1(self) -> np.ndarray:
        return self._y[self._layout["u1"]]

    @property
    def u2(self) -> np.ndarray:
        return self._y[self._layout["u2"]]

    @property
    def v1(self) -> np.ndarray:
        return self._y[self._layout["v1"]]

    @property
    def v2(self) -> np.ndarray:
        return self._y[self._layout["v2"]]

    @property
    def I(self) -> np.ndarray:  # noqa: E743 - the paper's symbol
        return self._y[self._layout["I"]]

    @property
    def W(self) -> np.ndarray:
        return self._y[self._layout["W"]]

    # ------------------------------------------------------------------ state and evaluation
    def _check_vector(self, y: Any, what: str) -> np.ndarray:
        y = np.asarray(y, dtype=float)
        if y.shape != (self.n_state,):
            raise ValueError(f"{what}: expected a state vector of shape ({self.n_state},), got {y.shape}")
        return y

    def set_state(self, y: Any, time: Optional[float] = None) -> None:
        """Overwrite the state (copied into the simulator's buffer) and optionally the time."""
        self._y[:] = self._check_vector(y, "set_state")
        if time is not None:
            self._time = float(time)
        self._t_ref, self._steps_ref = self._time, self._steps
        self._integrator.invalidate()

    def rhs(self, y: Any, t: Optional[float] = None) -> np.ndarray:
        """ẏ = F(t, y) (a new array; t, default the current time, matters for the disturbances)."""
        return rhs(self._model, self._check_vector(y, "rhs"), self._time if t is None else float(t))

    def inputs(self, y: Any, t: Optional[float] = None) -> Dict[str, float]:
        """dict(tau1, tau2, f1, f2, a, a_hat, z1E_dot, z2E_dot) at a state."""
        return inputs(self._model, self._check_vector(y, "inputs"))

    def measurements(self, y: Any = None, t: Optional[float] = None) -> np.ndarray:
        """The measurement vector (order of :data:`MEASUREMENTS`) at a state (default: the current one)."""
        return measurements(self._model, self._y if y is None else self._check_vector(y, "y"))

    def lyapunov(self, y: Any, t: Optional[float] = None) -> float:
        """The Lyapunov function V (J) at a state."""
        return lyapunov(self._model, self._check_vector(y, "lyapunov"))

    def jacobian(self, y: Any, t: Optional[float] = None) -> np.ndarray:
        """Dense finite-difference Jacobian dF/dy at a state."""
        y = self._check_vector(y, "jacobian")
        when = self._time if t is None else float(t)
        return finite_difference_jacobian(lambda v: rhs(self._model, v, when), y)

    def stability_limit(self) -> float:
        """Largest stable dt (s) of the explicit scheme, linearised at the initial state (cached); the
        smallest over every payload of plant.mt_schedule."""
        if self._limit is None:
            self._limit = min(explicit_stability_limit(m, self._jacobian_of(m)) for m in self._payload_variants())
        return self._limit

    def _payload_variants(self) -> List[Model]:
        """The model with each payload the run carries (plant.mt first)."""
        return [with_payload(self._model, mt)
                for mt in (self._model.mt, *(v for _, v in self._model.mt_schedule))]

    def _jacobian_of(self, model: Model) -> np.ndarray:
        if model is self._model:
            return self._initial_jacobian()
        return finite_difference_jacobian(lambda v: rhs(model, v), self._y0)

    def _initial_jacobian(self) -> np.ndarray:
        if self._J0 is None:
            self._J0 = finite_difference_jacobian(lambda v: rhs(self._model, v), self._y0)
        return self._J0

    # ------------------------------------------------------------------ time stepping
    def _check_blowup(self) -> None:
        self._check_blowup_at(self._time, self._steps)

    def _check_blowup_at(self, time: float, step: int) -> None:
        y = self._y
        if np.abs(y).max() <= BLOWUP_LIMIT:        # False also for nan
            return
        bad = ~(np.abs(y) <= BLOWUP_LIMIT)
        i = int(np.argmax(bad))
        value = float(y[i])
        what = "became non-finite" if not math.isfinite(value) else f"exceeded {BLOWUP_LIMIT:g} in magnitude"
        raise NumericalInstabilityError(
            f"state {what} at t = {time:.6g} s (step {step}): "
            f"component {self._names[i]} = {value:g}",
            time=time, step=step, component=self._names[i], value=value)

    def _model_at(self, t: float) -> Model:
        """The model with the payload in effect at t (plant.mt_schedule), cached per mass."""
        mt = payload_at(self._model, t)
        if mt not in self._payload_models:
            self._payload_models[mt] = with_payload(self._model, mt)
        return self._payload_models[mt]

    def _advance(self) -> None:
        if self._model.mt_schedule:  # the payload of this step's interval: changes fall on step boundaries
            m = self._model_at(self._time + 0.5 * self._dt)
            if m is not self._integrator.model:
                self._integrator.model = m
                self._integrator.invalidate()
        self._integrator.step(self._y, self._time, self._steps)
        self._steps += 1
        self._time = self._t_ref + (self._steps - self._steps_ref) * self._dt
        self._check_blowup()

    def step(self, n: int = 1) -> None:
        """Advance n steps (no recording)."""
        if int(n) > 0:
            self._check_blowup()
        if isinstance(self._integrator, AdaptiveIntegrator):
            self._adaptive_span(int(n), None)
            return
        for _ in range(int(n)):
            self._advance()

    def _adaptive_span(self, n_steps: int, rec: Optional["_Recorder"]) -> None:
        """Advance n_steps grid steps adaptively (as the core's Simulator::advance_adaptive): segments
        end at payload changes and the end of the call, and steps also stop at disturbance onsets; the
        records at the grid times a step passes come from the dense output."""
        integ = self._integrator
        dt, stride = self._dt, self._stride
        origin = self._t_ref - self._steps_ref * dt          # time = origin + steps dt
        end = self._steps + n_steps
        passed = self._steps
        try:
            while self._steps < end:
                stop = end
                for tc, _ in self._model.mt_schedule:
                    k = int(math.ceil((tc - origin) / dt - 1e-9))
                    if self._steps < k < stop:
                        stop = k
                model = self._model_at(self._time + 0.5 * dt)
                integ.model = model
                passed = self._steps
                ta, tb = self._time, origin + stop * dt

                def on_step(t0: float, t1: float) -> bool:
                    nonlocal passed
                    k1 = min(stop - 1, int(math.floor((t1 - origin) / dt + 1e-9)))
                    self._check_blowup_at(t1, max(passed, k1))
                    if rec is not None:
                        for k in range((passed // stride + 1) * stride, k1 + 1, stride):
                            rec.model = model
                            rec.record(integ.interpolate(origin + k * dt), origin + k * dt)
                    passed = max(passed, k1)
                    return True

                for to in self._onsets:
                    if ta + 1e-12 < to < tb - 1e-12:
                        integ.advance(self._y, ta, to, on_step)
                        ta = to
                integ.advance(self._y, ta, tb, on_step)
                self._steps = stop
                self._time = origin + stop * dt
                self._check_blowup()
                if rec is not None and self._steps % stride == 0:
                    rec.model = self._model_at(self._time)
                    rec.record(self._y, self._time)
        except NumericalInstabilityError:
            # the state is the last accepted step's: the time follows it
            self._steps = passed
            self._time = integ.t
            self._t_ref, self._steps_ref = self._time, self._steps
            raise

    def _diagnostics(self, wall_time: float) -> Dict[str, Any]:
        integ = self._integrator
        return dict(integrator=integ.name, dt=self._dt, steps=self._steps,
                    stability_limit=self._limit,       # computed on request (or for a refusal)
                    newton_iterations=integ.newton_iterations,
                    jacobian_updates=integ.jacobian_updates,
                    max_newton_iterations=integ.max_newton_iterations,
                    accepted_steps=getattr(integ, "accepted", self._steps),
                    rejected_steps=getattr(integ, "rejected", 0),
                    wall_time=wall_time, backend="numpy")

    def run(self, duration: Optional[float] = None):
        """Run to ``config.time.duration`` (or ``duration`` more seconds) and return the Results.

        A row is recorded at the start when steps == 0 and after each step that makes steps a multiple
        of the record stride.  Newton statistics are totals since construction.
        """
        if duration is None:               # up to the configured duration
            duration = max(0.0, float(self._config.time.duration) - self._time)
        if not (duration >= 0.0 and math.isfinite(duration)):
            raise ValueError(f"duration = {duration!r} is out of range: expected a finite number >= 0 s")
        n_steps = int(math.ceil(float(duration) / self._dt - 1e-9))   # as the core: ceil(d/dt - 1e-9)
        s0, stride = self._steps, self._stride
        rows = (1 if s0 == 0 else 0) + (s0 + n_steps) // stride - s0 // stride
        rec = _Recorder(self._model, rows)
        start = _time.perf_counter()
        self._check_blowup()               # a state written from outside is reported as itself
        if s0 == 0:
            rec.model = self._model_at(self._time)
            rec.record(self._y, self._time)
        try:
            if isinstance(self._integrator, AdaptiveIntegrator):
                self._adaptive_span(n_steps, rec)
            for _ in range(0 if isinstance(self._integrator, AdaptiveIntegrator) else n_steps):
                self._advance()
                if self._steps % stride == 0:
                    rec.model = self._model_at(self._time)  # a record shows the payload from its time on
                    rec.record(self._y, self._time)
        except NumericalInstabilityError as err:
            err.partial_results = rec.results(self._config,
                                              self._diagnostics(_time.perf_counter() - start))
            raise
        wall = _time.perf_counter() - start
        return rec.results(self._config, self._diagnostics(wall))

    def __repr__(self) -> str:
        return (f"Simulator(backend='numpy', integrator={self._integrator.name!r}, "
                f"n_state={self.n_state}, t={self._time:g} s, steps={self._steps})")
