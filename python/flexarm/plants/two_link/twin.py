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

The twin is five modules of :mod:`flexarm.plants.two_link`: ``model`` (1-4 and the law's
:class:`Inputs`), ``laws`` (5), ``plant`` (the model of a configuration, 6, 7 and the closed loop),
``integrators`` (8 and the stability limit) and ``simulator`` (recording and the :class:`Simulator`).
This module gathers them under one name, ``flexarm.reference`` (the same module object).

It imports only NumPy, the standard library and the pure-Python ``flexarm.results`` / ``flexarm.errors``
modules, never the compiled module.  Everything is in SI units.
"""
# ruff: noqa: F401  (this module re-exports the twin's names)
from __future__ import annotations

from ...errors import NumericalInstabilityError
from .model import (BLOWUP_LIMIT, BeamSignals, Course, DISTURBANCE_CHANNELS, EPS, INTEGRATORS, Inputs, Kinematics,
                    Model, NEWTON_CONTRACTION, NEWTON_MAX_ITERATIONS, NEWTON_STALE_AFTER, NOISE_COMPONENTS, SQRT_EPS,
                    STABILITY_RTOL, STABILITY_TOL, State, TIP_MOMENTS, beam_signals, component_names, coupling_C,
                    curvature, effective_mass, effective_mass_rate, initial_state, kinematics, loads, moments,
                    payload_at, state_layout, stencil, unpack_state, with_payload, z1E_dot, z2E_dot, _derived,
                    _disturbance_channels, _lumped_mass_weights, _splitmix, _trapezoid_weights)
from .laws import (CONTROLLERS, CONTROLLER_KINDS, boundary_law, controller_adaptive, controller_boundary,
                   controller_identifier, controller_inputs, controller_none, controller_pd, controller_rbf,
                   rbf_input, rbf_phi, _NO_WEIGHTS, _smooth_clamp, _upper_projection)
from .plant import (MEASUREMENTS, build_model, closed_loop_accelerations, dissipation, disturbance_power, evaluate,
                    inputs, lyapunov, measurements, plant_accelerations, rhs, root_half_cell)
from .integrators import (AdaptiveIntegrator, ExplicitIntegrator, TrapezoidalIntegrator,
                          amplification_matrix, explicit_stability_limit, explicit_stable, finite_difference_jacobian, spectral_radius)
from .dop853 import Dop853Integrator
from .radau import RadauIntegrator
from .simulator import (Simulator, _Recorder)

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
