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
* :func:`lyapunov_rate` -- V along a run against its rate ((70) without its network terms for the
  two-link arm);
* :func:`energy`, :class:`EnergyBalance` -- the plant's energy, the input power, the model's
  non-conservative terms (three for the two-link arm's free tips, four with rotary tips, none for the
  single link) and what payload changes bring, along a run;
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

from .convergence import (KEY_OUTPUTS, Convergence, error_orders, grid_convergence, key_outputs, observed_orders,
                          peak, settling_time, solve_ivp_reference, time_convergence, trajectory_convergence)
from .energy_balance import EnergyBalance, LyapunovRate, energy, lyapunov_rate
from .linear import LinearModel, linearize
from .modal import (Modes, beam_matrices, clamped_free_frequencies, frequency_determinant, modes,
                    natural_frequencies)
from .stability import blows_up, stability_threshold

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
    "LinearModel",
    "linearize",
]
