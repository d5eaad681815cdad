"""The plants flexarm simulates: a registry of plant descriptions (:class:`Plant`) by kind name.

Each plant is a folder here holding its own configuration sections (``config.py``) and its NumPy twin
(``model.py``, ``laws.py``, ``plant.py``, ``integrators.py``, ``simulator.py``, gathered by ``twin.py``),
and one entry of :data:`PLANTS`: ``"two_link"``, the paper's two-link flexible manipulator
(:mod:`flexarm.plants.two_link`, the default), and ``"single_link"``, one flexible link on a hub with a tip
payload (:mod:`flexarm.plants.single_link`); ``plant.kind`` selects the plant.  Code that needs a plant's
sections or twin asks :func:`get_plant`; what the compiled core declares of each plant (measurements,
inputs, disturbance channels, records, laws) is ``flexarm._core.PLANTS[kind]``, and the tests check that
the two registries agree.
"""
from __future__ import annotations

import types
from typing import Mapping

from .. import config_fields as _config_fields
from .base import Plant
from .single_link import PLANT as _SINGLE_LINK
from .two_link import PLANT as _TWO_LINK

#: The plants by kind name.
PLANTS: Mapping[str, Plant] = types.MappingProxyType({
    _TWO_LINK.kind: _TWO_LINK,
    _SINGLE_LINK.kind: _SINGLE_LINK,
})

_config_fields.PLANT_KINDS[:] = list(PLANTS)  # the choices of plant.kind (config_fields.PlantChoice)
_config_fields.PLANT_SECTIONS.update({kind: plant.sections for kind, plant in PLANTS.items()})

#: The plant of a configuration that names none (``plant.kind``'s default): the registry's first, as in the core's.
DEFAULT_PLANT = next(iter(PLANTS))

__all__ = ["DEFAULT_PLANT", "PLANTS", "Plant", "get_plant"]


def get_plant(kind: str = DEFAULT_PLANT) -> Plant:
    """The registered plant ``kind``; ``KeyError`` naming the plants there are."""
    try:
        return PLANTS[kind]
    except KeyError:
        raise KeyError(f"unknown plant {kind!r}: the plants are {', '.join(PLANTS)}") from None
