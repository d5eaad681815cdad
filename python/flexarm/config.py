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
"""
from __future__ import annotations

import copy
import dataclasses
import json
import math
import os
import types
import warnings
from dataclasses import dataclass, field
from typing import Any, Dict, List, Mapping, Tuple, Union

from .config_fields import (MAX_TOML_DEPTH, Choice, Constraint, ConfigError, GainConditionWarning,  # noqa: F401
                            Integer, Real, RealMatrix, RealVector, Schedule, _ALL_SECTIONS, _Section, _as_list, _fmt,
                            _message, _param, _plain, _show, _suggest, parse_toml, _FINITE, _NONNEGATIVE, _POSITIVE)
from .config_sections import (DISTURBANCE_CHANNELS, DISTURBANCE_KINDS, INTEGRATORS, MAX_CELLS,  # noqa: F401
                              MAX_STEPS, MIN_CELLS, NOISE_COMPONENTS, PROFILES, RECORD_TOLERANCE, VELOCITIES,
                              ControlConfig, DisturbanceConfig, GridConfig, TargetConfig, TimeConfig)
from .plants import get_plant
# Config's field types are the one plant's own sections (the registry's "two_link"): re-exported here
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
    "field_info",
]


#: +inf, the default actuator limit ("no limit"); a module name so that ``eval(repr(cfg))`` works.
inf = math.inf


def record_row_bytes(N1: int, N2: int, nc: int) -> float:
    """Bytes of one record row (every field of flexarm._core.RECORD_FIELDS) for the grid and a law
    state of ``nc`` entries."""
    return 8.0 * (22 + N1 + N2 + nc)


def workspace_bytes(n_state: int, integrator: str) -> float:
    """Estimated peak bytes of a simulator's own memory besides its records: the trapezoidal rule's
    sparsity probe (one byte per entry of dF/dy, n², at set-up) and its banded Newton matrix and
    vectors (about 800 bytes per state); the explicit scheme's vectors and its border block.
    Measured peak RSS above the interpreter: 27, 97 and 321 MB at 4 678, 9 346 and 17 512 states
    (trapezoidal), 4 MB at 17 512 (explicit)."""
    n = float(n_state)
    return (n * n if integrator in ("trapezoidal", "adaptive") else 5e5) + 800.0 * n


#: The sections of a :class:`Config`, by attribute name, in order.
SECTIONS: Mapping[str, type] = types.MappingProxyType({
    "plant": PlantConfig,
    "target": TargetConfig,
    "controller": ControllerConfig,
    "grid": GridConfig,
    "time": TimeConfig,
    "control": ControlConfig,
    "disturbance": DisturbanceConfig,
})
_ALL_SECTIONS.update(SECTIONS)


# ---------------------------------------------------------------------------------------------
# the whole configuration


def _unknown_section(name: str) -> ConfigError:
    """A :class:`ConfigError` for an unknown section (or dotted key), with the closest name."""
    candidates = list(SECTIONS) + [f"{s}.{f}" for s, c in SECTIONS.items()
                                   for f in c.field_names()]  # type: ignore[attr-defined]
    close = _suggest(name, candidates)
    if close is None:
        for s, c in SECTIONS.items():
            if name in c.field_names():  # type: ignore[attr-defined]
                close = f"{s}.{name}"
                break
    hint = f"; did you mean {close!r}?" if close else \
        "; valid sections are " + ", ".join(SECTIONS)
    return ConfigError(f"unknown section {name!r}{hint}", name)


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

    def __post_init__(self) -> None:
        """Check the section types, then the cells per link; bind the lengths to a grid copy."""
        for name, cls in SECTIONS.items():
            value = getattr(self, name)
            if isinstance(value, Mapping):
                object.__setattr__(self, name, cls.from_dict(value))  # type: ignore[attr-defined]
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
        nyquist = 0.5 / self.time.dt
        dist = self.disturbance
        for ch in DISTURBANCE_CHANNELS:
            kind, amp = getattr(dist, f"{ch}_kind"), getattr(dist, f"{ch}_amplitude")
            f, series = getattr(dist, f"{ch}_frequency"), getattr(dist, f"{ch}_series")
            active = kind != "none" and amp != 0.0
            if kind in ("sine", "noise") and active and not f <= nyquist:  # what the time step can represent
                raise ConfigError(_message(
                    f"disturbance.{ch}_frequency", f, "is out of range",
                    f"{ch}_frequency <= 1/(2 time.dt) = {_fmt(nyquist)} Hz (the time step's Nyquist frequency)",
                    f"frequency of a '{kind}' disturbance"), f"disturbance.{ch}_frequency")
            if kind == "noise" and active and not f > 0:
                raise ConfigError(_message(f"disturbance.{ch}_frequency", f, "is out of range",
                                           f"{ch}_frequency > 0 Hz", "the bandwidth of a 'noise' disturbance"),
                                  f"disturbance.{ch}_frequency")
            if kind == "noise" and amp < 0:
                raise ConfigError(_message(f"disturbance.{ch}_amplitude", amp, "is out of range",
                                           f"{ch}_amplitude >= 0", "the standard deviation of a 'noise' disturbance"),
                                  f"disturbance.{ch}_amplitude")
            if kind == "series" and len(series) < 2:
                raise ConfigError(_message(f"disturbance.{ch}_series", list(series), "is too short",
                                           "at least 2 [t, value] pairs for kind 'series'", "a time series"),
                                  f"disturbance.{ch}_series")
            if kind == "series" and amp == 0.0:
                raise ConfigError(_message(f"disturbance.{ch}_amplitude", amp, "is out of range",
                                           "nonzero for kind 'series' (it scales the series: 1 takes it as given)",
                                           "scale of the series"), f"disturbance.{ch}_amplitude")
            shape = getattr(dist, f"{ch}_shape", ())
            if len(shape) == 1:
                raise ConfigError(_message(f"disturbance.{ch}_shape", [list(r) for r in shape], "is too short",
                                           "empty (uniform) or at least 2 [x/L, factor] pairs", "the load's shape"),
                                  f"disturbance.{ch}_shape")
            if kind != "series" and series:
                raise ConfigError(_message(f"disturbance.{ch}_series", [list(r) for r in series], "is not used",
                                           f"empty unless {ch}_kind = 'series' (it is {kind!r})", "a time series"),
                                  f"disturbance.{ch}_series")
        dx = self.grid.dx
        lengths = (self.plant.L1, self.plant.L2)
        dx_max = min(lengths) / (MIN_CELLS - 0.5)
        dx_min = max(lengths) / (MAX_CELLS + 0.5)
        for i, length in enumerate(lengths, start=1):
            n = self.grid.cells(length)
            if n < MIN_CELLS or n > MAX_CELLS:
                problem = "is too coarse" if n < MIN_CELLS else "is too fine"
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

    # ----------------------------------------------------------------- derived quantities
    @property
    def N1(self) -> int:
        """Cells on link 1, floor(L1/dx + 0.5)."""
        return self.grid.cells(self.plant.L1)

    @property
    def N2(self) -> int:
        """Cells on link 2, floor(L2/dx + 0.5)."""
        return self.grid.cells(self.plant.L2)

    @property
    def h1(self) -> float:
        """Cell width on link 1, L1/N1 (m)."""
        return self.grid.spacing(self.plant.L1)

    @property
    def h2(self) -> float:
        """Cell width on link 2, L2/N2 (m)."""
        return self.grid.spacing(self.plant.L2)

    @property
    def K(self) -> int:
        """Number of RBF neurons (len of sigma, centers, W0)."""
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
        return rows, record_row_bytes(self.N1, self.N2, n - 2 * self.n_positions - 2), workspace_bytes(n, self.time.integrator)

    @property
    def n_positions(self) -> int:
        """Position entries of the state: 2 + N1 + N2 (+ 2 tip slopes for rotary tips)."""
        return 2 + self.N1 + self.N2 + (2 if self.plant.tip_moment == "rotary" else 0)

    @property
    def n_state(self) -> int:
        """Length of the state vector with the built-in law ``controller.kind``: 2 n_positions + 2
        integrals + the law's state (K weights for 'rbf', the adapted masses for 'adaptive').  With a
        controller of your own its state size counts instead: ``Simulator.n_state`` is the
        simulator's own count."""
        build_model = get_plant().build_model  # the twin's law state sizes (checked against the core)

        return 2 * self.n_positions + 2 + build_model(self).K

    def gain_condition(self) -> Tuple[float, float, bool]:
        """The gain condition (72) as ``(k5, bound, k5 > bound)``.

        bound = (rho2 L2 + mt_max) / (2 m2_min), with the plant's rho2, L2 and the controller's
        bounds m2_min, mt_max.
        For the nominal case, bound = (0.2 * 0.8 + 2.5) / (2 * 0.58) = 2.29 (82).
        """
        c = self.controller
        bound = (self.plant.rho2 * self.plant.L2 + c.mt_max) / (2.0 * c.m2_min)
        return c.k5, bound, c.k5 > bound

    # ----------------------------------------------------------------- conversion
    def to_dict(self) -> Dict[str, Dict[str, Any]]:
        """Nested plain dict: sections -> fields, tuples as lists (a fresh copy)."""
        return {name: getattr(self, name).to_dict() for name in SECTIONS}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "Config":
        """Build a Config from a nested mapping; missing sections or fields take the defaults.

        Unknown sections or keys raise :class:`ConfigError` with the closest valid name.
        """
        if not isinstance(d, Mapping):
            raise ConfigError(f"configuration = {_show(d)} has the wrong type "
                              f"({type(d).__name__}): expected a mapping of sections "
                              + ", ".join(SECTIONS))
        for key in d:
            if key not in SECTIONS:
                raise _unknown_section(str(key))
        sections = {name: SECTIONS[name].from_dict(d[name])  # type: ignore[attr-defined]
                    for name in SECTIONS if name in d}
        return cls(**sections)

    def to_toml(self) -> str:
        """TOML text with one comment line per field (symbol, unit, doc, allowed values)."""
        lines = ["# flexarm configuration (SI units). Every field is optional: a missing field",
                 "# takes the paper's nominal value, eq. (80)-(85).", ""]
        for name in SECTIONS:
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
                lines.append(f"# derived: N1 = {self.N1}, h1 = {_fmt(self.h1)} m; "
                             f"N2 = {self.N2}, h2 = {_fmt(self.h2)} m")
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
        whole: Dict[str, Any] = {}
        dotted: Dict[str, Dict[str, Any]] = {name: {} for name in SECTIONS}
        tables: Dict[str, Dict[str, Dict[str, Any]]] = {name: {} for name in SECTIONS}  # sub-tables by dotted keys
        for key, value in changes.items():
            if "." in key:
                section, _, name = key.partition(".")
                if section not in SECTIONS:
                    raise _unknown_section(key)
                cls = SECTIONS[section]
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
                if name not in cls.field_names():  # type: ignore[attr-defined]
                    raise cls._unknown_key(name)  # type: ignore[attr-defined]
                dotted[section][name] = value
            elif key in SECTIONS:
                whole[key] = value
            else:
                raise _unknown_section(key)
        sections: Dict[str, Any] = {}
        for name, cls in SECTIONS.items():
            base = whole.get(name, getattr(self, name))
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
                base = getattr(self, name)
            elif not isinstance(base, cls):
                raise ConfigError(f"{name} = {_show(base)} has the wrong type "
                                  f"({type(base).__name__}): expected a {cls.__name__} or a "
                                  f"mapping of its fields", name)
            try:
                sections[name] = dataclasses.replace(base, **updates) if updates else base
            except ConfigError as err:
                raise _blame(err, [f"{name}.{k}" for k in updates]) from None
        try:
            return Config(**sections)
        except ConfigError as err:  # a check across fields: name the change that broke it
            raise _blame(err, [f"{n}.{k}" for n, sec in sections.items() if sec is not getattr(self, n)
                               for k in sec.field_names() if getattr(sec, k) != getattr(getattr(self, n), k)]) from None


def _blame(err: ConfigError, changed: List[str]) -> ConfigError:
    """err, raised after the fields ``changed`` changed: as it is when it names one of them, else naming them
    (the user set time.dt; record_every is what the check finds wrong)."""
    if not err.field or not changed or err.field.split("[")[0] in changed:  # controller.sigma[5]: sigma's
        return err
    return ConfigError(f"{err} (after the change of {', '.join(changed)}: change {err.field} with it, or keep "
                       "the old value)", err.field)


def _toml_value(value: Any) -> str:
    """TOML text of a field value (float, str, tuple of floats, tuple of tuples of floats)."""
    if isinstance(value, bool):  # never a field value; guard anyway
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)  # shortest round-trip form, always with '.' or an exponent
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)  # a valid TOML basic string
    if isinstance(value, tuple):
        if value and all(isinstance(v, tuple) for v in value):
            rows = ",\n".join("    " + _toml_value(v) for v in value)
            return "[\n" + rows + ",\n]"
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise TypeError(f"cannot write {type(value).__name__} as TOML")  # pragma: no cover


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
    k5, bound, satisfied = cfg.gain_condition()
    if not satisfied and cfg.controller.kind in BOUNDARY_LAWS:
        warnings.warn(GainConditionWarning(
            f"controller.k5 = {_show(k5)} does not satisfy the gain condition (72): expected "
            f"k5 > (rho2 L2 + mt_max)/(2 m2_min) = {bound:.4g}; the stability proof does not "
            f"cover this configuration (the condition is sufficient, not necessary)"),
            stacklevel=stacklevel)
    return k5, bound, satisfied


def json_schema() -> Dict[str, Any]:
    """A JSON Schema (draft 2020-12) of a configuration, generated from the field list: every
    section and field with its type, range, default, unit (``x-unit``), the paper's symbol
    (``x-symbol``) and its description.  The rules between fields (``time.dt <= time.duration``,
    ``record_every`` a multiple of ``dt``, the grid's cell counts, the memory limit) are checked by
    :class:`Config` and ``flexarm check``, not by the schema."""
    sections: Dict[str, Any] = {}
    for name, cls in SECTIONS.items():
        props = {}
        for f in dataclasses.fields(cls):
            meta = f.metadata
            prop = dict(meta["constraint"].json_schema())
            unit = meta["unit"]
            prop["description"] = meta["doc"] + (f" [{unit}]" if unit not in ("", "-", "–") else "")
            default = _plain(f.default)
            if not (isinstance(default, float) and math.isinf(default)):
                prop["default"] = default
            prop["x-unit"] = unit
            prop["x-symbol"] = meta["symbol"]
            props[f.name] = prop
        sections[name] = {"type": "object", "description": (cls.__doc__ or "").strip().splitlines()[0],
                          "properties": props, "additionalProperties": False}
    return {"$schema": "https://json-schema.org/draft/2020-12/schema",
            "$id": "https://flexarm/config.schema.json", "title": "flexarm configuration",
            "description": "A flexarm configuration (TOML): every field optional, SI units; the rules between "
                           "fields are checked by flexarm itself.",
            "type": "object", "properties": sections, "additionalProperties": False}


def describe(cfg: Config) -> str:
    """A short multi-line summary: law, derived grid, state size, time stepping, gain condition."""
    p, c, t = cfg.plant, cfg.controller, cfg.time
    parts = [f"2 + N1 + N2{' + 2' if p.tip_moment == 'rotary' else ''} = {cfg.n_positions} "
             f"positions", f"{cfg.n_positions} rates", "2 integrals"]
    n_law = cfg.n_state - 2 * cfg.n_positions - 2
    if c.kind == "rbf":
        parts.append(f"{cfg.K} RBF weights")
    elif n_law:
        parts.append(f"{n_law} law state{'s' if n_law > 1 else ''}")
    k5, bound, ok = cfg.gain_condition()
    if c.kind in BOUNDARY_LAWS:
        verdict = "satisfied" if ok else "NOT satisfied (warning: outside the stability proof)"
        gain = (f"gain condition (72): k5 = {_fmt(k5)} > (rho2 L2 + mt_max)/(2 m2_min) = "
                f"{bound:.4g}: {verdict}")
    else:
        gain = f"gain condition (72): not used by controller {c.kind!r} (bound {bound:.4g})"
    rows, row, work = cfg.memory_estimate()
    return "\n".join([
        f"controller {c.kind!r}, tip moment {p.tip_moment!r}, integrator {t.integrator!r}",
        f"grid: N1 = {cfg.N1}, h1 = {_fmt(cfg.h1)} m; N2 = {cfg.N2}, h2 = {_fmt(cfg.h2)} m "
        f"(dx = {_fmt(cfg.grid.dx)} m)",
        f"state: {cfg.n_state} entries ({', '.join(parts)})",
        f"time: dt = {_fmt(t.dt)} s, duration = {_fmt(t.duration)} s, record every "
        f"{cfg.record_stride} steps ({_fmt(t.record_every)} s)",
        f"records: {_fmt(rows)} rows of {_fmt(row)} bytes = {_fmt(rows * row / 1e6)} MB; workspace about "
        f"{_fmt(work / 1e6)} MB (time.memory_limit = "
        f"{_fmt(t.memory_limit / 1e9)} GB)",
        gain,
    ])


def field_info(name: str) -> Dict[str, Any]:
    """Metadata of a dotted field (``"plant.EI1"``): symbol, unit, doc, allowed values, default."""
    section, _, key = name.partition(".")
    if section not in SECTIONS or not key:
        raise _unknown_section(name)
    cls = SECTIONS[section]
    fields = {f.name: f for f in dataclasses.fields(cls)}
    if key not in fields:
        raise cls._unknown_key(key)  # type: ignore[attr-defined]
    f = fields[key]
    return {"name": name, "symbol": f.metadata["symbol"], "unit": f.metadata["unit"],
            "doc": f.metadata["doc"], "allowed": f.metadata["constraint"].describe(key),
            "default": _plain(f.default)}
