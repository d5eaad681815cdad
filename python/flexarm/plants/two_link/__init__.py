"""The paper's plant: two Euler-Bernoulli links with ODE boundary conditions (He, Zhang & Jiang 2020).

* ``config.py`` -- its own configuration sections, [plant] (:class:`PlantConfig`) and [controller]
  (:class:`ControllerConfig`);
* its NumPy twin, the oracle of the compiled core: ``model.py`` (the model, state layout and signals),
  ``laws.py`` (the built-in control laws), ``plant.py`` (the model of a configuration, the accelerations,
  the right-hand side and the energy balance), ``integrators.py`` (the time integrators and the explicit
  stability limit) and ``simulator.py`` (recording and the twin's ``Simulator``); ``twin.py`` gathers
  them as ``flexarm.reference``.

:data:`PLANT` is the description :mod:`flexarm.plants` registers.
"""
from __future__ import annotations

import types

from ..base import Plant
from .config import CONTROLLER_KINDS, ControllerConfig, PlantConfig
from .plant import build_model

#: The registry's entry for this plant.
PLANT = Plant(
    kind="two_link",
    summary="two-link flexible manipulator, eq. (7)-(17) of He, Zhang & Jiang (2020)",
    sections=types.MappingProxyType({"plant": PlantConfig, "controller": ControllerConfig}),
    laws=CONTROLLER_KINDS,
    build_model=build_model,
    twin_module=f"{__name__}.twin",
)

__all__ = ["PLANT", "PlantConfig", "ControllerConfig"]
