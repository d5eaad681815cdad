"""The paper's plant: two Euler-Bernoulli links with ODE boundary conditions (He, Zhang & Jiang 2020).

* ``config.py`` -- its own configuration sections, [plant] (:class:`PlantConfig`) and [controller]
  (:class:`ControllerConfig`);
* its NumPy twin, the oracle of the compiled core: ``model.py`` (the model, state layout and signals),
  ``laws.py`` (the built-in control laws), ``plant.py`` (the model of a configuration, the accelerations,
  the right-hand side and the energy balance), ``integrators.py`` (the time integrators and the explicit
  stability limit), ``radau.py`` (the Radau IIA integrator), ``dop853.py`` (the DOP853 integrator) and
  ``simulator.py`` (recording and the twin's ``Simulator``); ``twin.py`` gathers them as ``flexarm.reference``.

:data:`PLANT` is the description :mod:`flexarm.plants` registers.
"""
from __future__ import annotations

import types
from typing import Any, Tuple

from ...config_fields import record_row_bytes
from ..base import GainCondition, Plant
from ..beam import LockedLink
from .config import BOUNDARY_LAWS, CONTROLLER_KINDS, LAW_FIELDS, ControllerConfig, PlantConfig
from .plant import build_model

#: The key outputs of a run (docs/model.md §7 / the paper's Figures 3-8) used by the convergence studies.
KEY_OUTPUTS: Tuple[str, ...] = (
    "peak_tip_deflection_1", "peak_tip_deflection_2",
    "settling_time_theta1", "settling_time_theta2",
    "a_hat_final",
)

#: Metrics of a sweep's table when none are asked for: settling times, final errors, peak and residual tip
#: deflections, the time after which â tracks a (see :func:`flexarm.analysis.summary.summarize`).
SWEEP_METRICS: Tuple[str, ...] = (
    "settling_time_theta1", "settling_time_theta2",
    "final_error_theta1", "final_error_theta2",
    "peak_tip_deflection_1", "peak_tip_deflection_2",
    "residual_tip_deflection_1", "residual_tip_deflection_2",
    "a_hat_tracking_time",
)


def _lengths(cfg: Any) -> Tuple[float, ...]:
    return (cfg.plant.L1, cfg.plant.L2)


def _state_sizes(cfg: Any) -> Tuple[int, int, int]:
    n1, n2 = cfg.grid.cells(cfg.plant.L1), cfg.grid.cells(cfg.plant.L2)
    return 2 + n1 + n2 + (2 if cfg.plant.tip_moment == "rotary" else 0), 2, build_model(cfg).K


def _locked_links(cfg: Any) -> Tuple[LockedLink, ...]:
    """Link 1 carries m2 (the effective mass a of (17) at θ2 = 0; in the whole arm its tip also carries link
    2's root half cell, rho2 h2/2 at θ2 = 0, which vanishes with h2: docs/model.md §5), link 2 carries mt;
    the rotary inertias Jt1, Jt2 count with ``tip_moment = "rotary"`` (docs/model.md §3)."""
    p = cfg.plant
    rotary = p.tip_moment == "rotary"
    return (LockedLink(cfg.N1, cfg.h1, p.EI1, p.rho1, p.m2, p.Jt1 if rotary else 0.0, rotary),
            LockedLink(cfg.N2, cfg.h2, p.EI2, p.rho2, p.mt, p.Jt2 if rotary else 0.0, rotary))


def _describe_state(cfg: Any) -> Tuple[str, Tuple[str, ...]]:
    """The first line and the state's parts of ``flexarm.config.describe``."""
    p = cfg.plant
    rotary = p.tip_moment == "rotary"
    return (f"controller {cfg.controller.kind!r}, tip moment {p.tip_moment!r}, integrator {cfg.time.integrator!r}",
            (f"2 + N1 + N2{' + 2' if rotary else ''} = {cfg.n_positions} positions", f"{cfg.n_positions} rates",
             "2 integrals"))


def _gain_condition(cfg: Any) -> Tuple[float, float, bool]:
    """The gain condition (72): k5 > (rho2 L2 + mt_max)/(2 m2_min), as (k5, bound, satisfied)."""
    c = cfg.controller
    bound = (cfg.plant.rho2 * cfg.plant.L2 + c.mt_max) / (2.0 * c.m2_min)
    return c.k5, bound, c.k5 > bound


def _row_bytes(cfg: Any, nc: int) -> float:
    return record_row_bytes(cfg.grid.cells(cfg.plant.L1), cfg.grid.cells(cfg.plant.L2), nc)


#: The registry's entry for this plant.
PLANT = Plant(
    kind="two_link",
    summary="two-link flexible manipulator, eq. (7)-(17) of He, Zhang & Jiang (2020)",
    sections=types.MappingProxyType({"plant": PlantConfig, "controller": ControllerConfig}),
    laws=CONTROLLER_KINDS,
    build_model=build_model,
    twin_module=f"{__name__}.twin",
    analysis_module=f"{__name__}.analysis",
    env_module=f"{__name__}.env",
    results_class="flexarm.results:Results",
    figures_module="flexarm.viz.plot",
    lengths=_lengths,
    state_sizes=_state_sizes,
    row_bytes=_row_bytes,
    default_law="rbf",
    cell_names=("N1", "N2"),
    fields=(("u1", "x1"), ("u2", "x2")),
    targets=lambda cfg: (cfg.target.theta1d, cfg.target.theta2d),
    state_blocks=lambda cfg: ("theta", "u1", "u2") + (("psi", "dpsi") if cfg.plant.tip_moment == "rotary" else ())
    + ("q", "rates", "dtheta", "v1", "v2", "I", "W"),
    locked_links=_locked_links,
    block_units=types.MappingProxyType({"theta": "rad", "dtheta": "rad/s", "u1": "m", "u2": "m", "v1": "m/s",
                                        "v2": "m/s", "psi": "rad", "dpsi": "rad/s"}),
    key_outputs=KEY_OUTPUTS,
    sweep_metrics=SWEEP_METRICS,
    law_fields=types.MappingProxyType(LAW_FIELDS),
    describe_state=_describe_state,
    toml_header=("flexarm configuration (SI units). Every field is optional: a missing field",
                 "takes the paper's nominal value, eq. (80)-(85)."),
    gain_condition=GainCondition("(72)", "k5", "(rho2 L2 + mt_max)/(2 m2_min)", BOUNDARY_LAWS, _gain_condition),
)

__all__ = ["PLANT", "PlantConfig", "ControllerConfig"]
