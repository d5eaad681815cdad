"""What flexarm needs of a plant: :class:`Plant`, the description a plant's folder registers."""
from __future__ import annotations

import importlib
from dataclasses import dataclass, field
from types import MappingProxyType, ModuleType
from typing import Any, Callable, Mapping, NamedTuple, Optional, Tuple


class GainCondition(NamedTuple):
    """A plant's stability condition of its boundary laws, gain > bound (the two-link arm's (72)): its label,
    the [controller] field of the gain, the bound in words, the laws it concerns, and ``value(config)`` =
    ``(gain, bound, gain > bound)``."""

    label: str
    gain: str
    bound: str
    laws: Tuple[str, ...]
    value: Callable[[Any], Tuple[float, float, bool]]


@dataclass(frozen=True)
class Plant:
    """A plant flexarm simulates: its kind name, its own configuration sections and its NumPy twin.

    ``sections`` are the plant's own sections of a configuration by name (the others are the common ones
    of :mod:`flexarm.config_sections`); ``laws`` are its built-in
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
    #: the lengths of its links (the grid's cells follow from them), of a configuration
    lengths: Callable[[Any], Tuple[float, ...]]
    #: (positions, the plant's first-order states, the built-in law's state) of a configuration
    state_sizes: Callable[[Any], Tuple[int, int, int]]
    #: bytes of one record row of a configuration with a law state of ``nc`` entries
    row_bytes: Callable[[Any, int], float]
    #: the law of a configuration that names none
    default_law: str
    #: the names of its links' cell counts in messages and summaries (("N1", "N2"), ("N",))
    cell_names: Tuple[str, ...]
    #: its deflection fields: (state block, grid) of each link (("u1", "x1"), ("u2", "x2")), or (("w", "x"),)
    fields: Tuple[Tuple[str, str], ...]
    #: the target angles of its joints (the state block "theta"), of a configuration
    targets: Callable[[Any], Tuple[float, ...]]
    #: the names of the state's blocks a configuration has (``Simulator.layout``; the core's
    #: Plant::blocks()), which time.rtol_blocks and time.atol_blocks may name
    state_blocks: Callable[[Any], Tuple[str, ...]]
    #: the module of its analyses from records (``flexarm.plants.<kind>.analysis``: ``energy``, ``lyapunov_rate``,
    #: ``summarize``, ``format_summary`` with ``SUMMARY_KEYS``, ``signal``, ``key_outputs`` and
    #: ``TRAJECTORY_SIGNALS``, ``specimen``, ``twin_rhs``, ``twin_jacobian``), a module of the analysis layer
    #: imported on first use of :attr:`analysis`
    analysis_module: str
    #: the module of its Gymnasium environment (``flexarm.plants.<kind>.env``: ``ENV``, a
    #: :class:`flexarm.control.gym_env.PlantEnv`), a module of the environments layer imported on first use
    env_module: str
    #: its results class, ``"module:Class"`` (``"flexarm.results:Results"``; a plant's own in the results
    #: layer, ``flexarm.plants.<kind>.results``), imported on first use of :attr:`results`
    results_class: str
    #: the module of its figures (``flexarm.viz.plot`` for the default plant; a plant's own,
    #: ``flexarm.plants.<kind>.figures``, in the figures layer, with ``ANALOGUES``, ``INSTEAD`` and ``frames``),
    #: to which the figures of :mod:`flexarm.viz.plot` and :mod:`flexarm.viz.animation` hand a run of the plant
    figures_module: str
    #: the key outputs of a run its convergence studies compare by default (``flexarm.analysis.key_outputs``)
    key_outputs: Tuple[str, ...]
    #: the metrics of a sweep's table when none are asked for (keys of its summary)
    sweep_metrics: Tuple[str, ...]
    #: the [controller] fields each built-in law reads (``flexarm.config.ignored_fields`` reports the others)
    law_fields: Mapping[str, Tuple[str, ...]]
    #: a configuration's state in words for ``flexarm.config.describe``: (its first line, the parts of the state)
    describe_state: Callable[[Any], Tuple[str, Tuple[str, ...]]]
    #: the first comment lines of its TOML files (``Config.to_toml``)
    toml_header: Tuple[str, ...]
    #: its links as isolated beams with locked joints (:class:`flexarm.plants.beam.LockedLink`), of a
    #: configuration: what :func:`flexarm.analysis.natural_frequencies` analyses
    locked_links: Callable[[Any], Tuple[Any, ...]]
    #: the stability condition of its boundary laws (:class:`GainCondition`); None: the plant has none
    gain_condition: Optional["GainCondition"] = None
    #: the units of its state blocks by name (``Simulator.layout``), for the outputs of a linear model that
    #: reads states (:func:`flexarm.analysis.linearize`); a block not named here is "-"
    block_units: Mapping[str, str] = field(default_factory=lambda: MappingProxyType({}))

    @property
    def analysis(self) -> ModuleType:
        """The plant's analyses from records (:mod:`flexarm.analysis` calls them)."""
        return importlib.import_module(self.analysis_module)

    @property
    def env(self) -> ModuleType:
        """The plant's environment module (:mod:`flexarm.envs` reads its ``ENV``)."""
        return importlib.import_module(self.env_module)

    @property
    def results(self) -> type:
        """The plant's results class (what its runs return)."""
        module, _, name = self.results_class.partition(":")
        return getattr(importlib.import_module(module), name)

    @property
    def figures(self) -> ModuleType:
        """The plant's figures module."""
        return importlib.import_module(self.figures_module)

    @property
    def twin(self) -> ModuleType:
        """The plant's NumPy twin (for "two_link": ``flexarm.reference``)."""
        return importlib.import_module(self.twin_module)
