"""What flexarm needs of a plant: :class:`Plant`, the description a plant's folder registers."""
from __future__ import annotations

import importlib
from dataclasses import dataclass
from types import ModuleType
from typing import Any, Callable, Mapping, Tuple


@dataclass(frozen=True)
class Plant:
    """A plant flexarm simulates: its kind name, its own configuration sections and its NumPy twin.

    ``sections`` are the plant's own sections of a configuration by name (the others, target, grid,
    time, control and disturbance, are common: :mod:`flexarm.config_sections`); ``laws`` are its built-in
    control laws (``controller.kind``), from the twin's table; ``build_model`` is the twin's model of a
    configuration (its state sizes); ``twin_module`` names the whole NumPy twin, imported on first use
    of :attr:`twin` (its ``Simulator`` returns :class:`flexarm.results.Results`, a higher layer).
    """

    kind: str
    summary: str
    sections: Mapping[str, type]
    laws: Tuple[str, ...]
    build_model: Callable[[Any], Any]
    twin_module: str

    @property
    def twin(self) -> ModuleType:
        """The plant's NumPy twin (for "two_link": ``flexarm.reference``)."""
        return importlib.import_module(self.twin_module)
