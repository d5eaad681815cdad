"""Configuration of a flexarm simulation: plant, target, controller, grid and time.

A :class:`Config` is an immutable (frozen) dataclass made of five sections,

* :class:`PlantConfig` -- the two-link flexible manipulator, eq. (7)-(17) and (80);
* :class:`TargetConfig` -- the desired joint angles, (30) and (80);
* :class:`ControllerConfig` -- the boundary control law (31)-(34), the RBF network (35)-(41)
  and its initial values (83)-(85);
* :class:`GridConfig` -- the finite-difference grid spacing;
* :class:`TimeConfig` -- the time integrator, step, duration and recording interval.

(and :class:`ControlConfig`, :class:`DisturbanceConfig`).  The plant's own sections, [plant] and [controller],
are defined in its folder (``flexarm/plants/two_link/config.py``), the others in
:mod:`flexarm.config_sections`, the field machinery in :mod:`flexarm.config_fields`; all are re-exported here.

Every field carries metadata (``unit``, ``symbol`` -- the paper's symbol --, ``doc`` and
``constraint``) and is validated when the section is constructed: integers are converted to
floats, lists to tuples, and booleans, strings-for-numbers, NaN and infinities are rejected with a
:class:`ConfigError` that names the dotted field, the allowed range and the value given::

    controller.beta = 1.5 is out of range: expected 0 < beta < 1 (learning rate of (41))

Checks that involve several fields (``record_every`` against ``dt``, the neuron counts of
``sigma``, ``centers`` and ``W0``, the number of cells per link) run on the section that owns the
fields or on :class:`Config` itself.

The defaults are the paper's nominal case, eq. (80)-(85); :func:`comparison_config` gives the
case of Tables 1-2.  Configurations convert to and from nested dictionaries
(:meth:`Config.to_dict`, :meth:`Config.from_dict`) and TOML (:meth:`Config.to_toml`,
:meth:`Config.from_toml`, :meth:`Config.load`, :meth:`Config.save`); ``eval(repr(cfg))``
reproduces ``cfg`` given this module's names.  :meth:`Config.replace` takes dotted names::

    cfg = paper_config().replace(**{"plant.mt": 2.5, "controller.k5": 12})

Nothing here mutates an object the caller passed in.  The module uses only the standard library
(``tomllib``, or ``tomli`` on Python < 3.11, for reading TOML).

Longer than 600 lines because the whole configuration (its sections by plant, validation across them,
dict, TOML and JSON Schema forms, replace with its sub-table forms) is one object with one owner.
"""
from __future__ import annotations

import copy
import dataclasses
import math
import os
import types
import warnings
from dataclasses import dataclass, field
from typing import Any, Dict, Mapping, Tuple, Union, cast

from .config_fields import Params, ParamTable, is_table_field  # noqa: F401  (Params: eval(repr(cfg)))
from .config_fields import (MAX_TOML_DEPTH, Choice, Constraint, ConfigError, GainConditionWarning,  # noqa: F401
                            Integer, Real, RealMatrix, RealVector, Schedule, _ALL_SECTIONS, _Section, _as_list, _fmt,
                            _toml_value, json_schema_of, _kind_of, _unknown_section, _blame, record_row_bytes, workspace_bytes,
                            _message, _param, _plain, _show, _suggest, parse_toml, _FINITE, _NONNEGATIVE, _POSITIVE)
from .config_sections import (DISTURBANCE_CHANNELS, DISTURBANCE_KINDS, ERROR_CONTROLLED, INTEGRATORS, MAX_CELLS,  # noqa: F401
                              MAX_STEPS, MIN_CELLS, NOISE_COMPONENTS, PROFILES, RECORD_TOLERANCE, VELOCITIES,
                              ControlConfig, DisturbanceConfig, GridConfig, LinearConfig, TargetConfig, TimeConfig)
from .config_fields import PLANT_KINDS  # noqa: F401
from .plants import DEFAULT_PLANT, get_plant
# Config's field types are the default plant's own sections (the registry's "two_link"); the single link's
# are re-exported too (plant.kind = "single_link" selects them)
from .plants.single_link.config import (SingleLinkControllerConfig, SingleLinkDisturbanceConfig,  # noqa: F401
                                        SingleLinkPlantConfig, SingleLinkTargetConfig)
from .plants.two_link.config import (BOUNDARY_LAWS, CONTROLLER_KINDS, RBF_INPUTS, TIP_MOMENTS,  # noqa: F401
                                     ControllerConfig, PlantConfig, _NOMINAL_CENTERS)

__all__ = [
    "ConfigError",
    "GainConditionWarning",
    "PlantConfig",
    "TargetConfig",
    "ControllerConfig",
    "GridConfig",
    "TimeConfig",
    "ControlConfig",
    "DisturbanceConfig",
    "LinearConfig",
    "Params",
    "SingleLinkPlantConfig",
    "SingleLinkTargetConfig",
    "SingleLinkControllerConfig",
    "SingleLinkDisturbanceConfig",
    "PLANT_KINDS",
    "sections_of",
    "DISTURBANCE_KINDS",
    "DISTURBANCE_CHANNELS",
    "Config",
    "SECTIONS",
    "TIP_MOMENTS",
    "CONTROLLER_KINDS",
    "INTEGRATORS",
    "PROFILES",
    "VELOCITIES",
    "inf",
    "MIN_CELLS",
    "MAX_CELLS",
    "RECORD_TOLERANCE",
    "paper_config",
    "comparison_config",
    "check_gain_condition",
    "describe",
    "ignored_fields",
    "field_info",
]


#: +inf, the default actuator limit ("no limit"); a module name so that ``eval(repr(cfg))`` works.
inf = math.inf


#: The sections of a :class:`Config` of the default plant (the two-link arm), by attribute name, in order
#: (another plant's: :func:`sections_of`).
SECTIONS: Mapping[str, type] = types.MappingProxyType({
    "plant": PlantConfig,
    "target": TargetConfig,
    "controller": ControllerConfig,
    "grid": GridConfig,
    "time": TimeConfig,
    "control": ControlConfig,
    "disturbance": DisturbanceConfig,
    "linear": LinearConfig,
})
_ALL_SECTIONS.update(SECTIONS)


def sections_of(kind: str = DEFAULT_PLANT) -> Mapping[str, type]:
    """The sections of a configuration of plant ``kind``, in order: the common ones (grid, time, control)
    and the plant's own (:attr:`flexarm.plants.Plant.sections`; the default plant's target and disturbance
    where the plant has none of its own).  An unknown kind is a :class:`ConfigError` naming the plants."""
    if kind not in PLANT_KINDS:
        raise ConfigError(_message("plant.kind", kind, "is not a valid choice",
                                   "one of " + ", ".join(repr(k) for k in PLANT_KINDS), "the plant"), "plant.kind")
    own = get_plant(kind).sections
    return types.MappingProxyType({name: own.get(name, cls) for name, cls in SECTIONS.items()})


@dataclass(frozen=True)
class Config:
    """A complete, validated simulation configuration (see the module docstring).

    Sections: ``plant``, ``target``, ``controller``, ``grid``, ``time``; each may also be given as
    a mapping of field values (missing fields take the defaults).  Derived, read-only: ``N1``,
    ``N2``, ``h1``, ``h2`` (also on ``cfg.grid``), ``K``, ``record_stride``, ``control_stride``,
    ``n_state``.
    """

    plant: PlantConfig = field(default_factory=PlantConfig)
    target: TargetConfig = field(default_factory=TargetConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    grid: GridConfig = field(default_factory=GridConfig)
    time: TimeConfig = field(default_factory=TimeConfig)
    control: ControlConfig = field(default_factory=ControlConfig)
    disturbance: DisturbanceConfig = field(default_factory=DisturbanceConfig)
    linear: LinearConfig = field(default_factory=LinearConfig)

    def __post_init__(self) -> None:
        """Check the section types (those of the plant that plant.kind names), then the cells per link;
        bind the lengths to a grid copy."""
        kind = _kind_of(self.plant)
        sections = sections_of(kind)
        for name, cls in sections.items():
            value = getattr(self, name)
            if isinstance(value, Mapping):
                object.__setattr__(self, name, cls.from_dict(value))  # type: ignore[attr-defined]
            elif isinstance(value, _Section) and not isinstance(value, cls) and value == type(value)() and \
                    type(value) is SECTIONS.get(name):
                object.__setattr__(self, name, cls())  # the default plant's defaults: this plant's
            elif not isinstance(value, cls):
                raise ConfigError(f"{name} = {_show(value)} has the wrong type "
                                  f"({type(value).__name__}): expected a {cls.__name__} or a "
                                  f"mapping of its fields", name)
        if self.control.period > 0:
            ratio = self.control.period / self.time.dt
            if not ratio <= MAX_STEPS:
                raise ConfigError(_message("control.period", self.control.period, "is out of range",
                                           f"0 (continuous) or n time.dt with n <= {_fmt(MAX_STEPS)}",
                                           "control period"), "control.period")
            n = round(ratio)
            if n < 1 or abs(self.control.period - n * self.time.dt) > RECORD_TOLERANCE * self.control.period:
                raise ConfigError(_message(
                    "control.period", self.control.period,
                    f"is not a multiple of time.dt = {_fmt(self.time.dt)} s",
                    "0 (continuous) or n dt for an integer n >= 1", "control period"), "control.period")
        plant = get_plant(kind)
        for k, (t, _) in enumerate(self.plant.mt_schedule):  # each change on a step boundary
            ratio = t / self.time.dt
            if not ratio <= MAX_STEPS:
                raise ConfigError(_message(
                    f"plant.mt_schedule[{k}][0]", t, "is out of range",
                    f"change times t = n time.dt with n <= {_fmt(MAX_STEPS)}", "payload change time"),
                    "plant.mt_schedule")
            n = round(ratio)
            if n < 1 or abs(t - n * self.time.dt) > RECORD_TOLERANCE * t:
                raise ConfigError(_message(
                    f"plant.mt_schedule[{k}][0]", t, f"is not a multiple of time.dt = {_fmt(self.time.dt)} s",
                    f"change times t = n dt for an integer n >= 1, e.g. {_fmt(max(n, 1) * self.time.dt)} s",
                    "payload change time"), "plant.mt_schedule")
        self.disturbance.check_time_step(self.time.dt)
        blocks = plant.state_blocks(self)
        for table in ("rtol_blocks", "atol_blocks"):
            for name, value in getattr(self.time, table).items():
                if name not in blocks:
                    raise ConfigError(_message(
                        f"time.{table}.{name}", value, f"names no state block of this {self.kind} configuration",
                        "a block of Simulator.layout: " + ", ".join(blocks),
                        "tolerance of a named state block"), f"time.{table}.{name}")
        if self.controller.kind == "linear":
            self._check_linear()
        if self.time.record != ("all",):
            self._check_record()
        dx = self.grid.dx
        lengths = plant.lengths(self)
        dx_max = min(lengths) / (MIN_CELLS - 0.5)
        dx_min = max(lengths) / (MAX_CELLS + 0.5)
        for i, length in enumerate(lengths, start=1):
            n = self.grid.cells(length)
            if n < MIN_CELLS or n > MAX_CELLS:
                problem = "is too coarse" if n < MIN_CELLS else "is too fine"
                if len(lengths) == 1:
                    raise ConfigError(
                        f"grid.dx = {_show(dx)} {problem}: the link (L = {_fmt(length)} m) gets N = {n} cells; "
                        f"expected {MIN_CELLS} <= N <= {MAX_CELLS}, i.e. {_fmt(dx_min)} < dx <= {_fmt(dx_max)} m "
                        "(N = floor(L/dx + 0.5))", "grid.dx")
                raise ConfigError(
                    f"grid.dx = {_show(dx)} {problem}: link {i} (L{i} = {_fmt(length)} m) gets "
                    f"N{i} = {n} cells; expected {MIN_CELLS} <= N_i <= {MAX_CELLS} cells on each "
                    f"link, i.e. {_fmt(dx_min)} < dx <= {_fmt(dx_max)} m for these lengths "
                    f"(N_i = floor(L_i/dx + 0.5))", "grid.dx")
        # The grid's derived quantities need the lengths: bind them to a private copy, so that the
        # caller's GridConfig (possibly shared with other configurations) is never modified.
        grid = copy.copy(self.grid)
        object.__setattr__(grid, "_link_lengths", lengths)
        object.__setattr__(self, "grid", grid)
        # the records of a run must fit the memory limit: refused now, not by a failed allocation later
        rows, row, work = self.memory_estimate()
        if rows * row + work > self.time.memory_limit:
            raise ConfigError(
                f"this run would take {_fmt((rows * row + work) / 1e9)} GB: records "
                f"{_fmt(rows * row / 1e9)} GB ({_fmt(rows)} records of {_fmt(row)} bytes) and workspace "
                f"{_fmt(work / 1e9)} GB ({self.n_state} states, {self.time.integrator}), above "
                f"time.memory_limit = {_fmt(self.time.memory_limit / 1e9)} GB: raise time.record_every, "
                "shorten time.duration or coarsen grid.dx, or raise time.memory_limit",
                "time.memory_limit")

    def _check_linear(self) -> None:
        """The [linear] section against the plant's signals, by the core, which owns those rules."""
        from . import _core

        try:
            _core.validate_config({"plant": {"kind": self.kind}, "controller": {"kind": "linear"},
                                   "linear": self.linear.to_dict(),
                                   "time": {"dt": self.time.dt, "record_every": self.time.record_every,
                                            "duration": self.time.duration},
                                   "control": {"period": self.control.period}})
        except ValueError as err:
            raise ConfigError(str(err), str(err).split(" ", 1)[0].split("[", 1)[0]) from None

    def _check_record(self) -> None:
        """time.record against the plant's record fields and groups, by the core, which owns them."""
        from . import _core

        try:
            kept = _core.recorded_fields({"plant": {"kind": self.kind}, "time": {"record": list(self.time.record)}})
        except ValueError as err:
            raise ConfigError(str(err), "time.record") from None
        object.__setattr__(self, "_recorded", tuple(kept))

    # ----------------------------------------------------------------- derived quantities
    @property
    def recorded(self) -> Tuple[str, ...]:
        """The record fields a run keeps: ``time.record`` with ``'all'`` and the groups expanded, in the
        plant's order (``t`` first, always)."""
        kept = self.__dict__.get("_recorded")
        if kept is None:
            from . import _core

            kept = tuple(name for name, *_ in _core.PLANTS[self.kind]["records"])
            object.__setattr__(self, "_recorded", kept)
        return tuple(kept)

    @property
    def kind(self) -> str:
        """The plant (``plant.kind``)."""
        return str(self.plant.kind)

    @property
    def sections(self) -> Mapping[str, type]:
        """This configuration's sections by name (its plant's: :func:`sections_of`)."""
        return sections_of(self.kind)

    def _links(self, what: str) -> None:
        """Refuse a grid attribute (N1, h1, N, h, ...) that this plant's links do not have."""
        names = get_plant(self.kind).cell_names
        if what not in names and what not in tuple("h" + n[1:] for n in names):
            grid = ", ".join(f"cfg.{n}" for n in names) + ", " + ", ".join(f"cfg.h{n[1:]}" for n in names)
            raise AttributeError(f"{what} is not defined for plant.kind = {self.kind!r}: its grid is {grid}")

    @property
    def N1(self) -> int:
        """Cells on link 1, floor(L1/dx + 0.5) (the two-link arm)."""
        self._links("N1")
        return self.grid.cells(self.plant.L1)

    @property
    def N2(self) -> int:
        """Cells on link 2, floor(L2/dx + 0.5) (the two-link arm)."""
        self._links("N2")
        return self.grid.cells(self.plant.L2)

    @property
    def h1(self) -> float:
        """Cell width on link 1, L1/N1 (m) (the two-link arm)."""
        self._links("h1")
        return self.grid.spacing(self.plant.L1)

    @property
    def h2(self) -> float:
        """Cell width on link 2, L2/N2 (m) (the two-link arm)."""
        self._links("h2")
        return self.grid.spacing(self.plant.L2)

    @property
    def N(self) -> int:
        """Cells on the link, floor(L/dx + 0.5) (the single link)."""
        self._links("N")
        return self.grid.cells(cast(Any, self.plant).L)

    @property
    def h(self) -> float:
        """Cell width on the link, L/N (m) (the single link)."""
        self._links("h")
        return self.grid.spacing(cast(Any, self.plant).L)

    @property
    def cells(self) -> Dict[str, int]:
        """The cells of each link by name (``{"N1": 10, "N2": 13}``, or ``{"N": 13}``)."""
        plant = get_plant(self.kind)
        return {name: self.grid.cells(length) for name, length in zip(plant.cell_names, plant.lengths(self))}

    @property
    def K(self) -> int:
        """Number of RBF neurons (len of sigma, centers, W0; the two-link arm's 'rbf')."""
        return self.controller.K

    @property
    def record_stride(self) -> int:
        """Steps between records, round(record_every / dt)."""
        return self.time.record_stride

    @property
    def control_stride(self) -> int:
        """Steps per control period (0 for continuous-time control)."""
        return int(round(self.control.period / self.time.dt))

    def memory_estimate(self) -> Tuple[int, float, float]:
        """(records of a run, bytes per record, workspace bytes): what time.memory_limit bounds."""
        n = self.n_state
        rows = math.floor(self.time.duration / self.time.record_every + 1e-9) + 1
        law = get_plant(self.kind).state_sizes(self)[2]
        return rows, self._row_bytes(law), workspace_bytes(n, self.time.integrator)

    def _row_bytes(self, nc: int) -> float:
        """Bytes of one record row: the fields time.record keeps, with a law state of ``nc`` entries."""
        plant = get_plant(self.kind)
        if self.time.record == ("all",):
            return plant.row_bytes(self, nc)
        from . import _core

        cells = {name: self.grid.cells(length) for name, length in zip(plant.cell_names, plant.lengths(self))}
        kept = set(self.recorded)
        width = 0
        for name, w, *_ in _core.PLANTS[self.kind]["records"]:
            if name in kept:
                width += nc if w == "nc" else cells[w[:-2]] + 1 if w.endswith("+1") else int(w)
        return 8.0 * width

    @property
    def n_positions(self) -> int:
        """Position entries of the state (two-link: 2 + N1 + N2, + 2 tip slopes for rotary tips; single
        link: 1 + N, + 1 tip slope for Jt > 0)."""
        return get_plant(self.kind).state_sizes(self)[0]

    @property
    def n_state(self) -> int:
        """Length of the state vector with the built-in law ``controller.kind``: 2 n_positions + the plant's
        first-order states (the two-link arm's integrals I1, I2) + the law's state (K weights for 'rbf',
        the adapted masses for 'adaptive').  With a controller of your own its state size counts instead:
        ``Simulator.n_state`` is the simulator's own count."""
        npos, nint, law = get_plant(self.kind).state_sizes(self)  # (checked against the core by the tests)
        return 2 * npos + nint + law

    def gain_condition(self) -> Tuple[float, float, bool]:
        """The gain condition (72) as ``(k5, bound, k5 > bound)``.

        bound = (rho2 L2 + mt_max) / (2 m2_min), with the plant's rho2, L2 and the controller's
        bounds m2_min, mt_max.
        For the nominal case, bound = (0.2 * 0.8 + 2.5) / (2 * 0.58) = 2.29 (82).
        """
        condition = get_plant(self.kind).gain_condition
        if condition is None:
            raise AttributeError(f"plant.kind = {self.kind!r} has no gain condition (the two-link arm's is (72))")
        return condition.value(self)

    def _grid_words(self) -> str:
        """The derived grid in words: ``N1 = 10, h1 = 0.06 m; N2 = 13, h2 = 0.0615385 m``."""
        plant = get_plant(self.kind)
        parts = []
        for name, length in zip(plant.cell_names, plant.lengths(self)):
            parts.append(f"{name} = {self.grid.cells(length)}, h{name[1:]} = {_fmt(self.grid.spacing(length))} m")
        return "; ".join(parts)

    # ----------------------------------------------------------------- conversion
    def to_dict(self) -> Dict[str, Dict[str, Any]]:
        """Nested plain dict: sections -> fields, tuples as lists (a fresh copy)."""
        return {name: getattr(self, name).to_dict() for name in self.sections}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "Config":
        """Build a Config from a nested mapping; missing sections or fields take the defaults.

        Unknown sections or keys raise :class:`ConfigError` with the closest valid name.
        """
        if not isinstance(d, Mapping):
            raise ConfigError(f"configuration = {_show(d)} has the wrong type "
                              f"({type(d).__name__}): expected a mapping of sections "
                              + ", ".join(SECTIONS))
        known = sections_of(_kind_of(d.get("plant")))
        for key in d:
            if key not in known:
                raise _unknown_section(str(key), known)
        given = [f"{name}.{k}" for name in known if isinstance(d.get(name), Mapping)
                 for k in getattr(known[name], "flatten", lambda x: x)(d[name])]
        try:
            sections = {name: known[name].from_dict(d[name])  # type: ignore[attr-defined]
                        for name in known if name in d}
            return cls(**sections)
        except ConfigError as err:  # a check across fields: name the fields the mapping sets
            raise _blame(err, given, given=True) from None

    def to_toml(self) -> str:
        """TOML text with one comment line per field (symbol, unit, doc, allowed values)."""
        lines = [f"# {line}" for line in get_plant(self.kind).toml_header] + [""]
        for name in self.sections:
            section = getattr(self, name)
            lines.append(f"[{name}]")
            for f in dataclasses.fields(section):
                md = f.metadata
                symbol = "" if md["symbol"] == "–" else md["symbol"] + " "
                unit = "" if md["unit"] == "–" else f"[{md['unit']}] "
                allowed = md["constraint"].describe(f.name)
                lines.append(f"# {symbol}{unit}{md['doc']}; allowed: {allowed}")
                lines.append(f"{f.name} = {_toml_value(getattr(section, f.name))}")
            if name == "grid":
                lines.append("# derived: " + self._grid_words())
            lines.append("")
        return "\n".join(lines)

    @classmethod
    def from_toml(cls, text: str) -> "Config":
        """Parse TOML text (as written by :meth:`to_toml`, or any subset of it)."""
        return cls.from_dict(parse_toml(text))

    @classmethod
    def load(cls, path: Union[str, "os.PathLike[str]"]) -> "Config":
        """Read a TOML configuration file; errors are prefixed with the file name."""
        with open(path, "r", encoding="utf-8") as fh:
            text = fh.read()
        try:
            return cls.from_toml(text)
        except ConfigError as exc:
            raise ConfigError(f"{os.fspath(path)}: {exc}", exc.field) from exc

    def save(self, path: Union[str, "os.PathLike[str]"]) -> None:
        """Write :meth:`to_toml` to ``path`` (UTF-8)."""
        with open(path, "w", encoding="utf-8") as fh:
            fh.write(self.to_toml())

    def replace(self, **changes: Any) -> "Config":
        """A new validated Config with some values changed; ``self`` is unchanged.

        Keys are dotted field names (``"plant.mt"``) or section names; a section name takes a
        section object (used as is) or a mapping of field changes relative to the current section::

            cfg.replace(**{"plant.mt": 2.5, "controller.k5": 12})
            cfg.replace(time={"dt": 1e-4}, grid=GridConfig(dx=0.03))
        """
        # the plant first: another plant.kind brings its own sections (at their defaults, with the changes)
        kind = self.kind
        if "plant.kind" in changes:
            kind = _kind_of({"kind": changes["plant.kind"]})
        elif "plant" in changes and (not isinstance(changes["plant"], Mapping) or "kind" in changes["plant"]):
            kind = _kind_of(changes["plant"])
        known = sections_of(kind)
        whole: Dict[str, Any] = {}
        dotted: Dict[str, Dict[str, Any]] = {name: {} for name in known}
        tables: Dict[str, Dict[str, Dict[str, Any]]] = {name: {} for name in known}  # sub-tables by dotted keys
        entries: Dict[str, Dict[str, Dict[str, Any]]] = {name: {} for name in known}  # "controller.params.NAME"
        for key, value in changes.items():
            if "." in key:
                section, _, name = key.partition(".")
                if section not in known:
                    raise _unknown_section(key, known)
                cls = known[section]
                sub, _, field = name.partition(".")
                if (getattr(cls, "flatten", None) is not None and name not in cls.field_names()  # type: ignore[attr-defined]
                        and (field or isinstance(value, Mapping))):
                    # a sub-table as TOML writes it: "disturbance.f2.kind" = ..., or "disturbance.f2" = {...}
                    table = tables[section].setdefault(sub, {})
                    for k, v in ({field: value} if field else dict(value)).items():
                        if k in table:
                            raise ConfigError(f"{section}.{sub}.{k} is given twice; keep one", f"{section}.{sub}.{k}")
                        table[k] = v
                    continue
                if field and is_table_field(cls, sub):  # "controller.params.gain": one entry of the table
                    entries[section].setdefault(sub, {})[field] = value
                    continue
                if name not in cls.field_names():  # type: ignore[attr-defined]
                    raise cls._unknown_key(name)  # type: ignore[attr-defined]
                dotted[section][name] = value
            elif key in known:
                whole[key] = value
            else:
                raise _unknown_section(key, known)
        sections: Dict[str, Any] = {}
        for name, cls in known.items():
            mine = getattr(self, name)
            if not isinstance(mine, cls):  # another plant's section: this plant's defaults
                mine = cls()
            base = whole.get(name, mine)
            updates = dict(dotted[name])
            flatten = getattr(cls, "flatten", None)    # sub-tables (the disturbance channels)
            if tables[name]:
                updates = flatten({**updates, **tables[name]})  # type: ignore[misc]
            if isinstance(base, Mapping) and flatten is not None:
                base = flatten(base)
            if isinstance(base, Mapping):
                for key in base:
                    if key not in cls.field_names():  # type: ignore[attr-defined]
                        raise cls._unknown_key(str(key))  # type: ignore[attr-defined]
                twice = sorted(set(base) & set(updates))
                if twice:  # one field in two forms: never a silent choice
                    raise ConfigError(f"{name}.{twice[0]} is given twice: as '{name}.{twice[0]}' and in {name}="
                                      f"{{...}}; keep one", f"{name}.{twice[0]}")
                updates = {**dict(base), **updates}
                base = mine
            elif not isinstance(base, cls):
                raise ConfigError(f"{name} = {_show(base)} has the wrong type "
                                  f"({type(base).__name__}): expected a {cls.__name__} or a "
                                  f"mapping of its fields", name)
            for tname, new in entries[name].items():  # entries of a table: into the table the section keeps
                if tname in updates:
                    raise ConfigError(f"{name}.{tname} is given twice: as a table and as '{name}.{tname}."
                                      f"{next(iter(new))}'; keep one", f"{name}.{tname}")
                current = getattr(base, tname)
                updates[tname] = {**(dict(current) if isinstance(current, Mapping) else {}), **new}
            try:
                sections[name] = dataclasses.replace(base, **updates) if updates else base
            except ConfigError as err:
                raise _blame(err, [f"{name}.{k}" for k in updates]) from None
        try:
            return Config(**sections)
        except ConfigError as err:  # a check across fields: name the change that broke it
            raise _blame(err, [f"{n}.{k}" for n, sec in sections.items() if sec is not getattr(self, n)
                               for k in sec.field_names()
                               if getattr(sec, k) != getattr(getattr(self, n), k, None)]) from None


# ---------------------------------------------------------------------------------------------
# presets and helpers


def paper_config() -> Config:
    """The paper's nominal case, eq. (80)-(85) (the defaults of every section)."""
    return Config()


def comparison_config() -> Config:
    """The comparison case of Tables 1-2 (Ref. [6]'s model); everything else as nominal."""
    return Config(plant=PlantConfig(L1=0.6, L2=0.6, EI1=2.0, EI2=4.0, rho1=0.2, rho2=0.2,
                                    Jm1=0.05, Jm2=0.06, Jt1=0.1, Jt2=2.0,
                                    m1=0.6, m2=0.7, mt=2.0))


def check_gain_condition(cfg: Config, stacklevel: int = 2) -> Tuple[float, float, bool]:
    """Return :meth:`Config.gain_condition`; warn with :class:`GainConditionWarning` if it fails.

    The condition (72) is only meaningful for the boundary laws (kinds ``"rbf"`` and
    ``"boundary"``); for ``"pd"`` and ``"none"`` nothing is ever issued.
    """
    condition = get_plant(cfg.kind).gain_condition
    if condition is None:  # the condition is a plant's boundary laws' (the two-link arm's (72))
        return math.nan, math.nan, True
    k5, bound, satisfied = condition.value(cfg)
    if not satisfied and cfg.controller.kind in condition.laws:
        warnings.warn(GainConditionWarning(
            f"controller.{condition.gain} = {_show(k5)} does not satisfy the gain condition {condition.label}: "
            f"expected {condition.gain} > {condition.bound} = {bound:.4g}; the stability proof does not "
            f"cover this configuration (the condition is sufficient, not necessary)"),
            stacklevel=stacklevel)
    return k5, bound, satisfied


def json_schema(kind: str = DEFAULT_PLANT) -> Dict[str, Any]:
    """A JSON Schema (draft 2020-12) of a configuration of plant ``kind``, generated from the field list:
    every section and field with its type, range, default, unit (``x-unit``), the paper's symbol
    (``x-symbol``) and its description.  The rules between fields (``time.dt <= time.duration``,
    ``record_every`` a multiple of ``dt``, the grid's cell counts, the memory limit) are checked by
    :class:`Config` and ``flexarm check``, not by the schema."""
    return json_schema_of(sections_of(kind))


#: The fields each disturbance kind reads (besides kind, and the shape of a load along a link).
_DISTURBANCE_FIELDS = {"none": (), "constant": ("amplitude",), "step": ("amplitude", "time"),
                       "sine": ("amplitude", "frequency", "phase", "time"),
                       "noise": ("amplitude", "frequency", "time", "seed"), "series": ("amplitude", "series")}


def ignored_fields(cfg: Config) -> Dict[str, str]:
    """The fields set away from their defaults that this configuration's choices ignore, each with why:
    a law's fields another law has, a disturbance kind's fields another kind has, the adaptive
    integrator's tolerances under a fixed step, a quintic's ramp time under a step, the [linear] section
    under another law, the noise seed without noise.  ``flexarm check`` and ``flexarm run`` report them."""
    out: Dict[str, str] = {}

    def off_default(section: Any, name: str) -> bool:
        return getattr(section, name) != getattr(type(section)(), name)

    law = cfg.controller.kind
    used = get_plant(cfg.kind).law_fields.get(law, ())
    for name in cfg.controller.field_names():
        if name not in ("kind", "params") and name not in used and off_default(cfg.controller, name):
            out[f"controller.{name}"] = f"controller.kind = {law!r} does not read it"
    d = cfg.disturbance
    for ch in type(d).CHANNELS:
        kind = getattr(d, f"{ch}_kind")
        for part in ("amplitude", "frequency", "phase", "time", "seed", "series", "shape"):
            name = f"{ch}_{part}"
            if not hasattr(d, name) or not off_default(d, name):
                continue
            if part == "shape" and kind != "none" or part in _DISTURBANCE_FIELDS[kind]:
                continue
            out[f"disturbance.{name}"] = f"disturbance.{ch}_kind = {kind!r} does not read it"
    if cfg.time.integrator not in ERROR_CONTROLLED:
        for name in ("rtol", "atol", "max_step", "rtol_blocks", "atol_blocks"):
            if off_default(cfg.time, name):
                out[f"time.{name}"] = (f"the error-controlled integrators' ({', '.join(ERROR_CONTROLLED)}); "
                                       f"time.integrator = {cfg.time.integrator!r}")
    if cfg.time.integrator != "trapezoidal" and off_default(cfg.time, "newton"):
        out["time.newton"] = f"the trapezoidal rule's Newton stop; time.integrator = {cfg.time.integrator!r}"
    if cfg.target.profile == "step" and off_default(cfg.target, "ramp_time"):
        out["target.ramp_time"] = "the quintic reference's; target.profile = 'step'"
    if law != "linear":
        for name in cfg.linear.field_names():
            if off_default(cfg.linear, name):
                out[f"linear.{name}"] = f"the linear law's; controller.kind = {law!r}"
    c = cfg.control
    if off_default(c, "seed") and not any(getattr(c, n) > 0 for n in c.field_names() if n.startswith("noise_")):
        out["control.seed"] = "the measurement noise's seed; no noise is configured"
    return out


def describe(cfg: Config) -> str:
    """A short multi-line summary: plant, law, derived grid, state size, time stepping (and the two-link
    arm's gain condition)."""
    c, t = cfg.controller, cfg.time
    rows, row, work = cfg.memory_estimate()
    n_law = get_plant(cfg.kind).state_sizes(cfg)[2]
    plant = get_plant(cfg.kind)
    first, state = plant.describe_state(cfg)
    parts = list(state)
    if c.kind == "rbf":
        parts.append(f"{cfg.K} RBF weights")
    elif n_law:
        parts.append(f"{n_law} law state{'s' if n_law > 1 else ''}")
    lines = [
        first,
        f"grid: {cfg._grid_words()} (dx = {_fmt(cfg.grid.dx)} m)",
        f"state: {cfg.n_state} entries ({', '.join(parts)})",
        f"time: dt = {_fmt(t.dt)} s, duration = {_fmt(t.duration)} s, record every "
        f"{cfg.record_stride} steps ({_fmt(t.record_every)} s)",
        f"records: {_fmt(rows)} rows of {_fmt(row)} bytes = {_fmt(rows * row / 1e6)} MB; workspace about "
        f"{_fmt(work / 1e6)} MB (time.memory_limit = "
        f"{_fmt(t.memory_limit / 1e9)} GB)",
    ]
    if t.record != ("all",):
        lines.append(f"recorded fields (time.record): {', '.join(cfg.recorded)}")
    condition = plant.gain_condition
    if condition is not None:
        k5, bound, ok = condition.value(cfg)
        if c.kind in condition.laws:
            verdict = "satisfied" if ok else "NOT satisfied (warning: outside the stability proof)"
            lines.append(f"gain condition {condition.label}: {condition.gain} = {_fmt(k5)} > {condition.bound} = "
                         f"{bound:.4g}: {verdict}")
        else:
            lines.append(f"gain condition {condition.label}: not used by controller {c.kind!r} (bound {bound:.4g})")
    lines += [f"ignored: {name} ({why})" for name, why in ignored_fields(cfg).items()]
    return "\n".join(lines)


def field_info(name: str, kind: str = DEFAULT_PLANT) -> Dict[str, Any]:
    """Metadata of a dotted field (``"plant.EI1"``) of plant ``kind``'s configuration: symbol, unit, doc,
    allowed values, default."""
    section, _, key = name.partition(".")
    known = sections_of(kind)
    if section not in known or not key:
        raise _unknown_section(name, known)
    cls = known[section]
    fields = {f.name: f for f in dataclasses.fields(cls)}
    if key not in fields:
        raise cls._unknown_key(key)  # type: ignore[attr-defined]
    f = fields[key]
    return {"name": name, "symbol": f.metadata["symbol"], "unit": f.metadata["unit"],
            "doc": f.metadata["doc"], "allowed": f.metadata["constraint"].describe(key),
            "default": _plain(f.default)}
