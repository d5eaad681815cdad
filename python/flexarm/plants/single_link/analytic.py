"""Closed-form results for the single flexible link (plant.kind = "single_link"), NumPy/SciPy only.

The link is an Euler-Bernoulli beam of length L, flexural rigidity EI and linear density rho,
clamped to a hub and carrying at its tip a payload of mass m and rotary inertia Jt. This module
gives the results the simulation is checked against (tests/test_single_link_physics.py):

* :func:`clamped_free_frequencies`: the natural frequencies of the link with the hub locked;
* :func:`static_tip_deflection`: the tip deflection under a static tip force, F L^3 / (3 EI);
* :func:`rigid_inertia`: the inertia of the whole arm about the hub when the link is rigid,
  Jh + rho L^3 / 3 + m L^2 + Jt, and :func:`rigid_hub_angle`, the hub angle under a constant torque.

Frequencies. With the hub locked, w(x, t) = W(x) cos(omega t) and beta^4 = rho omega^2 / EI, the
clamped root (W(0) = W'(0) = 0) leaves

    W(x) = A (cos beta x - cosh beta x) + B (sin beta x - sinh beta x),

and the tip conditions at x = L,

    shear:  EI W''' = -m omega^2 W        ->  W''' + (m / rho) beta^4 W   = 0,
    moment: EI W''  =  Jt omega^2 W'      ->  W''  - (Jt / rho) beta^4 W' = 0,

are a 2x2 linear system in (A, B); its determinant vanishes at the natural frequencies
omega_k = beta_k^2 sqrt(EI / rho). Without a payload the determinant is -2 (1 + cos bL cosh bL).
"""
from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq

__all__ = [
    "frequency_determinant",
    "clamped_free_frequencies",
    "static_tip_deflection",
    "rigid_inertia",
    "rigid_hub_angle",
]


def _positive(name: str, value: float) -> float:
    value = float(value)
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f"{name} = {value!r}: expected a finite positive number")
    return value


def _nonnegative(name: str, value: float) -> float:
    value = float(value)
    if not (math.isfinite(value) and value >= 0.0):
        raise ValueError(f"{name} = {value!r}: expected a finite number >= 0")
    return value


def frequency_determinant(beta: float, L: float, rho: float, mt: float = 0.0, Jt: float = 0.0) -> float:
    """The determinant of the tip conditions at wavenumber ``beta`` (1/m), scaled to stay finite.

    Rows: the shear condition W''' + (mt/rho) beta^4 W divided by beta^3, the moment condition
    W'' - (Jt/rho) beta^4 W' divided by beta^2; columns: the coefficients A, B of the mode shape
    (module docstring). The determinant is divided by cosh(beta L)^2, which leaves its roots (the
    natural wavenumbers) unchanged and its values of order one. Dimensionless.
    """
    b = float(beta)
    z = b * L
    mu = mt / rho * b          # (m/rho) beta^4 / beta^3
    jb = Jt / rho * b ** 3     # (Jt/rho) beta^4 / beta
    c, s = math.cos(z), math.sin(z)
    # cosh and sinh over cosh: the hyperbolic parts scaled by 1/cosh(z), the trigonometric ones too
    ch = math.cosh(z)
    tanh = math.tanh(z)
    cs, ss = c / ch, s / ch
    # W and its derivatives at L (over beta^k), each over cosh(z):
    #   C = cos - cosh, C' = -(sin + sinh), C'' = -(cos + cosh), C''' = sin - sinh
    #   S = sin - sinh, S' = cos - cosh,    S'' = -(sin + sinh), S''' = -(cos + cosh)
    C0, C1, C2, C3 = cs - 1.0, -(ss + tanh), -(cs + 1.0), ss - tanh
    S0, S1, S2, S3 = ss - tanh, cs - 1.0, -(ss + tanh), -(cs + 1.0)
    a11, a12 = C3 + mu * C0, S3 + mu * S0
    a21, a22 = C2 - jb * C1, S2 - jb * S1
    return a11 * a22 - a12 * a21


def clamped_free_frequencies(EI: float, rho: float, L: float, mt: float = 0.0, Jt: float = 0.0,
                             count: int = 4) -> np.ndarray:
    """The ``count`` lowest natural frequencies (rad/s) of the link with the hub locked.

    The roots beta_k of :func:`frequency_determinant` are bracketed by its sign changes on a grid of
    beta L (steps of pi/200, from 1e-3) and refined by ``scipy.optimize.brentq``; omega_k =
    beta_k^2 sqrt(EI/rho). Bare link (mt = Jt = 0): beta L = 1.8751041, 4.6940911, 7.8547574, ...
    ``mt`` (kg) and ``Jt`` (kg m^2): the tip payload's mass and rotary inertia.
    """
    EI, rho, L = _positive("EI", EI), _positive("rho", rho), _positive("L", L)
    mt, Jt = _nonnegative("mt", mt), _nonnegative("Jt", Jt)
    count = int(count)
    if not 1 <= count <= 100:
        raise ValueError(f"count = {count!r}: expected 1 to 100")

    def f(z: float) -> float:
        return frequency_determinant(z / L, L, rho, mt, Jt)

    roots: list[float] = []
    z0 = 1e-3
    f0 = f(z0)
    step = math.pi / 200.0
    while len(roots) < count:
        z1 = z0 + step
        f1 = f(z1)
        if f0 == 0.0:
            roots.append(z0)
        elif f0 * f1 < 0.0:
            roots.append(float(brentq(f, z0, z1, xtol=1e-15, rtol=4 * np.finfo(float).eps)))
        z0, f0 = z1, f1
        if z0 > 700.0:  # pragma: no cover - cosh overflows beyond; 100 roots lie below 320
            raise RuntimeError(f"found only {len(roots)} of {count} roots below beta L = 700")
    lam = np.array(roots[:count])
    return (lam / L) ** 2 * math.sqrt(EI / rho)


def static_tip_deflection(F: float, L: float, EI: float) -> float:
    """The tip deflection (m) of a clamped-free link under a static tip force F (N): F L^3 / (3 EI).

    (The payload's rotary inertia plays no part in a static load: the tip moment is zero.)
    """
    L, EI = _positive("L", L), _positive("EI", EI)
    return float(F) * L ** 3 / (3.0 * EI)


def rigid_inertia(Jh: float, rho: float, L: float, mt: float = 0.0, Jt: float = 0.0) -> float:
    """The inertia (kg m^2) about the hub of the arm with a rigid link: Jh + rho L^3/3 + mt L^2 + Jt."""
    Jh, rho, L = _positive("Jh", Jh), _positive("rho", rho), _positive("L", L)
    mt, Jt = _nonnegative("mt", mt), _nonnegative("Jt", Jt)
    return Jh + rho * L ** 3 / 3.0 + mt * L ** 2 + Jt


def rigid_hub_angle(t: np.ndarray | float, tau: float, inertia: float) -> np.ndarray:
    """The hub angle (rad) of a rigid arm of ``inertia`` (kg m^2) at rest at t = 0 under a constant
    hub torque ``tau`` (N m): tau t^2 / (2 I)."""
    inertia = _positive("inertia", inertia)
    return float(tau) * np.asarray(t, dtype=float) ** 2 / (2.0 * inertia)
