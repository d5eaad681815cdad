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
from typing import Any

from ..base import Plant
from ..beam import LockedLink
from .config import (CONTROLLER_KINDS, DEFAULT_LAW, SingleLinkControllerConfig, SingleLinkDisturbanceConfig,
                     SingleLinkPlantConfig, SingleLinkTargetConfig, lengths, record_row_bytes, state_sizes)


def _build_model(cfg: Any) -> Any:
    return importlib.import_module(f"{__name__}.model").build_model(cfg)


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
)

__all__ = ["PLANT", "SingleLinkPlantConfig", "SingleLinkTargetConfig", "SingleLinkControllerConfig",
           "SingleLinkDisturbanceConfig"]
