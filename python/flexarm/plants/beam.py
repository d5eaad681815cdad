"""Closed forms of the Euler-Bernoulli beam that every plant's links are: the natural frequencies of a
clamped beam with a tip mass and a tip rotary inertia (the roots of a 2x2 determinant) and the static
tip deflection.  NumPy/SciPy only; :mod:`flexarm.analysis` and the plants' analytic checks use them.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

__all__ = ["LockedLink", "frequency_determinant", "clamped_free_frequencies", "static_tip_deflection"]


class LockedLink(NamedTuple):
    """One link of a plant as an isolated beam, its joint locked: its grid (N cells of h), EI, rho, the mass
    at its tip, and the rotary inertia there with whether the tip slope is a state (``rotary``)."""

    N: int
    h: float
    EI: float
    rho: float
    tip_mass: float
    tip_inertia: float
    rotary: bool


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


def static_tip_deflection(F: float, L: float, EI: float) -> float:
    """The tip deflection (m) of a clamped-free beam under a static tip force F (N): F L^3 / (3 EI)
    (a tip rotary inertia plays no part in a static load: the tip moment is zero)."""
    for name, value in (("L", L), ("EI", EI)):
        if not (math.isfinite(value) and value > 0.0):
            raise ValueError(f"{name} = {value!r}: expected a finite positive number")
    return float(F) * L ** 3 / (3.0 * EI)
