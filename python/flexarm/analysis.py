"""Verification tools: natural frequencies, convergence studies, Lyapunov rate, stability, an ODE oracle.

Everything here is downstream of the simulator: it builds configurations, runs them (with the compiled
core :class:`flexarm.Simulator` by default, or any class with the same interface, e.g. the NumPy twin
:class:`flexarm.reference.Simulator`) and measures what the runs produce.  Equation numbers are the
paper's; "docs/model.md §n" refers to the model contract.

* :func:`beam_matrices`, :func:`natural_frequencies` -- one isolated link of the discrete model
  (docs/model.md §5) with its joints locked and no control (not the modes of the arm: see :func:`modes`): lumped diagonal mass and the symmetric stiffness of the curvature
  stencil, solved as a generalised symmetric eigenproblem;
* :func:`clamped_free_frequencies`, :func:`frequency_determinant` -- the analytic frequencies of a
  clamped Euler-Bernoulli beam with a tip mass and a tip rotary inertia;
* :func:`key_outputs`, :func:`grid_convergence`, :func:`time_convergence`,
  :func:`trajectory_convergence`, :class:`Convergence` -- refinement studies with measured orders;
* :func:`lyapunov_rate` -- V along a run against the rate (70) without its network terms;
* :func:`energy`, :class:`EnergyBalance` -- the arm's energy, the input power and the model's three
  non-conservative terms along a run;
* :func:`blows_up`, :func:`stability_threshold` -- where explicit runs actually blow up;
* :func:`solve_ivp_reference` -- the NumPy twin's right-hand side integrated by
  :func:`scipy.integrate.solve_ivp`, an oracle independent of both time integrators;
* :func:`modes`, :class:`Modes` -- the whole arm's modes: eigenvalues of the linearised closed loop
  at a state, with frequencies, damping ratios and shapes.

SciPy is needed only by :func:`natural_frequencies` (``scipy.linalg.eigh``),
:func:`clamped_free_frequencies` (``scipy.optimize.brentq``) and :func:`solve_ivp_reference`; it is
imported when they are called.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Dict, Iterable, List, Optional, Sequence, Tuple, Union

import numpy as np

from .config import Config
from .errors import NumericalInstabilityError
from .results import Results

__all__ = [
    "beam_matrices",
    "natural_frequencies",
    "frequency_determinant",
    "clamped_free_frequencies",
    "observed_orders",
    "error_orders",
    "peak",
    "settling_time",
    "KEY_OUTPUTS",
    "key_outputs",
    "Convergence",
    "grid_convergence",
    "time_convergence",
    "trajectory_convergence",
    "LyapunovRate",
    "lyapunov_rate",
    "EnergyBalance",
    "energy",
    "blows_up",
    "stability_threshold",
    "solve_ivp_reference",
    "Modes",
    "modes",
]


def _default_simulator() -> type:
    """The compiled core's :class:`flexarm.Simulator` (imported on first use)."""
    from .simulator import Simulator

    return Simulator


# =====================================================================================================
# 1. Natural frequencies of one link (docs/model.md §5)
# =====================================================================================================
def _link_parameters(config: Config, link: int) -> Tuple[int, float, float, float, float, float]:
    """(N, h, EI, rho, tip mass, tip rotary inertia or 0) of link 1 or 2 of a configuration.

    These are isolated links.  Link 1 carries m2: at θ2 = 0 the effective mass (17) at its tip is
    a = m2 (in the whole arm its tip also carries link 2's root half cell, rho2 h2/2 at θ2 = 0, which
    vanishes with h2: docs/model.md §5).  Link 2 carries mt.
    The rotary inertia (Jt1 or Jt2) counts only with ``tip_moment = "rotary"`` (docs/model.md §3).
    """
    if link not in (1, 2):
        raise ValueError(f"link = {link!r}: expected 1 or 2")
    p = config.plant
    rotary = p.tip_moment == "rotary"
    if link == 1:
        return config.N1, config.h1, p.EI1, p.rho1, p.m2, (p.Jt1 if rotary else 0.0)
    return config.N2, config.h2, p.EI2, p.rho2, p.mt, (p.Jt2 if rotary else 0.0)


def _curvature_operator(N: int, h: float, rotary: bool) -> np.ndarray:
    """Matrix D with κ = D q, κ_j = (u_{j+1} - 2u_j + u_{j-1}) / h² for j = 0..N (docs/model.md §5).

    q = [u_1 .. u_N] (and ψ for a rotary tip); u_0 = 0; clamp ghost u_{-1} = u_1; free tip
    u_{N+1} = 2u_N - u_{N-1} and κ_N = 0 exactly; rotary tip u_{N+1} = u_{N-1} + 2h ψ.
    """
    n = N + (1 if rotary else 0)
    D = np.zeros((N + 1, n))

    def add(row: int, node: int, coef: float) -> None:
        """Add coef * u_node to κ_row, resolving u_0 = 0 and the ghosts u_{-1}, u_{N+1}."""
        if node == -1:                    # clamp ghost
            node = 1
        if node == 0:                     # clamped root, u_0 = 0
            return
        if node == N + 1:                 # tip ghost
            if rotary:
                add(row, N - 1, coef)
                D[row, N] += coef * 2.0 * h
            else:
                add(row, N, 2.0 * coef)
                add(row, N - 1, -coef)
            return
        D[row, node - 1] += coef

    inv_h2 = 1.0 / (h * h)
    for j in range(N + 1):
        add(j, j + 1, inv_h2)
        add(j, j, -2.0 * inv_h2)
        add(j, j - 1, inv_h2)
    if not rotary:
        D[N, :] = 0.0                     # κ_N = 0 (the free ghost gives it up to round-off)
    return D


def beam_matrices(config: Config, link: int) -> Tuple[np.ndarray, np.ndarray]:
    """Stiffness K (symmetric, n x n) and diagonal mass (n,) of one link with its joints locked.

    Degrees of freedom q = [u_1 .. u_N] and, for ``tip_moment = "rotary"``, the tip slope ψ.

    Assembled directly (not by finite differences of the simulator): K = EI Dᵀ diag(w) D, where D is
    the curvature operator of docs/model.md §5 (clamp and tip ghosts, :func:`_curvature_operator`) and w the
    trapezoid weights (h/2 at j = 0 and j = N, h inside).  The discrete strain energy
    U = ½ EI Σ_j w_j κ_j² is exactly the potential of the plant's beam equations: ∂U/∂u_j = h S_j for
    the interior nodes (7), (8), ∂U/∂u_N = -(M_N - M_{N-1})/h for the half-cell tip (12), (15) and
    ∂U/∂ψ = M_N for the rotary tip, Jt ψ̈ = -M_N.  The masses are the plant's: rho h inside,
    rho h/2 + tip mass at the tip (a = m2 at θ2 = 0 for link 1, mt for link 2), Jt for ψ.
    """
    N, h, EI, rho, tip_mass, tip_inertia = _link_parameters(config, link)
    rotary = config.plant.tip_moment == "rotary"
    D = _curvature_operator(N, h, rotary)
    w = np.full(N + 1, h)
    w[0] = w[N] = 0.5 * h
    K = EI * (D.T @ (w[:, None] * D))
    K = 0.5 * (K + K.T)
    mass = np.full(D.shape[1], rho * h)
    mass[N - 1] = 0.5 * rho * h + tip_mass
    if rotary:
        mass[N] = tip_inertia
    return K, mass


def natural_frequencies(config: Config, link: int, count: int = 3) -> np.ndarray:
    """The ``count`` lowest natural frequencies (rad/s) of one discrete link, joints locked, no control.

    Solves K φ = ω² M φ (generalised symmetric eigenproblem, ``scipy.linalg.eigh``) for the matrices of
    :func:`beam_matrices` on the configuration's grid: link 1 with tip mass m2 (a at θ2 = 0), link 2
    with tip mass mt, plus Jt1 / Jt2 with ``tip_moment = "rotary"``.  Converges to
    :func:`clamped_free_frequencies` at second order in h.
    """
    from scipy.linalg import eigh

    K, mass = beam_matrices(config, link)
    if not 1 <= int(count) <= mass.size:
        raise ValueError(f"count = {count!r}: expected 1 <= count <= {mass.size} (degrees of freedom "
                         f"of link {link})")
    count = int(count)
    omega2 = eigh(K, np.diag(mass), eigvals_only=True, subset_by_index=(0, count - 1))
    return np.sqrt(np.clip(omega2, 0.0, None))


def frequency_determinant(lam: float, mu: float = 0.0, j: float = 0.0) -> float:
    """Frequency determinant of a clamped beam with tip mass and tip rotary inertia, scaled by cosh²λ.

    With w(x) = A (cosh βx - cos βx) + B (sinh βx - sin βx) (clamped: w(0) = w'(0) = 0), ω² = EI β⁴/ρ,
    λ = βL, μ = m/(ρL) and j = J/(ρL³), the tip conditions
        moment  EI w''(L) = J ω² w'(L)        (rotary inertia: J ψ̈ = -EI w''(L))
        shear   EI w'''(L) = -m ω² w(L)       (tip mass:      m ẅ(L) = EI w'''(L))
    give det [[(ch + c) - jλ³ (sh + s), (sh + s) - jλ³ (ch - c)],
              [(sh - s) + μλ (ch - c),  (ch + c) + μλ (sh - s)]] = 0
    with c, s = cos λ, sin λ and ch, sh = cosh λ, sinh λ.  For μ = j = 0 it is 2 (1 + cos λ cosh λ).
    Every entry is divided by ch so that the value stays O(λ⁴) for large λ (same roots).
    """
    c, s = math.cos(lam), math.sin(lam)
    ch = math.cosh(lam)
    C, S, T = c / ch, s / ch, math.tanh(lam)
    jl3, ml = j * lam ** 3, mu * lam
    a11 = (1.0 + C) - jl3 * (T + S)
    a12 = (T + S) - jl3 * (1.0 - C)
    a21 = (T - S) + ml * (1.0 - C)
    a22 = (1.0 + C) + ml * (T - S)
    return a11 * a22 - a12 * a21


def clamped_free_frequencies(EI: float, rho: float, L: float, count: int = 3, tip_mass: float = 0.0,
                             tip_inertia: float = 0.0) -> np.ndarray:
    """The ``count`` lowest natural frequencies (rad/s) of a clamped Euler-Bernoulli beam, analytically.

    The roots λ_k = β_k L of :func:`frequency_determinant` are bracketed by sign changes on a fine grid
    (log-spaced below λ = 1, steps of π/400 above) and refined by ``scipy.optimize.brentq``;
    ω_k = (λ_k / L)² sqrt(EI/rho).  Without tip loads λ = 1.8751, 4.6941, 7.8548, ...
    """
    from scipy.optimize import brentq

    for name, value in (("EI", EI), ("rho", rho), ("L", L)):
        if not (math.isfinite(value) and value > 0.0):
            raise ValueError(f"{name} = {value!r}: expected a finite positive number")
    for name, value in (("tip_mass", tip_mass), ("tip_inertia", tip_inertia)):
        if not (math.isfinite(value) and value >= 0.0):
            raise ValueError(f"{name} = {value!r}: expected a finite number >= 0")
    count = int(count)
    if count < 1:
        raise ValueError(f"count = {count!r}: expected at least 1")
    mu, j = tip_mass / (rho * L), tip_inertia / (rho * L ** 3)
    f = lambda lam: frequency_determinant(lam, mu, j)  # noqa: E731
    roots: list = []
    low = np.geomspace(1e-4, 1.0, 400)
    upper = 1.0
    grid = low
    while len(roots) < count:
        if upper > 1e4:          # pragma: no cover - cosh overflows near λ = 710 long before
            raise RuntimeError(f"found only {len(roots)} of {count} roots below λ = {upper:g}")
        values = np.array([f(x) for x in grid])
        for a, b, fa, fb in zip(grid[:-1], grid[1:], values[:-1], values[1:]):
            if fa == 0.0:
                roots.append(float(a))
            elif fa * fb < 0.0:
                roots.append(float(brentq(f, a, b, xtol=1e-14, rtol=4 * np.finfo(float).eps)))
            if len(roots) == count:
                break
        if len(roots) < count:   # the roots are about π apart: extend the scan
            new_upper = upper + math.pi * (count - len(roots) + 1)
            grid = np.linspace(upper, new_upper, int(400 * (new_upper - upper) / math.pi) + 1)
            upper = new_upper
    lam = np.array(roots[:count])
    return (lam / L) ** 2 * math.sqrt(EI / rho)


# =====================================================================================================
# 2. Convergence studies
# =====================================================================================================
def observed_orders(values: Union[Sequence[float], np.ndarray], ratio: Union[float, Sequence[float]] = 2.0) -> np.ndarray:
    """Orders from successive differences of values under refinement by ``ratio`` (no exact value needed).

    p_i = log(|v_i - v_{i+1}| / |v_{i+1} - v_{i+2}|) / log(r_i), one per triple of consecutive values;
    r_i is the refinement ratio between steps i+1 and i+2 (a scalar, or one ratio per step pair).
    NaN where a difference is exactly zero.
    """
    v = np.asarray(values, dtype=float)
    d = np.abs(np.diff(v))
    r = np.broadcast_to(np.asarray(ratio, dtype=float), (max(v.size - 1, 0),))
    with np.errstate(divide="ignore", invalid="ignore"):
        p = np.log(d[:-1] / d[1:]) / np.log(r[1:])
    return np.where(np.isfinite(p), p, np.nan)


def error_orders(errors: Union[Sequence[float], np.ndarray], steps: Sequence[float]) -> np.ndarray:
    """Orders from errors against a reference: p_i = log(e_i / e_{i+1}) / log(s_i / s_{i+1})."""
    e = np.asarray(errors, dtype=float)
    s = np.asarray(steps, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        p = np.log(e[:-1] / e[1:]) / np.log(s[:-1] / s[1:])
    return np.where(np.isfinite(p), p, np.nan)


def peak(t: np.ndarray, y: np.ndarray) -> Tuple[float, float]:
    """(max |y|, its time), refined by the parabola through the largest record and its neighbours.

    Records must be uniformly spaced in time; at the ends of the series no refinement is made.
    """
    a = np.abs(np.asarray(y, dtype=float))
    k = int(np.argmax(a))
    if 0 < k < a.size - 1:
        y0, y1, y2 = a[k - 1], a[k], a[k + 1]
        curv = y0 - 2.0 * y1 + y2
        if curv < 0.0:
            d = 0.5 * (y0 - y2) / curv
            return float(y1 - 0.25 * (y0 - y2) * d), float(t[k] + d * (t[k + 1] - t[k]))
    return float(a[k]), float(t[k])


def settling_time(t: np.ndarray, y: np.ndarray, target: float, band: float = 0.02) -> float:
    """Time after which |y - target| <= band |target| holds for good, linearly interpolated.

    The crossing of the band edge between the last record outside the band and the next one is found
    by linear interpolation of y - target (so the result does not jump by whole record intervals
    under refinement).  ``t[0]`` if y is always within the band; NaN if it is outside at the end.
    """
    e = np.asarray(y, dtype=float) - target
    level = band * abs(target)
    outside = np.flatnonzero(~(np.abs(e) <= level))
    if outside.size == 0:
        return float(t[0])
    k = int(outside[-1])
    if k == e.size - 1:
        return float("nan")
    edge = level if e[k] > 0 else -level
    frac = (e[k] - edge) / (e[k] - e[k + 1])
    return float(t[k] + frac * (t[k + 1] - t[k]))


def _signal(res: Results, name: str) -> np.ndarray:
    """A recorded scalar signal by name: theta1, theta2, tip1, tip2, f1, f2, a, a_hat, V."""
    table = {"theta1": lambda r: r.theta[:, 0], "theta2": lambda r: r.theta[:, 1],
             "dtheta1": lambda r: r.dtheta[:, 0], "dtheta2": lambda r: r.dtheta[:, 1],
             "tip1": lambda r: r.tip[:, 0], "tip2": lambda r: r.tip[:, 1],
             "f1": lambda r: r.f[:, 0], "f2": lambda r: r.f[:, 1],
             "a": lambda r: r.a, "a_hat": lambda r: r.a_hat, "V": lambda r: r.V}
    if name not in table:
        raise ValueError(f"unknown signal {name!r}: expected one of {', '.join(table)}")
    return table[name](res)


#: The key outputs of a run (docs/model.md §7 / the paper's Figures 3-8) used by the convergence studies.
KEY_OUTPUTS: Tuple[str, ...] = (
    "peak_tip_deflection_1", "peak_tip_deflection_2",
    "settling_time_theta1", "settling_time_theta2",
    "a_hat_final",
)


def key_outputs(res: Results, outputs: Iterable[str] = KEY_OUTPUTS, band: float = 0.02) -> Dict[str, float]:
    """Scalar outputs of a run, by name.

    Names: ``peak_tip_deflection_1``/``_2`` (max |u_i(L_i)|, :func:`peak`), ``peak_tip_time_1``/``_2``,
    ``settling_time_theta1``/``_theta2`` (2 % band by default, :func:`settling_time`), ``a_hat_final``
    (â at the last record), and ``<signal>@<time>`` for any signal of :func:`_signal` linearly
    interpolated at a time (e.g. ``"theta2@1.0"``).
    """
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
        elif "@" in name:
            signal, _, at = name.partition("@")
            out[name] = float(np.interp(float(at), res.t, _signal(res, signal)))
        else:
            raise ValueError(f"unknown output {name!r}: expected one of {', '.join(KEY_OUTPUTS)}, "
                             f"peak_tip_time_1/2 or '<signal>@<time>'")
    return out


@dataclass(frozen=True)
class Convergence:
    """A refinement study: one row per step size, one column per output.

    ``parameter`` is the refined field (``"grid.dx"`` or ``"time.dt"``), ``steps`` its values (coarse to
    fine), ``values[name]`` the outputs per step and, for a study against a reference run,
    ``errors[name]`` the errors per step (``None`` otherwise).  ``ratios`` are the actual refinement
    ratios between consecutive steps (for the grid: of the cell widths h1, h2).
    """

    parameter: str
    steps: Tuple[float, ...]
    values: Dict[str, np.ndarray]
    errors: Optional[Dict[str, np.ndarray]] = None
    ratios: Tuple[float, ...] = ()
    info: Dict[str, Any] = field(default_factory=dict)

    def orders(self) -> Dict[str, np.ndarray]:
        """Measured orders per output: :func:`error_orders` with a reference, else :func:`observed_orders`."""
        if self.errors is not None:
            return {k: error_orders(e, self.steps) for k, e in self.errors.items()}
        ratios = self.ratios or tuple(a / b for a, b in zip(self.steps[:-1], self.steps[1:]))
        return {k: observed_orders(v, ratios) for k, v in self.values.items()}

    def table(self) -> str:
        """The study as text: values (or errors) per step, then the measured orders."""
        data = self.errors if self.errors is not None else self.values
        names = list(data)
        head = f"{self.parameter:>12} " + " ".join(f"{n:>22}" for n in names)
        lines = [("errors against the reference" if self.errors is not None else "values"), head]
        for i, s in enumerate(self.steps):
            lines.append(f"{s:>12.6g} " + " ".join(f"{data[n][i]:>22.12g}" for n in names))
        orders = self.orders()
        for i in range(len(next(iter(orders.values()), []))):
            lines.append(f"{'order':>12} " + " ".join(f"{orders[n][i]:>22.3f}" for n in names))
        return "\n".join(lines)


def _run(config: Config, simulator: Optional[type]) -> Results:
    """Run a configuration to its duration with the given simulator class (default: the compiled core)."""
    cls = simulator or _default_simulator()
    return cls(config).run()


def grid_convergence(config: Config, dxs: Sequence[float] = (0.06, 0.03, 0.015),
                     outputs: Iterable[str] = KEY_OUTPUTS, record_every: Optional[float] = 1e-3,
                     simulator: Optional[type] = None) -> Convergence:
    """Key outputs of the configuration's run on each grid spacing ``dx`` (coarse to fine).

    Everything else (dt, integrator, duration) is the configuration's; ``record_every`` (s) sets a
    common, fine recording interval so that peaks and settling times are interpolated well (``None``
    keeps the configuration's).  Orders come from successive differences (:func:`observed_orders`) with
    the refinement ratio of h1 (``info["h1"]``, ``info["h2"]`` give both links' actual widths; for
    L2 = 0.8 m, h2 is not exactly halved when dx is).
    """
    outputs = tuple(outputs)
    rows, h1, h2 = [], [], []
    for dx in dxs:
        changes: Dict[str, Any] = {"grid.dx": float(dx)}
        if record_every is not None:
            changes["time.record_every"] = float(record_every)
        cfg = config.replace(**changes)
        h1.append(cfg.h1)
        h2.append(cfg.h2)
        rows.append(key_outputs(_run(cfg, simulator), outputs))
    values = {n: np.array([r[n] for r in rows]) for n in outputs}
    ratios = tuple(a / b for a, b in zip(h1[:-1], h1[1:]))
    return Convergence("grid.dx", tuple(float(d) for d in dxs), values, None, ratios,
                       {"h1": tuple(h1), "h2": tuple(h2)})


def time_convergence(config: Config, dts: Sequence[float], integrator: Optional[str] = None,
                     outputs: Iterable[str] = KEY_OUTPUTS, record_every: Optional[float] = 2e-3,
                     simulator: Optional[type] = None) -> Convergence:
    """Key outputs of the configuration's whole run for each time step ``dt`` (coarse to fine).

    ``integrator`` overrides ``time.integrator``; ``record_every`` (s) must be a multiple of every dt
    (the configuration rejects it otherwise); ``None`` keeps the configuration's.  The explicit
    scheme refuses a dt above its stability limit.
    """
    outputs = tuple(outputs)
    rows = []
    for dt in dts:
        changes: Dict[str, Any] = {"time.dt": float(dt)}
        if integrator is not None:
            changes["time.integrator"] = integrator
        if record_every is not None:
            changes["time.record_every"] = float(record_every)
        rows.append(key_outputs(_run(config.replace(**changes), simulator), outputs))
    values = {n: np.array([r[n] for r in rows]) for n in outputs}
    return Convergence("time.dt", tuple(float(d) for d in dts), values)


def trajectory_convergence(config: Config, dts: Sequence[float], integrator: Optional[str] = None,
                           horizon: float = 0.05, reference_dt: Optional[float] = None,
                           reference_integrator: str = "trapezoidal",
                           signals: Sequence[str] = ("theta1", "theta2", "tip1", "tip2"),
                           record_every: float = 1e-3,
                           simulator: Optional[type] = None) -> Convergence:
    """Errors of signals at fixed times over a short horizon against a run at a much smaller step.

    Each dt (and the reference, at ``reference_dt``, default min(dts)/32, with
    ``reference_integrator``) runs the configuration for ``horizon`` seconds, recorded every
    ``record_every`` seconds; the error of a signal is the largest difference to the reference over the
    records.  Over a short horizon the flexible modes excited by the t = 0 step (docs/model.md §7 note) have
    not yet accumulated the phase errors that blur whole-run outputs, so the integrators' own orders
    show: ``values`` hold the signals at the last record, ``errors`` the errors.
    """
    ref_dt = float(reference_dt) if reference_dt is not None else min(dts) / 32.0
    base = config.replace(**{"time.duration": float(horizon), "time.record_every": float(record_every)})

    def run(dt: float, integ: Optional[str]) -> Results:
        """The short run at step dt with integrator integ (None: the configuration's)."""
        changes: Dict[str, Any] = {"time.dt": float(dt)}
        if integ is not None:
            changes["time.integrator"] = integ
        return _run(base.replace(**changes), simulator)

    ref = run(ref_dt, reference_integrator)
    errors: Dict[str, List[float]] = {s: [] for s in signals}
    values: Dict[str, List[float]] = {s: [] for s in signals}
    for dt in dts:
        res = run(dt, integrator)
        if res.t.shape != ref.t.shape:
            raise ValueError(f"dt = {dt!r} does not give the reference's record times")
        for s in signals:
            y, y_ref = _signal(res, s), _signal(ref, s)
            errors[s].append(float(np.max(np.abs(y - y_ref))))
            values[s].append(float(y[-1]))
    return Convergence("time.dt", tuple(float(d) for d in dts),
                       {s: np.array(v) for s, v in values.items()},
                       {s: np.array(e) for s, e in errors.items()},
                       info={"reference_dt": ref_dt, "reference_integrator": reference_integrator,
                             "horizon": float(horizon)})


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
    c = res.config.controller
    D, P = _recorded_powers(res, "lyapunov_rate()")
    de1, de2 = res.dtheta[:, 0], res.dtheta[:, 1]
    z1, z2 = res.tip_velocity[:, 0], res.tip_velocity[:, 1]
    a_dot, mu_dot = _mass_rates(res)
    rate = (-c.k2 * de1 ** 2 - c.k4 * de2 ** 2                                            # (70)
            - (c.k5 * res.a_hat + 0.5 * (a_dot + mu_dot)) * z1 ** 2 - c.k6 * z2 ** 2) - D + P
    dt = np.diff(res.t)
    dV = np.diff(res.V)
    mean_rate = 0.5 * (rate[1:] + rate[:-1])
    mismatch = res.V - res.V[0] - np.concatenate(([0.0], np.cumsum(mean_rate * dt)))
    return LyapunovRate(t=res.t, V=res.V, rate=rate, t_mid=0.5 * (res.t[1:] + res.t[:-1]),
                        dV_dt=dV / dt, residual=dV / dt - mean_rate, mismatch=mismatch,
                        max_increase=float(np.max(dV)) if dV.size else 0.0)


@dataclass(frozen=True)
class EnergyBalance:
    """The arm's energy along a run and where it goes (docs/model.md §7).

    ``E`` is V with its tracking terms removed: the kinetic and strain energy of the discrete arm as
    the paper's Lyapunov analysis counts it (lumped masses, the tip masses a and mt, the joint
    inertias Jm1 and Jm2 Jt1/(Jm2 + Jt1)).  Its rate is ``power + leak`` exactly along the exact flow:

    * ``power`` = τ1 θ̇1 + τ2 θ̇2 + f1 (ż1E - Jt1 L1/(Jt1 + Jm2) θ̇2) + f2 (ż2E - cos θ2 ż1E), the
      work rate of the applied inputs;
    * ``leak`` = ``root_moment`` + ``projected_momentum`` + ``mass_rate``, the three terms by which
      the model's equations are not conservative (each is what the boundary law (31)-(34) cancels):

      - ``root_moment`` = -(θ̇1 + θ̇2) EI2 u2''(0): the joint equations (9)-(10) leave out the moment
        link 2's root exerts on joint 2;
      - ``projected_momentum`` = ż1E sin θ2 θ̇2 (EI2 I1 + I2): the change of link 2's momentum,
        projected on link 1's tip, with θ2 (the b1, b2 terms of (18)-(19));
      - ``mass_rate`` = -½ (ȧ + μ̇) ż1E²: a(t) changes with θ2 (∂a/∂θ2), and with it the kinetic
        energy of link 1's tip (μ̇ is the grid's root half cell of link 2, docs/model.md §5);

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
    leak: np.ndarray
    balance: np.ndarray
    dissipation: np.ndarray
    disturbance: np.ndarray


def _cumulative_trapezoid(t: np.ndarray, f: np.ndarray) -> np.ndarray:
    return np.concatenate(([0.0], np.cumsum(0.5 * (f[1:] + f[:-1]) * np.diff(t))))


def energy(res: Results) -> EnergyBalance:
    """The energy balance of a run, from its recorded arrays (see :class:`EnergyBalance`).

    Valid for the paper's free tips (``plant.tip_moment = "free"``) and the step reference
    (``target.profile = "step"``, so that V's rates are the joint rates); refused otherwise, and
    where |cos θ2| < 1e-9 at a record (the integral states I = b / cos θ2 are not recoverable there).
    """
    if not isinstance(res, Results):
        raise TypeError(f"energy() takes a flexarm.Results, got {type(res).__name__}")
    cfg = res.config
    if cfg is None:
        raise ValueError("results.config is None: energy() needs the run's configuration")
    p, c = cfg.plant, cfg.controller
    if p.tip_moment != "free":
        raise ValueError(f"plant.tip_moment = {p.tip_moment!r} is not supported by energy(): expected 'free' "
                         "(the rotary tip inertias are not in V)")
    D, P = _recorded_powers(res, "energy()")
    if p.kv2:
        raise ValueError(f"plant.kv2 = {p.kv2:g} is not supported by energy(): the Kelvin-Voigt part of link 2's root "
                         "moment, which the root_moment term needs, reads link 2's node velocities, which runs do not "
                         "record (lyapunov_rate() covers kv2)")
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
    from .reference import curvature

    u2pp0 = np.array([curvature(u[1:], h2)[0] for u in res.u2])   # κ2_0, the twin's stencil
    I1, I2 = res.b[:, 0] / cos2, res.b[:, 1] / cos2       # (18)-(19)
    root = -(dth1 + dth2) * p.EI2 * u2pp0
    projected = z1 * sin2 * dth2 * (p.EI2 * I1 + I2)
    a_dot, mu_dot = _mass_rates(res)
    mass = -0.5 * (a_dot + mu_dot) * z1 ** 2
    leak = root + projected + mass
    balance = E - E[0] - _cumulative_trapezoid(res.t, power + leak - D + P)
    return EnergyBalance(t=res.t, E=E, power=power, root_moment=root, projected_momentum=projected,
                         mass_rate=mass, leak=leak, balance=balance, dissipation=D, disturbance=P)


# =====================================================================================================
# 4. The explicit scheme's stability limit, observed (docs/model.md §6)
# =====================================================================================================
def blows_up(config: Config, dt: float, horizon: float = 0.1, simulator: Optional[type] = None) -> bool:
    """Whether the explicit scheme at step ``dt`` blows up within ``horizon`` seconds.

    Runs ``ceil(horizon/dt)`` explicit steps with ``check_stability=False``; a blow-up is the
    simulator's own detection (:class:`NumericalInstabilityError`: a non-finite state or a component
    above 1e6) or a non-finite state at the end.
    """
    cls = simulator or _default_simulator()
    cfg = config.replace(**{"time.integrator": "explicit", "time.dt": float(dt),
                            "time.record_every": float(dt),
                            "time.duration": max(float(horizon), float(dt))})
    sim = cls(cfg, check_stability=False)
    try:
        sim.step(int(math.ceil(horizon / dt)))
    except NumericalInstabilityError:
        return True
    return not bool(np.all(np.isfinite(sim.state)))


def stability_threshold(config: Config, horizon: float = 0.1, bracket: Optional[Tuple[float, float]] = None,
                        rtol: float = 1e-3, simulator: Optional[type] = None) -> float:
    """The smallest explicit step at which runs blow up within ``horizon`` s, found by bisection.

    ``bracket`` = (stable dt, unstable dt); by default 0.7 and 1.5 times the computed limit
    (:meth:`Simulator.stability_limit`), widened until the lower end runs and the upper end blows up.
    The default bracket comes from a trapezoidal copy of the configuration (so that an explicit ``dt``
    above the limit is not refused while the limit is computed).  Bisection to a relative width
    ``rtol``; returns the upper end (the smallest step seen to blow up).
    The horizon sets a small upward bias: a step just above the limit needs many steps to grow to 1e6.
    """
    cls = simulator or _default_simulator()
    if bracket is None:
        limit = cls(config.replace(**{"time.integrator": "trapezoidal"})).stability_limit()
        lo, hi = 0.7 * limit, 1.5 * limit
    else:
        lo, hi = (float(b) for b in bracket)
    for _ in range(20):
        if not blows_up(config, lo, horizon, cls):
            break
        lo *= 0.5
    else:
        raise RuntimeError(f"no stable explicit step found down to {lo:g} s")
    for _ in range(20):
        if blows_up(config, hi, horizon, cls):
            break
        hi *= 2.0
    else:
        raise RuntimeError(f"no explicit step up to {hi:g} s blows up within {horizon:g} s")
    while hi - lo > rtol * hi:
        mid = 0.5 * (lo + hi)
        if blows_up(config, mid, horizon, cls):
            hi = mid
        else:
            lo = mid
    return hi


# =====================================================================================================
# 5. An independent oracle: the NumPy twin's right-hand side under scipy.integrate.solve_ivp
# =====================================================================================================
def solve_ivp_reference(config: Config, horizon: float, times: Optional[np.ndarray] = None,
                        method: str = "Radau", rtol: float = 1e-10, atol: float = 1e-13) -> Any:
    """Integrate ẏ = F(y) of the NumPy twin (:func:`flexarm.reference.rhs`) from the initial state.

    Uses :func:`scipy.integrate.solve_ivp` (default Radau, an implicit Runge-Kutta method of order 5,
    with the twin's finite-difference Jacobian) on [0, horizon], evaluated at ``times`` (default: every
    millisecond).  Neither of the simulator's integrators is involved.  Returns scipy's result
    (``.t``, ``.y`` of shape (n_state, len(times)), ``.status``, ``.nfev``) with ``.layout`` added.
    """
    from scipy.integrate import solve_ivp

    from . import reference

    model = reference.build_model(config)
    y0 = reference.initial_state(model)
    if times is None:
        times = np.linspace(0.0, horizon, int(round(horizon / 1e-3)) + 1)

    def fun(_t: float, y: np.ndarray) -> np.ndarray:
        """ẏ = F(y) of the NumPy twin (autonomous)."""
        return reference.rhs(model, y)

    def jac(_t: float, y: np.ndarray) -> np.ndarray:
        """The twin's forward-difference Jacobian dF/dy (docs/model.md §6)."""
        return reference.finite_difference_jacobian(lambda v: reference.rhs(model, v), y)

    with np.errstate(under="ignore"):   # Radau's minimum step, nextafter(0) - 0, underflows by design
        sol = solve_ivp(fun, (0.0, float(horizon)), y0, method=method,
                        t_eval=np.asarray(times, float), rtol=rtol, atol=atol, jac=jac)
    if sol.status != 0:
        raise RuntimeError(f"solve_ivp ({method}) failed: {sol.message}")
    sol.layout = reference.state_layout(model)
    return sol


# =====================================================================================================
# 6. The arm's modes: the linearised closed loop (docs/model.md §4, §5)
# =====================================================================================================
@dataclass
class Modes:
    """Eigen-analysis of the closed loop linearised at a state, one oscillatory mode per conjugate pair.

    ``eigenvalues`` (1/s): every eigenvalue of dF/dy, sorted by |Im| then Re; ``omega`` (rad/s),
    ``hz``, ``zeta`` (damping ratio -Re λ/|λ|) and ``growth`` (Re λ, 1/s) of the oscillatory modes
    (Im λ > 0), lowest frequency first; ``u1``, ``u2``: their deflection shapes on the nodes
    (|complex amplitude|, each mode scaled to a largest deflection of 1, node 0 included).
    ``least_damped``: the index of the oscillatory mode of smallest ζ; ``unstable``: whether any
    eigenvalue has Re λ > ``tolerance`` (1/s).
    """

    eigenvalues: np.ndarray
    omega: np.ndarray
    hz: np.ndarray
    zeta: np.ndarray
    growth: np.ndarray
    u1: np.ndarray
    u2: np.ndarray
    least_damped: int
    unstable: bool
    tolerance: float
    state: np.ndarray = field(repr=False)

    def table(self, count: int = 4) -> str:
        """The lowest ``count`` modes and the least damped one, one line each."""
        rows = [f"  mode {k + 1}: {self.omega[k]:.6g} rad/s ({self.hz[k]:.5g} Hz), ζ = {self.zeta[k]:.3g}"
                for k in range(min(count, self.omega.size))]
        k = self.least_damped
        if self.omega.size:
            rows.append(f"  least damped: mode {k + 1}, {self.omega[k]:.6g} rad/s, ζ = {self.zeta[k]:.3g}, "
                        f"Re λ = {self.growth[k]:.3g} 1/s")
        return "\n".join(rows)


def modes(config: Config, state: Optional[np.ndarray] = None, t: Optional[float] = None,
          tolerance: float = 1e-8, simulator: Optional[type] = None) -> Modes:
    """The modes of the closed loop of ``config``, linearised at ``state`` (default: at rest at the
    target angles, the law's state at its initial value) and time ``t`` (default: when the
    reference has arrived, 0 for the step, ``target.ramp_time`` for the quintic).

    The Jacobian is the core's finite-difference dF/dy (forward differences, step sqrt(eps) max(1,
    |y_i|)), so eigenvalues carry a relative error of about 1e-8; ``tolerance`` (1/s) is the growth
    rate above which a mode counts as unstable.  Under sampled-data control (control.period > 0)
    this is the continuous-time law's loop, not the sampled one's.
    """
    sim_cls = simulator if simulator is not None else _default_simulator()
    sim = sim_cls(config)
    y = np.array(sim.state, dtype=float) if state is None else np.array(state, dtype=float)
    if state is None:
        y[sim.layout["theta"]] = (config.target.theta1d, config.target.theta2d)
    if t is None:
        t = config.target.ramp_time if config.target.profile == "quintic" else 0.0
    J = np.asarray(sim.jacobian(y, t))
    lam, vec = np.linalg.eig(J)
    order = np.lexsort((lam.real, np.abs(lam.imag)))
    lam, vec = lam[order], vec[:, order]
    osc = lam.imag > 1e-9 * max(1.0, float(np.max(np.abs(lam))))
    lo, vo = lam[osc], vec[:, osc]
    omega = np.abs(lo.imag)
    zeta = -lo.real / np.abs(lo)

    # deflection shapes, node 0 (clamped) included, one scale for both links: a mode's shape is its
    # deflection on the whole arm
    a1 = np.abs(vo[sim.layout["u1"], :]).T
    a2 = np.abs(vo[sim.layout["u2"], :]).T
    peak = np.maximum(np.max(a1, axis=1), np.max(a2, axis=1))[:, None]
    peak = np.where(peak > 0, peak, 1.0)
    zero = np.zeros((a1.shape[0], 1))
    u1, u2 = np.hstack([zero, a1]) / peak, np.hstack([zero, a2]) / peak
    least = int(np.argmin(zeta)) if zeta.size else -1
    return Modes(eigenvalues=lam, omega=omega, hz=omega / (2 * math.pi), zeta=zeta, growth=lo.real,
                 u1=u1, u2=u2, least_damped=least, unstable=bool(np.max(lam.real) > tolerance),
                 tolerance=tolerance, state=y)
