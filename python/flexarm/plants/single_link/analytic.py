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
omega_k = beta_k^2 sqrt(EI / rho). Without a payload the determinant is proportional to 1 + cos bL cosh bL.
"""
from __future__ import annotations

import math

import numpy as np

from .. import beam

__all__ = [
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


def clamped_free_frequencies(EI: float, rho: float, L: float, mt: float = 0.0, Jt: float = 0.0,
                             count: int = 4) -> np.ndarray:
    """The ``count`` lowest natural frequencies (rad/s) of the link with the hub locked: the clamped beam
    with the tip payload's mass ``mt`` (kg) and rotary inertia ``Jt`` (kg m^2), the roots of the 2x2
    determinant of the module docstring (:func:`flexarm.plants.beam.clamped_free_frequencies`).  Bare link
    (mt = Jt = 0): beta L = 1.8751041, 4.6940911, 7.8547574, ..."""
    _nonnegative("mt", mt), _nonnegative("Jt", Jt)
    return beam.clamped_free_frequencies(EI, rho, L, count, tip_mass=mt, tip_inertia=Jt)


def static_tip_deflection(F: float, L: float, EI: float) -> float:
    """The tip deflection (m) of the link with the hub locked under a static tip force F (N): F L^3 / (3 EI)."""
    return beam.static_tip_deflection(F, L, EI)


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
