"""The NumPy twin of the two-link arm, part 1: the model and its signals (docs/model.md §1-§5).

The immutable :class:`Model` of a configuration's numbers (built by
:func:`flexarm.plants.two_link.plant.build_model`), the disturbances' time courses, the state layout (the
same as the core's), the grid / curvature helpers (κ_j, M_j, the fourth-difference stencil S_j and the
boundary signals u''(0), u''(L), u'''(L), u2'''(0) the controllers read), the kinematics ż1E (5), ż2E (6),
a (17), ȧ, C(t) = EI2 ḃ1 + ḃ2 (18)-(19), and the :class:`Inputs` a law returns.  ``flexarm.reference``
(:mod:`flexarm.plants.two_link.twin`) is the whole twin.
"""
from __future__ import annotations

import dataclasses
import math
import threading
from dataclasses import dataclass
from typing import Any, Dict, List, NamedTuple, Optional, Tuple

import numpy as np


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
#: time.newton = "scaled": the share of each component's local error estimate Newton may leave (the
#: core's TrapezoidalIntegrator::kScaledNewton).
SCALED_NEWTON = 0.1

INTEGRATORS = ("trapezoidal", "explicit", "adaptive", "radau", "dop853")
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
    # "linear": the law of the [linear] section (flexarm.plants.linear_law), else None
    linear: Any = None


def break_inside(model: Any, t: float, dt: float) -> Optional[float]:
    """A disturbance onset or payload change strictly inside the step (t, t + dt), beyond 1e-9 dt of its
    ends, or None.  The core splits such a step there (cpp/src/simulator.cpp: step_through_breaks); the
    twin steps on its grid only and refuses it (its runs are the core's on-grid cases)."""
    margin = 1e-9 * dt
    times = [b for c in model.disturbance.values() for b in c.breaks()] + [w for w, _ in model.mt_schedule]
    inside = [b for b in times if t + margin < b < t + dt - margin]
    return min(inside) if inside else None


def refuse_break_inside(model: Any, t: float, dt: float) -> None:
    """ValueError naming the break when :func:`break_inside` finds one."""
    b = break_inside(model, t, dt)
    if b is not None:
        raise ValueError(f"a disturbance onset or payload change at t = {b:.9g} s falls inside the step from "
                         f"t = {t:.9g} s (dt = {dt:g} s): the NumPy twin steps on its grid only; flexarm.Simulator "
                         "splits its step there")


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


#: The fixed step under way in this thread, ``_STEPS.step`` = (t0, t1, margin), set by :func:`jump_sides`:
#: a course that jumps at t1 acts there with its left limit, at t0 with its right limit (as the core's
#: System::JumpScope).  Thread-local: twins in different threads step independently.
_STEPS = threading.local()


class jump_sides:
    """``with jump_sides(t0, t1, dt):`` the step from t0 to t1 (within 1e-9 dt of a jump: at it); the step
    of an enclosing scope, if any, is restored on exit."""

    def __init__(self, t0: float, t1: float, dt: float) -> None:
        self.step = (float(t0), float(t1), 1e-9 * float(dt))
        self._outer: Optional[Tuple[float, float, float]] = None

    def __enter__(self) -> None:
        self._outer = getattr(_STEPS, "step", None)
        _STEPS.step = self.step

    def __exit__(self, *exc: Any) -> None:
        _STEPS.step = self._outer


def jump_at(model: Any, t: float, dt: float) -> bool:
    """Whether a disturbance of the model jumps at t (within 1e-9 dt)."""
    return any(abs(b - t) <= 1e-9 * dt for c in model.disturbance.values() for b in c.breaks())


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
        with np.errstate(under="ignore"):  # a denormal frequency's components are 0, as in the core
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
        """The times at which the course is not smooth (as the core's; t = 0 too: a clock set before it
        steps across it)."""
        if self.kind == "series":
            times: Tuple[float, ...] = (self.series[0][0], self.series[-1][0])
        elif self.kind in ("step", "sine", "noise"):
            times = (self.start,)
        else:
            times = ()
        return times

    def value(self, t: float) -> float:
        step = getattr(_STEPS, "step", None)
        if step is not None:  # a fixed step under way: at a jump, the side of it the step's end or start takes
            t0, t1, margin = step
            for b in self.breaks():
                if abs(t - b) <= margin:
                    if abs(t - t1) <= margin:
                        t = math.nextafter(b, -math.inf)
                    elif abs(t - t0) <= margin:
                        t = b  # the right limit: every course is right-continuous
        kind, amp = self.kind, self.amplitude
        if kind == "constant":
            return amp
        if kind == "series":
            ts = self._ts  # type: ignore[attr-defined]
            if t < ts[0] or t >= ts[-1]:  # right-continuous at both ends, as a step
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


def tip_slope(u: np.ndarray, h: float, psi: Optional[float] = None) -> float:
    """The discrete tip slope (u_{N+1} - u_{N-1})/(2h) of one link with the ghosts of :func:`curvature`: ψ
    at a rotary tip, (u_N - u_{N-1})/h at a free one (``u``: u_1..u_N; of rates, the slope's rate)."""
    if psi is not None:
        return float(psi)
    return float((u[-1] - (u[-2] if u.size > 1 else 0.0)) / h)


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


#: The measurement vector a law from outside the core reads, in the core's order (tests check the
#: two agree: flexarm._core.MEASUREMENTS).
MEASUREMENTS = ("theta1", "theta2", "dtheta1", "dtheta2", "e1", "e2", "de1", "de2", "u1E", "u2E",
                "z1E_dot", "z2E_dot", "u1pp0", "u1ppL", "u1pppL", "u2pp0", "u2ppL", "u2pppL", "u2ppp0",
                "I1", "I2", "b1", "b2", "a", "a_dot")


def measurement_values(model: Model, st: State, sig: "BeamSignals", kin: Kinematics) -> np.ndarray:
    """The measurement vector of :data:`MEASUREMENTS` from a state's signals (step reference: ė = θ̇)."""
    c2 = math.cos(st.theta2)
    values = dict(theta1=st.theta1, theta2=st.theta2, dtheta1=st.dtheta1, dtheta2=st.dtheta2,
                  e1=st.theta1 - model.theta1d, e2=st.theta2 - model.theta2d, de1=st.dtheta1, de2=st.dtheta2,
                  u1E=float(st.u1[-1]), u2E=float(st.u2[-1]), z1E_dot=kin.z1E_dot, z2E_dot=kin.z2E_dot,
                  u1pp0=sig.u1pp_0, u1ppL=sig.u1pp_L, u1pppL=sig.u1ppp_L, u2pp0=sig.u2pp_0,
                  u2ppL=sig.u2pp_L, u2pppL=sig.u2ppp_L, u2ppp0=sig.u2ppp_0, I1=st.I1, I2=st.I2,
                  b1=c2 * st.I1, b2=c2 * st.I2, a=kin.a, a_dot=kin.a_dot)
    return np.array([values[name] for name in MEASUREMENTS])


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

