"""The single flexible link with a tip payload: a hub, one Euler-Bernoulli link, a payload at its tip.

The canonical plant of boundary control of flexible manipulators (docs/plants.md).

* ``config.py`` -- its own configuration sections ([plant], [target], [controller], [disturbance]);
* its NumPy twin, the oracle of the compiled core: ``model.py`` (the model, state layout and signals),
  ``laws.py`` (the built-in laws) and ``twin.py`` (the right-hand side, the energies, the integrators and
  the twin's runs);
* ``analytic.py`` -- the closed forms its physics tests hold the core to (the clamped-free beam with a tip
  mass, the static deflection, the rigid-body inertia).

:data:`PLANT` is the description :mod:`flexarm.plants` registers.
"""
from __future__ import annotations

import importlib
import types
from typing import Any, Tuple

from ..base import Plant
from ..beam import LockedLink
from .config import (CONTROLLER_KINDS, DEFAULT_LAW, LAW_FIELDS, SingleLinkControllerConfig, SingleLinkDisturbanceConfig,
                     SingleLinkPlantConfig, SingleLinkTargetConfig, lengths, record_row_bytes, state_sizes)


def _build_model(cfg: Any) -> Any:
    return importlib.import_module(f"{__name__}.model").build_model(cfg)


#: The single link's key outputs (docs/plants.md), its default in the convergence studies.
KEY_OUTPUTS: Tuple[str, ...] = ("peak_tip_deflection", "settling_time_theta", "m_hat_final")

#: Metrics of a sweep's table when none are asked for.
SWEEP_METRICS: Tuple[str, ...] = (
    "settling_time_theta", "final_error_theta", "peak_tip_deflection", "residual_tip_deflection",
    "m_hat_tracking_time",
)


def _describe_state(cfg: Any) -> Tuple[str, Tuple[str, ...]]:
    """The first line and the state's parts of ``flexarm.config.describe``."""
    return (f"plant {cfg.kind!r}, controller {cfg.controller.kind!r}, integrator {cfg.time.integrator!r}",
            (f"1 + N{' + 1 tip slope' if cfg.plant.Jt > 0 else ''} = {cfg.n_positions} positions",
             f"{cfg.n_positions} rates"))


#: The registry's entry for this plant.
PLANT = Plant(
    kind="single_link",
    summary="single flexible link on a hub with a tip payload (docs/plants.md)",
    sections=types.MappingProxyType({"plant": SingleLinkPlantConfig, "target": SingleLinkTargetConfig,
                                     "controller": SingleLinkControllerConfig,
                                     "disturbance": SingleLinkDisturbanceConfig}),
    laws=CONTROLLER_KINDS,
    build_model=_build_model,
    twin_module=f"{__name__}.twin",
    analysis_module=f"{__name__}.analysis",
    env_module=f"{__name__}.env",
    results_class=f"{__name__}.results:SingleLinkResults",
    figures_module=f"{__name__}.figures",
    lengths=lengths,
    state_sizes=state_sizes,
    row_bytes=record_row_bytes,
    default_law=DEFAULT_LAW,
    cell_names=("N",),
    fields=(("w", "x"),),
    targets=lambda cfg: (cfg.target.theta_d,),
    state_blocks=lambda cfg: ("theta", "w") + (("psi", "dpsi") if cfg.plant.Jt > 0 else ())
    + ("q", "rates", "dtheta", "v", "W"),
    # the link with the hub locked: the payload's mass at its tip, its rotary inertia with the slope psi
    locked_links=lambda cfg: (LockedLink(cfg.N, cfg.h, cfg.plant.EI, cfg.plant.rho, cfg.plant.mt, cfg.plant.Jt,
                                         cfg.plant.Jt > 0),),
    block_units=types.MappingProxyType({"theta": "rad", "dtheta": "rad/s", "w": "m", "v": "m/s", "psi": "rad",
                                        "dpsi": "rad/s"}),
    key_outputs=KEY_OUTPUTS,
    sweep_metrics=SWEEP_METRICS,
    law_fields=types.MappingProxyType(LAW_FIELDS),
    describe_state=_describe_state,
    toml_header=("flexarm configuration of the plant 'single_link' (SI units; docs/plants.md). Every field is",
                 "optional: a missing field takes its default."),
)

__all__ = ["PLANT", "SingleLinkPlantConfig", "SingleLinkTargetConfig", "SingleLinkControllerConfig",
           "SingleLinkDisturbanceConfig"]
