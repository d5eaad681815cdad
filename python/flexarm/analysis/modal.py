"""Natural frequencies and modes (docs/model.md §4, §5).

* :func:`beam_matrices`, :func:`natural_frequencies` -- one isolated link of the discrete model with its
  joints locked and no control (not the modes of the arm: see :func:`modes`): lumped diagonal mass and the
  symmetric stiffness of the curvature stencil, solved as a generalised symmetric eigenproblem
  (``scipy.linalg.eigh``, imported when called);
* :func:`clamped_free_frequencies`, :func:`frequency_determinant` -- the analytic frequencies of a clamped
  Euler-Bernoulli beam with a tip mass and a tip rotary inertia (``scipy.optimize.brentq``);
* :func:`modes`, :class:`Modes` -- the whole arm's modes: eigenvalues of the linearised closed loop at a
  state, with frequencies, damping ratios and shapes.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Dict, Optional, Tuple

import numpy as np

from ..accuracy import arrived, oscillatory
from ..config import Config
from ..plants import get_plant
from ..plants.beam import LockedLink, clamped_free_frequencies, frequency_determinant  # noqa: F401 (re-exported)
from ..progress import interruptible
from .convergence import _default_simulator


# =====================================================================================================
# 1. Natural frequencies of one link (docs/model.md §5)
# =====================================================================================================
def _locked_link(config: Config, link: int) -> LockedLink:
    """Link ``link`` (1, 2, ... in the plant's order) of a configuration as an isolated beam with its joint
    locked: the plant's own description (``Plant.locked_links``; the two-link arm: link 1 with tip mass m2,
    link 2 with mt, the rotary inertias with ``tip_moment = "rotary"``; the single link: the payload mt and,
    for Jt > 0, its rotary inertia)."""
    links = get_plant(config.kind).locked_links(config)
    if isinstance(link, bool) or not isinstance(link, (int, np.integer)) or not 1 <= link <= len(links):
        choices = " or ".join(str(k + 1) for k in range(len(links)))
        raise ValueError(f"link = {link!r}: expected {choices} (plant.kind = {config.kind!r} has "
                         f"{len(links)} link{'s' if len(links) > 1 else ''})")
    return links[int(link) - 1]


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

    Degrees of freedom q = [u_1 .. u_N] and, for a rotary tip (the two-link arm's ``tip_moment = "rotary"``,
    the single link's Jt > 0), the tip slope ψ.

    Assembled directly (not by finite differences of the simulator): K = EI Dᵀ diag(w) D, where D is
    the curvature operator of docs/model.md §5 (clamp and tip ghosts, :func:`_curvature_operator`) and w the
    trapezoid weights (h/2 at j = 0 and j = N, h inside).  The discrete strain energy
    U = ½ EI Σ_j w_j κ_j² is exactly the potential of the plant's beam equations: ∂U/∂u_j = h S_j for
    the interior nodes (7), (8), ∂U/∂u_N = -(M_N - M_{N-1})/h for the half-cell tip (12), (15) and
    ∂U/∂ψ = M_N for the rotary tip, Jt ψ̈ = -M_N.  The masses are the plant's: rho h inside,
    rho h/2 + tip mass at the tip (a = m2 at θ2 = 0 for link 1, mt for link 2), Jt for ψ.
    """
    N, h, EI, rho, tip_mass, tip_inertia, rotary = _locked_link(config, link)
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
    with tip mass mt, plus Jt1 / Jt2 with ``tip_moment = "rotary"`` (the single link: mt and Jt).  Converges to
    :func:`clamped_free_frequencies` at second order in h.
    """
    from scipy.linalg import eigh

    K, mass = beam_matrices(config, link)
    if not 1 <= int(count) <= mass.size:
        raise ValueError(f"count = {count!r}: expected 1 <= count <= {mass.size} (degrees of freedom "
                         f"of link {link})")
    count = int(count)
    # K is positive definite (the clamp), M may hold a tiny rotary inertia: solve M φ = (1/ω²) K φ, whose
    # largest eigenvalues are the lowest modes, so that a tip inertia near 0 (a huge ω² of its own) does not
    # spoil them (eigh(K, M) loses the lowest frequency's digits below Jt ≈ 1e-12)
    n = mass.size
    inverse = eigh(np.diag(mass), K, eigvals_only=True, subset_by_index=(n - count, n - 1))
    return np.sort(1.0 / np.sqrt(np.maximum(inverse, np.finfo(float).tiny)))  # M > 0: a round-off 0 at worst


# =====================================================================================================
# 6. The arm's modes: the linearised closed loop (docs/model.md §4, §5)
# =====================================================================================================
@dataclass
class Modes:
    """Eigen-analysis of the closed loop linearised at a state, one oscillatory mode per conjugate pair.

    ``eigenvalues`` (1/s): every eigenvalue of dF/dy, sorted by |Im| then Re; ``omega`` (rad/s),
    ``hz``, ``zeta`` (damping ratio -Re λ/|λ|) and ``growth`` (Re λ, 1/s) of the oscillatory modes
    (Im λ > 0), lowest frequency first; ``shapes``: their deflection shapes on the nodes of each of the
    plant's deflection fields, by name (``u1``, ``u2`` for the two-link arm, also as the attributes ``u1``,
    ``u2``; ``w`` for the single link), |complex amplitude|, each mode scaled to a largest deflection of 1
    over all fields, node 0 included.
    ``least_damped``: the index of the oscillatory mode of smallest ζ; ``unstable``: whether any
    eigenvalue has Re λ > ``tolerance`` (1/s).
    """

    eigenvalues: np.ndarray
    omega: np.ndarray
    hz: np.ndarray
    zeta: np.ndarray
    growth: np.ndarray
    u1: Optional[np.ndarray]
    u2: Optional[np.ndarray]
    least_damped: int
    unstable: bool
    tolerance: float
    state: np.ndarray = field(repr=False)
    shapes: Dict[str, np.ndarray] = field(default_factory=dict, repr=False)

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

    The Jacobian is the core's exact dF/dy (the plant's and the law's analytic tangents; central
    differences of a Python or compiled law alone), so the eigenvalues carry rounding errors only
    (with ``simulator`` the NumPy twin: its forward differences, a relative error of about 1e-8);
    ``tolerance`` (1/s) is the growth rate above which a mode counts as unstable.  Under sampled-data control (control.period > 0)
    this is the continuous-time law's loop, not the sampled one's.
    """
    sim_cls = simulator if simulator is not None else _default_simulator()
    sim = sim_cls(config)
    y = np.array(sim.state, dtype=float) if state is None else np.array(state, dtype=float)
    plant = get_plant(config.kind)
    if state is None:
        y[sim.layout["theta"]] = plant.targets(config)
    if t is None:
        t = arrived(config)
    J = np.asarray(sim.jacobian(y, t))
    lam, vec = interruptible(np.linalg.eig, J)  # seconds on fine grids: Ctrl-C stays prompt
    order = np.lexsort((lam.real, np.abs(lam.imag)))
    lam, vec = lam[order], vec[:, order]
    osc = oscillatory(lam)
    lo, vo = lam[osc], vec[:, osc]
    omega = np.abs(lo.imag)
    zeta = -lo.real / np.abs(lo)

    # deflection shapes, node 0 (clamped) included, one scale for all links: a mode's shape is its
    # deflection on the whole arm
    amplitudes = {name: np.abs(vo[sim.layout[name], :]).T for name, _ in plant.fields}
    peak = np.max([np.max(a, axis=1) for a in amplitudes.values()], axis=0)[:, None]
    peak = np.where(peak > 0, peak, 1.0)
    shapes = {name: np.hstack([np.zeros((a.shape[0], 1)), a]) / peak for name, a in amplitudes.items()}
    least = int(np.argmin(zeta)) if zeta.size else -1
    return Modes(eigenvalues=lam, omega=omega, hz=omega / (2 * math.pi), zeta=zeta, growth=lo.real,
                 u1=shapes.get("u1"), u2=shapes.get("u2"), least_damped=least,
                 unstable=bool(np.max(lam.real) > tolerance), tolerance=tolerance, state=y, shapes=shapes)
