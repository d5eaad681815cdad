"""Configuration of a flexarm simulation: plant, target, controller, grid and time.

A :class:`Config` is an immutable (frozen) dataclass made of five sections,

* :class:`PlantConfig` -- the two-link flexible manipulator, eq. (7)-(17) and (80);
* :class:`TargetConfig` -- the desired joint angles, (30) and (80);
* :class:`ControllerConfig` -- the boundary control law (31)-(34), the RBF network (35)-(41)
  and its initial values (83)-(85);
* :class:`GridConfig` -- the finite-difference grid spacing;
* :class:`TimeConfig` -- the time integrator, step, duration and recording interval.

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
import difflib
import json
import math
import numbers
import os
import types
import warnings
from dataclasses import dataclass, field
from typing import Any, ClassVar, Dict, Iterable, List, Mapping, Optional, Tuple, Union

from .reference import CONTROLLERS as _TWIN_LAWS

try:  # Python >= 3.11
    import tomllib as _toml_reader
except ModuleNotFoundError:  # pragma: no cover - depends on the interpreter
    try:
        import tomli as _toml_reader  # type: ignore[no-redef]
    except ModuleNotFoundError:
        _toml_reader = None  # type: ignore[assignment]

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

#: Allowed values of ``plant.tip_moment`` (docs/model.md §3).
TIP_MOMENTS: Tuple[str, ...] = ("free", "rotary")
#: Allowed values of ``controller.kind`` (docs/model.md §4): the built-in laws.  The core's registry
#: (``flexarm._core.CONTROLLERS``, cpp/src/controller.cpp) owns the list; every law has a NumPy twin,
#: so the twin's table gives it here without the compiled module, and the tests check the two agree.
CONTROLLER_KINDS: Tuple[str, ...] = tuple(_TWIN_LAWS)
#: The built-in laws that use the boundary law (31)-(34), to which the gain condition (72) applies.
BOUNDARY_LAWS: Tuple[str, ...] = ("rbf", "boundary", "adaptive", "identifier")
#: Allowed values of ``time.integrator`` (docs/model.md §6).
INTEGRATORS: Tuple[str, ...] = ("trapezoidal", "explicit", "adaptive")
#: +inf, the default actuator limit ("no limit"); a module name so that ``eval(repr(cfg))`` works.
inf = math.inf
#: Reference profiles and velocity estimates of sampled-data control.
PROFILES: Tuple[str, ...] = ("step", "quintic")
VELOCITIES: Tuple[str, ...] = ("exact", "backward")
#: Fewest and most cells allowed on either link.
#: Most steps one run may take (duration / dt), as in the core.
MAX_STEPS = 1e11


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


MIN_CELLS = 4
MAX_CELLS = 5000
#: Relative tolerance with which ``time.record_every`` must be an integer multiple of ``time.dt``.
RECORD_TOLERANCE = 1e-9
#: Number of entries of the RBF input p = [e1, e2, ė1, ė2, u1(L1), u2(L2)] of (40).
RBF_INPUTS = 6


# ---------------------------------------------------------------------------------------------
# errors and warnings



#: Deepest nesting of tables and arrays a TOML input of flexarm may have (a configuration needs 3).
MAX_TOML_DEPTH = 32


def parse_toml(text: str) -> Dict[str, Any]:
    """TOML text as a dict, or a :class:`ConfigError`: invalid TOML, or nested more than
    :data:`MAX_TOML_DEPTH` levels deep (which no configuration or sweep specification needs)."""
    if _toml_reader is None:  # pragma: no cover - depends on the interpreter
        raise ModuleNotFoundError("reading TOML needs Python >= 3.11 (tomllib) or the 'tomli' package")
    try:
        data = _toml_reader.loads(text)
    except _toml_reader.TOMLDecodeError as exc:
        raise ConfigError(f"invalid TOML: {exc}") from exc
    except RecursionError:
        raise ConfigError(f"invalid TOML: arrays or tables nested too deeply for the TOML reader (a "
                          f"configuration needs 3 levels; at most {MAX_TOML_DEPTH} are read)") from None
    stack: List[Tuple[Any, int]] = [(data, 1)]
    while stack:  # iteratively: a deep input must not exhaust the recursion limit here either
        value, depth = stack.pop()
        if depth > MAX_TOML_DEPTH:
            raise ConfigError(f"invalid TOML: arrays or tables nested more than {MAX_TOML_DEPTH} levels "
                              "deep (a configuration needs 3)")
        children = value.values() if isinstance(value, dict) else value if isinstance(value, list) else ()
        stack.extend((v, depth + 1) for v in children if isinstance(v, (dict, list)))
    return data


class ConfigError(ValueError):
    """An invalid configuration value, section or key.

    The message names the dotted field (``"controller.beta"``), the allowed range and the value
    given.  ``field`` holds that dotted name (or ``None`` when the error concerns the whole file).
    """

    def __init__(self, message: str, field: Optional[str] = None) -> None:
        super().__init__(message)
        self.field = field


class GainConditionWarning(UserWarning):
    """The gain condition (72), k5 > (rho2 L2 + mt_max) / (2 m2_min), does not hold.

    The condition is sufficient for the paper's stability proof, not necessary, so a violation is
    reported as a warning (see :func:`check_gain_condition`), never as an error.
    """


# ---------------------------------------------------------------------------------------------
# constraints


def _fmt(x: float) -> str:
    """Format a bound for a message, short but exact enough (``0.1``, ``1e-10``, ``2.2931``)."""
    return f"{x:.6g}"


def _show(value: Any) -> str:
    """Show a value as given, for a message (floats by their shortest round-trip repr)."""
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, numbers.Real) and not isinstance(value, (bool, int)):
        try:
            return repr(float(value))
        except (TypeError, ValueError):  # pragma: no cover - exotic numeric types
            pass
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def _message(path: str, value: Any, problem: str, expected: str, doc: str) -> str:
    """Build the standard message ``<path> = <value> <problem>: expected <expected> (<doc>)``."""
    tail = f" ({doc})" if doc else ""
    return f"{path} = {_show(value)} {problem}: expected {expected}{tail}"


def _as_list(value: Any) -> Optional[List[Any]]:
    """A list from a list, a tuple or an array-like with ``tolist``; ``None`` for anything else."""
    if isinstance(value, (list, tuple)):
        return list(value)
    if isinstance(value, (str, bytes, Mapping)):
        return None
    tolist = getattr(value, "tolist", None)
    if callable(tolist) and getattr(value, "ndim", 0) >= 1:
        result = tolist()
        return list(result) if isinstance(result, (list, tuple)) else None
    return None


class Constraint:
    """A rule a field's value must satisfy.

    ``describe(name)`` gives the allowed values in words (``"0 < beta < 1"``);
    ``validate(path, name, value, doc)`` returns the normalised value (floats, tuples) or raises
    :class:`ConfigError`.
    """

    def describe(self, name: str) -> str:
        """The allowed values of field ``name``, in words."""
        raise NotImplementedError

    def validate(self, path: str, name: str, value: Any, doc: str) -> Any:
        """Return ``value`` normalised, or raise :class:`ConfigError` naming ``path``."""
        raise NotImplementedError

    def json_schema(self) -> Dict[str, Any]:
        """The allowed values as a JSON Schema fragment."""
        raise NotImplementedError


@dataclass(frozen=True)
class Real(Constraint):
    """A finite real number, optionally bounded below (``lo``) and/or above (``hi``).

    ``lo_strict``/``hi_strict`` select ``<`` (strict) or ``<=``.  Integers are accepted and
    converted to float; ``bool``, strings, NaN and infinities are rejected.
    """

    lo: Optional[float] = None
    hi: Optional[float] = None
    lo_strict: bool = True
    hi_strict: bool = False
    allow_inf: bool = False  # +inf accepted (e.g. "no limit")

    def describe(self, name: str) -> str:
        """E.g. ``"L1 > 0"``, ``"alpha >= 0"``, ``"0 < dt <= 0.1"``, ``"theta1d finite"``."""
        lo_op = "<" if self.lo_strict else "<="
        hi_op = "<" if self.hi_strict else "<="
        if self.lo is not None and self.hi is not None:
            return f"{_fmt(self.lo)} {lo_op} {name} {hi_op} {_fmt(self.hi)}"
        if self.lo is not None:
            return f"{name} {'>' if self.lo_strict else '>='} {_fmt(self.lo)}"
        if self.hi is not None:
            return f"{name} {hi_op} {_fmt(self.hi)}"
        return f"{name} finite"

    def json_schema(self) -> Dict[str, Any]:
        out: Dict[str, Any] = {"type": "number"}
        if self.lo is not None:
            out["exclusiveMinimum" if self.lo_strict else "minimum"] = self.lo
        if self.hi is not None:
            out["exclusiveMaximum" if self.hi_strict else "maximum"] = self.hi
        if self.allow_inf:
            out["x-allows-infinity"] = True  # TOML inf; JSON has no infinity
        return out

    def contains(self, x: float) -> bool:
        """Whether the finite float ``x`` lies in the allowed range."""
        if self.lo is not None and (x <= self.lo if self.lo_strict else x < self.lo):
            return False
        if self.hi is not None and (x >= self.hi if self.hi_strict else x > self.hi):
            return False
        return True

    def validate(self, path: str, name: str, value: Any, doc: str) -> float:
        """Return ``float(value)`` or raise :class:`ConfigError`."""
        expected = self.describe(name)
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            raise ConfigError(_message(path, value, f"has the wrong type ({type(value).__name__})",
                                       f"a real number, {expected}", doc), path)
        try:
            x = float(value)
        except (TypeError, ValueError, OverflowError):
            raise ConfigError(_message(path, value, "is not a usable real number",
                                       expected, doc), path) from None
        if self.allow_inf and x == math.inf:
            return x
        if not math.isfinite(x):
            raise ConfigError(_message(path, value, "is not finite", expected, doc), path)
        if not self.contains(x):
            raise ConfigError(_message(path, value, "is out of range", expected, doc), path)
        return x


@dataclass(frozen=True)
class Integer(Constraint):
    """An integer (not a bool), optionally bounded below."""

    lo: Optional[int] = None
    hi: Optional[int] = None

    def describe(self, name: str) -> str:
        """E.g. ``"seed >= 0 (integer)"``."""
        if self.lo is not None and self.hi is not None:
            return f"{self.lo} <= {name} <= {self.hi} (integer)"
        return f"{name} >= {self.lo} (integer)" if self.lo is not None else f"{name} an integer"

    def json_schema(self) -> Dict[str, Any]:
        out: Dict[str, Any] = {"type": "integer"}
        if self.lo is not None:
            out["minimum"] = self.lo
        if self.hi is not None:
            out["maximum"] = self.hi
        return out

    def validate(self, path: str, name: str, value: Any, doc: str) -> int:
        """Return ``int(value)`` or raise :class:`ConfigError`."""
        if isinstance(value, bool) or not isinstance(value, numbers.Integral):
            raise ConfigError(_message(path, value, f"has the wrong type ({type(value).__name__})",
                                       self.describe(name), doc), path)
        if (self.lo is not None and int(value) < self.lo) or (self.hi is not None and int(value) > self.hi):
            raise ConfigError(_message(path, value, "is out of range", self.describe(name), doc), path)
        return int(value)


@dataclass(frozen=True)
class Choice(Constraint):
    """One of a fixed set of strings."""

    options: Tuple[str, ...]

    def describe(self, name: str) -> str:
        """E.g. ``"one of 'free', 'rotary'"``."""
        return "one of " + ", ".join(repr(o) for o in self.options)

    def json_schema(self) -> Dict[str, Any]:
        return {"type": "string", "enum": list(self.options)}

    def validate(self, path: str, name: str, value: Any, doc: str) -> str:
        """Return ``value`` (a ``str``) or raise :class:`ConfigError` with the closest option."""
        expected = self.describe(name)
        if not isinstance(value, str):
            raise ConfigError(_message(path, value, f"has the wrong type ({type(value).__name__})",
                                       expected, doc), path)
        if value not in self.options:
            close = difflib.get_close_matches(value.lower(), self.options, n=1, cutoff=0.5)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise ConfigError(_message(path, value, "is not a valid choice", expected, doc) + hint,
                              path)
        return str(value)


@dataclass(frozen=True)
class RealVector(Constraint):
    """A non-empty sequence of real numbers, each satisfying ``element``; stored as a tuple."""

    element: Real = Real()

    def describe(self, name: str) -> str:
        """E.g. ``"a list of K >= 1 numbers with sigma[j] > 0"``."""
        return f"a list of K >= 1 numbers with {self.element.describe(name + '[j]')}"

    def json_schema(self) -> Dict[str, Any]:
        return {"type": "array", "minItems": 1, "items": self.element.json_schema()}

    def validate(self, path: str, name: str, value: Any, doc: str) -> Tuple[float, ...]:
        """Return a tuple of floats or raise :class:`ConfigError` naming the bad entry."""
        items = _as_list(value)
        if items is None:
            raise ConfigError(_message(path, value, f"has the wrong type ({type(value).__name__})",
                                       self.describe(name), doc), path)
        if not items:
            raise ConfigError(_message(path, value, "is empty", self.describe(name), doc), path)
        return tuple(self.element.validate(f"{path}[{j}]", f"{name}[j]", v, doc)
                     for j, v in enumerate(items))


@dataclass(frozen=True)
class Schedule(Constraint):
    """A list (possibly empty) of ``[t, value]`` pairs: finite times t > 0, strictly increasing, and
    values satisfying ``value``; stored as a tuple of pairs."""

    value: Real = Real(lo=0.0)
    t_from_zero: bool = False  # t >= 0 allowed (a time series), else t > 0 (changes after the start)
    position: bool = False     # pairs [x/L, factor] along a link, x/L in [0, 1]

    def describe(self, name: str) -> str:
        if self.position:
            return ("a list of [x/L, factor] pairs with 0 <= x/L <= 1 strictly increasing and "
                    f"{self.value.describe('factor')} (empty: uniform)")
        return (f"a list of [t, value] pairs with {'0 <=' if self.t_from_zero else '0 <'} t strictly increasing and "
                f"{self.value.describe('value')} (empty: {'none' if self.t_from_zero else 'no change'})")

    def json_schema(self) -> Dict[str, Any]:
        pair = {"type": "array", "minItems": 2, "maxItems": 2,
                "prefixItems": [{"type": "number", "minimum" if self.t_from_zero else "exclusiveMinimum": 0},
                                self.value.json_schema()]}
        return {"type": "array", "items": pair}

    def validate(self, path: str, name: str, value: Any, doc: str) -> Tuple[Tuple[float, float], ...]:
        rows = _as_list(value)
        if rows is None:
            raise ConfigError(_message(path, value, f"has the wrong type ({type(value).__name__})",
                                       self.describe(name), doc), path)
        out: List[Tuple[float, float]] = []
        for k, row in enumerate(rows):
            pair = _as_list(row)
            if pair is None or len(pair) != 2:
                raise ConfigError(_message(f"{path}[{k}]", row, "is not a [t, value] pair",
                                           self.describe(name), doc), path)
            if self.position:
                t = Real(lo=0.0, hi=1.0, lo_strict=False).validate(f"{path}[{k}][0]", "x/L", pair[0], doc)
            else:
                t = Real(lo=0.0, lo_strict=not self.t_from_zero).validate(f"{path}[{k}][0]", "t", pair[0], doc)
            v = self.value.validate(f"{path}[{k}][1]", "factor" if self.position else "value", pair[1], doc)
            if out and not t > out[-1][0]:
                after = f"x/L = {_fmt(out[-1][0])}" if self.position else f"t = {_fmt(out[-1][0])} s"
                what = "positions" if self.position else "times"
                raise ConfigError(_message(f"{path}[{k}][0]", pair[0], "is out of order",
                                           f"{what} strictly increasing, after {after}", doc), path)
            out.append((t, v))
        return tuple(out)


@dataclass(frozen=True)
class RealMatrix(Constraint):
    """A non-empty sequence of rows, each a sequence of exactly ``columns`` finite reals."""

    columns: int
    element: Real = Real()

    def describe(self, name: str) -> str:
        """E.g. ``"a list of K >= 1 rows of exactly 6 finite numbers"``."""
        return f"a list of K >= 1 rows of exactly {self.columns} finite numbers"

    def json_schema(self) -> Dict[str, Any]:
        row = {"type": "array", "minItems": self.columns, "maxItems": self.columns,
               "items": self.element.json_schema()}
        return {"type": "array", "minItems": 1, "items": row}

    def validate(self, path: str, name: str, value: Any,
                 doc: str) -> Tuple[Tuple[float, ...], ...]:
        """Return a tuple of tuples of floats or raise :class:`ConfigError` naming the bad entry."""
        rows = _as_list(value)
        if rows is None:
            raise ConfigError(_message(path, value, f"has the wrong type ({type(value).__name__})",
                                       self.describe(name), doc), path)
        if not rows:
            raise ConfigError(_message(path, value, "is empty", self.describe(name), doc), path)
        result = []
        for j, row in enumerate(rows):
            row_path = f"{path}[{j}]"
            entries = _as_list(row)
            if entries is None:
                raise ConfigError(_message(row_path, row,
                                           f"has the wrong type ({type(row).__name__})",
                                           f"a list of exactly {self.columns} finite numbers",
                                           doc), row_path)
            if len(entries) != self.columns:
                raise ConfigError(_message(row_path, row, f"has {len(entries)} entries",
                                           f"exactly {self.columns} entries", doc), row_path)
            result.append(tuple(self.element.validate(f"{row_path}[{k}]", f"{name}[j][k]", v, doc)
                                for k, v in enumerate(entries)))
        return tuple(result)


_POSITIVE = Real(lo=0.0)
_NONNEGATIVE = Real(lo=0.0, lo_strict=False)
_FINITE = Real()


def _param(default: Any, unit: str, symbol: str, doc: str, constraint: Constraint) -> Any:
    """A dataclass field with its unit, the paper's symbol, a one-line doc and a constraint."""
    metadata = types.MappingProxyType(
        {"unit": unit, "symbol": symbol, "doc": doc, "constraint": constraint})
    return field(default=default, metadata=metadata)


# ---------------------------------------------------------------------------------------------
# sections


def _suggest(wanted: str, candidates: Iterable[str]) -> Optional[str]:
    """The closest of ``candidates`` to ``wanted`` (difflib), or ``None``."""
    close = difflib.get_close_matches(wanted, list(candidates), n=1, cutoff=0.6)
    return close[0] if close else None


class _Section:
    """Behaviour shared by the five section dataclasses (validation, dict conversion, replace).

    Subclasses set the class attribute ``_section`` to their name in :class:`Config`.
    """

    _section = ""

    def __post_init__(self) -> None:
        """Validate and normalise every field against its constraint, then the cross-field rules."""
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            constraint: Constraint = f.metadata["constraint"]
            value = constraint.validate(f"{self._section}.{f.name}", f.name,
                                        getattr(self, f.name), f.metadata["doc"])
            object.__setattr__(self, f.name, value)
        self._check()

    def _check(self) -> None:
        """Cross-field checks of the section (none by default)."""

    @classmethod
    def field_names(cls) -> Tuple[str, ...]:
        """The section's field names, in declaration order."""
        return tuple(f.name for f in dataclasses.fields(cls))  # type: ignore[arg-type]

    @classmethod
    def _unknown_key(cls, key: str) -> ConfigError:
        """A :class:`ConfigError` for an unknown key of this section, with the closest valid key."""
        path = f"{cls._section}.{key}"
        for name, section_cls in SECTIONS.items():
            if name != cls._section and key in section_cls.field_names():  # type: ignore[attr-defined]
                return ConfigError(f"unknown key {path!r}; did you mean '{name}.{key}'?", path)
        close = _suggest(key, cls.field_names())
        if close is not None:
            return ConfigError(f"unknown key {path!r}; did you mean '{cls._section}.{close}'?",
                               path)
        return ConfigError(f"unknown key {path!r}; valid keys of [{cls._section}] are "
                           + ", ".join(cls.field_names()), path)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Any:
        """Build the section from a mapping of field values; missing fields take their defaults."""
        if not isinstance(d, Mapping):
            raise ConfigError(f"{cls._section} = {_show(d)} has the wrong type "
                              f"({type(d).__name__}): expected a table (mapping) of fields "
                              f"{', '.join(cls.field_names())}", cls._section)
        names = cls.field_names()
        for key in d:
            if key not in names:
                raise cls._unknown_key(str(key))
        return cls(**dict(d))

    def to_dict(self) -> Dict[str, Any]:
        """The fields as a plain dict; tuples become (nested) lists."""
        return {f.name: _plain(getattr(self, f.name))
                for f in dataclasses.fields(self)}  # type: ignore[arg-type]

    def replace(self, **changes: Any) -> Any:
        """A new validated section with some fields changed (like :func:`dataclasses.replace`)."""
        names = self.field_names()
        for key in changes:
            if key not in names:
                raise self._unknown_key(key)
        return dataclasses.replace(self, **changes)  # type: ignore[type-var]


def _plain(value: Any) -> Any:
    """Tuples (nested) to lists, for dictionaries and TOML."""
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    return value


@dataclass(frozen=True)
class PlantConfig(_Section):
    """The two-link flexible manipulator, eq. (7)-(17); defaults are the nominal case (80).

    ``m2`` and ``mt`` are the TRUE masses the plant uses; the controller only knows the bounds
    and estimates of :class:`ControllerConfig`.  ``m1`` is listed by the paper but does not enter
    the model.
    """

    _section = "plant"

    L1: float = _param(0.6, "m", "L₁", "length of link 1, (80)", _POSITIVE)
    L2: float = _param(0.8, "m", "L₂", "length of link 2, (80)", _POSITIVE)
    EI1: float = _param(3.5, "N m²", "EI₁", "flexural rigidity of link 1, (7), (80)", _POSITIVE)
    EI2: float = _param(4.0, "N m²", "EI₂", "flexural rigidity of link 2, (8), (80)", _POSITIVE)
    rho1: float = _param(0.2, "kg/m", "ρ₁", "linear density of link 1, (7), (80)", _POSITIVE)
    rho2: float = _param(0.2, "kg/m", "ρ₂", "linear density of link 2, (8), (80)", _POSITIVE)
    Jm1: float = _param(0.2, "kg m²", "Jₘ₁", "inertia of motor (hub) 1, (9), (80)", _POSITIVE)
    Jm2: float = _param(0.2, "kg m²", "Jₘ₂", "inertia of motor (hub) 2, (10), (80)", _POSITIVE)
    Jt1: float = _param(0.6, "kg m²", "Jₜ₁", "rotary inertia at the tip of link 1, (10), (80)",
                        _POSITIVE)
    Jt2: float = _param(2.0, "kg m²", "Jₜ₂",
                        "rotary inertia at the tip of link 2 incl. the payload, (16), (80)",
                        _POSITIVE)
    m1: float = _param(0.55, "kg", "m₁", "mass of motor 1 (does not enter the model), (80)",
                       _POSITIVE)
    m2: float = _param(0.65, "kg", "m₂",
                       "true mass of joint 2, uncertain to the controller, a(t) of (17), (80)",
                       _POSITIVE)
    mt: float = _param(2.0, "kg", "mₜ",
                       "true payload mass, uncertain to the controller, (15), (17), (80)",
                       _POSITIVE)
    tip_moment: str = _param("free", "–", "–",
                             "tip moment condition: 'free' u''(L) = 0, or 'rotary' tip inertias "
                             "Jt1, Jt2 as in (16)", Choice(TIP_MOMENTS))
    kv1: float = _param(0.0, "s", "c_kv1", "Kelvin-Voigt (strain-rate) damping of link 1: moment "
                        "EI1 (u1'' + kv1 u̇1''); 0: the paper's undamped beam (docs/model.md §3)", _NONNEGATIVE)
    kv2: float = _param(0.0, "s", "c_kv2", "Kelvin-Voigt (strain-rate) damping of link 2: moment "
                        "EI2 (u2'' + kv2 u̇2'')", _NONNEGATIVE)
    cv1: float = _param(0.0, "N s/m²", "c_v1", "viscous (air) damping of link 1: force cv1 ż1 per unit "
                        "length on its absolute transverse velocity; 0: none", _NONNEGATIVE)
    cv2: float = _param(0.0, "N s/m²", "c_v2", "viscous (air) damping of link 2: force cv2 ż2 per unit "
                        "length on its absolute transverse velocity", _NONNEGATIVE)
    mt_schedule: Tuple[Tuple[float, float], ...] = _param(
        (), "s, kg", "mₜ(t)", "payload changes, [[t, mt], ...]: from time t (a multiple of time.dt) the "
        "payload is mt; plant.mt is the payload at t = 0; the tip velocity stays continuous "
        "(docs/model.md §3)", Schedule(Real(lo=0.0)))


@dataclass(frozen=True)
class TargetConfig(_Section):
    """Desired joint angles of the regulation problem (30); defaults from (80)."""

    _section = "target"

    theta1d: float = _param(0.5, "rad", "θ₁d", "desired absolute angle of joint 1, (30), (80)",
                            _FINITE)
    theta2d: float = _param(1.0, "rad", "θ₂d",
                            "desired angle of joint 2 relative to link 1, (30), (80)", _FINITE)
    profile: str = _param("step", "–", "–",
                          "reference: 'step' (the paper's set-point, (30)) or 'quintic' (from the "
                          "initial angles to the targets over ramp_time, no t = 0 torque step)",
                          Choice(PROFILES))
    ramp_time: float = _param(1.0, "s", "T_r", "duration of the quintic reference", _POSITIVE)


_NOMINAL_CENTERS: Tuple[Tuple[float, ...], ...] = (
    (1.0, 1.0, 0.0, 0.0, 1.0, 1.0),
    (2.0, 1.0, 0.0, 0.0, 1.0, 2.0),
    (1.0, 1.0, 0.0, 0.0, 3.0, 2.0),
    (3.0, 1.0, 1.0, 2.0, 0.0, 1.0),
    (2.0, 1.0, 2.0, 2.0, 1.0, 0.0),
    (1.0, 1.0, 0.0, 0.0, 2.0, 1.0),
)


@dataclass(frozen=True)
class ControllerConfig(_Section):
    """The control law and its parameters: gains (31)-(34), RBF network (35)-(41), (81)-(85).

    ``kind`` selects the law: ``"rbf"`` (the paper: boundary law with the RBF estimate â = Wᵀ Φ
    adapted by (41)), ``"boundary"`` (the same law with the fixed estimate from ``m2_hat``,
    ``mt_hat``), ``"adaptive"`` (the same law with m̂2, m̂t adapted without the oracle, from
    ``m2_hat``, ``mt_hat``, with gain ``gamma`` and bounds ``m2_max``, ``mt_max``),
    ``"identifier"`` (the same law with m̂2, m̂t from least squares on the tip-1 balance, no
    oracle: ``id_lambda``, ``id_p0``, ``id_forget``), ``"pd"``
    (joint PD torques only) or ``"none"``.  ``sigma``, ``centers`` and
    ``W0`` describe the same K >= 1 neurons; ``centers[j]`` is c_j, with one entry per component
    of p = [e1, e2, ė1, ė2, u1(L1), u2(L2)] of (40).
    """

    _section = "controller"

    kind: str = _param("rbf", "–", "–",
                       "control law: 'rbf' (31)-(34) with (37), (41); 'boundary' fixed estimate; "
                       "'adaptive' adapted masses, no oracle; 'identifier' least-squares "
                       "masses, no oracle; 'pd' joint PD; 'none' "
                       "(docs/controllers.md)", Choice(CONTROLLER_KINDS))
    k1: float = _param(600.0, "N m/rad", "k₁", "joint-1 position gain, (31)", _POSITIVE)
    k2: float = _param(350.0, "N m s/rad", "k₂", "joint-1 rate gain, (31)", _POSITIVE)
    k3: float = _param(600.0, "N m/rad", "k₃", "joint-2 position gain, (32)", _POSITIVE)
    k4: float = _param(520.0, "N m s/rad", "k₄", "joint-2 rate gain, (32)", _POSITIVE)
    k5: float = _param(10.0, "1/s", "k₅",
                       "tip-1 force gain on â ż1E, (33); gain condition (72)", _POSITIVE)
    k6: float = _param(8.0, "N s/m", "k₆", "tip-2 force gain on ż2E, (34)", _POSITIVE)
    alpha: float = _param(7.3, "1/s", "α",
                          "weight of the estimate error ã in the adaptation law (41); "
                          "0 drops the true-a term", _NONNEGATIVE)
    beta: float = _param(0.21, "kg s²/m²", "β", "learning rate of (41)",
                         Real(lo=0.0, hi=1.0, hi_strict=True))
    sigma: Tuple[float, ...] = _param((2000.0,) * 6, "as p (rad, rad/s, m)", "σⱼ",
                                      "Gaussian width of neuron j, Φ_j of (37), (84)",
                                      RealVector(_POSITIVE))
    centers: Tuple[Tuple[float, ...], ...] = _param(
        _NOMINAL_CENTERS, "as p (rad, rad, rad/s, rad/s, m, m)", "cⱼ",
        "centre c_j of neuron j in p = [e1, e2, ė1, ė2, u1(L1), u2(L2)] of (40), (85)",
        RealMatrix(RBF_INPUTS))
    W0: Tuple[float, ...] = _param((0.05,) * 6, "kg", "Ŵ(0)",
                                   "initial RBF weights, (83)", RealVector(_FINITE))
    m2_hat: float = _param(0.58, "kg", "m̂₂",
                           "fixed estimate of m2 in â for kind 'boundary', (33)", _POSITIVE)
    mt_hat: float = _param(2.5, "kg", "m̂ₜ",
                           "fixed estimate of mt in â for kind 'boundary', (33)", _POSITIVE)
    m2_min: float = _param(0.58, "kg", "m̲₂",
                           "lower bound of the joint-2 mass in the gain condition (72), (82)",
                           _POSITIVE)
    mt_max: float = _param(2.5, "kg", "m̄ₜ",
                           "upper bound of the payload mass in the gain condition (72), (82); "
                           "the upper bound of the adapted m̂t for kind 'adaptive'",
                           _POSITIVE)
    gamma: float = _param(0.21, "kg s²/m²", "γ",
                          "adaptation gain of kind 'adaptive': d m̂/dt = γ k5 ż1E² ∂â/∂m̂ "
                          "(docs/model.md §4)", _NONNEGATIVE)
    m2_max: float = _param(1.0, "kg", "m̄₂",
                           "upper bound of the adapted m̂2 for kind 'adaptive'", _POSITIVE)
    adapt: str = _param("both", "–", "–",
                        "what kind 'adaptive' adapts: 'both' (m̂2, m̂t, from m2_hat, mt_hat) or "
                        "'payload' (m̂t only)", Choice(("both", "payload")))
    id_lambda: float = _param(0.2, "1/s", "λ",
                              "filter bandwidth of kind 'identifier'; no estimate moves faster "
                              "(docs/model.md §4)", _POSITIVE)
    id_p0: float = _param(1e5, "s/m²", "p₀",
                          "initial covariance of kind 'identifier': the inverse of its "
                          "regularisation (larger: faster, noisier); at most 1e12, where its "
                          "rates stay far from overflow", Real(lo=0.0, hi=1e12))
    id_forget: float = _param(0.0, "1/s", "κ",
                              "covariance resetting rate of kind 'identifier' (0: plain least "
                              "squares; > 0 tracks a changing payload)", _NONNEGATIVE)
    id_rate: float = _param(200.0, "1/s", "ν",
                            "normalisation of kind 'identifier': n² = 1 + ψᵀPψ/ν, so that no "
                            "estimate moves faster than ν", _POSITIVE)

    def _check(self) -> None:
        """``sigma``, ``centers`` and ``W0`` must describe the same number of neurons; the
        identifier's range [m2_min, m2_max] must not be empty."""
        if self.kind == "identifier" and not self.m2_max > self.m2_min:
            raise ConfigError(
                f"controller.m2_max = {self.m2_max!r} is out of range: expected greater than "
                f"controller.m2_min = {self.m2_min!r} (the identifier's range of m̂2)",
                "controller.m2_max")
        ns, nc, nw = len(self.sigma), len(self.centers), len(self.W0)
        if ns == nc == nw:
            return
        odd = "W0" if ns == nc else "centers" if ns == nw else "sigma"
        counts = {"sigma": ns, "centers": nc, "W0": nw}
        others = ", ".join(f"controller.{k} has {n}" for k, n in counts.items() if k != odd)
        raise ConfigError(
            f"controller.{odd} has {counts[odd]} entries but {others}: expected the same number "
            f"K >= 1 of neurons in sigma, centers and W0 (one width (84), centre (85) and initial "
            f"weight (83) per neuron)", f"controller.{odd}")

    @property
    def K(self) -> int:
        """Number of neurons of the RBF network."""
        return len(self.W0)


@dataclass(frozen=True)
class GridConfig(_Section):
    """Finite-difference grid: link i gets N_i = floor(L_i/dx + 0.5) cells of width h_i = L_i/N_i.

    ``N1``, ``N2``, ``h1``, ``h2`` need the link lengths, so they are available on ``cfg.grid``
    (and as ``cfg.N1`` ...) once the grid belongs to a :class:`Config`; a standalone grid answers
    :meth:`cells` and :meth:`spacing` for a given length.
    """

    _section = "grid"

    dx: float = _param(0.06, "m", "Δx",
                       "target grid spacing; N_i = floor(L_i/dx + 0.5) cells per link",
                       _POSITIVE)

    def cells(self, length: float) -> int:
        """Number of cells on a link of the given length: floor(length/dx + 0.5)."""
        n = length / self.dx + 0.5
        return int(math.floor(n)) if n < 1e9 else 10 ** 9   # (validation refuses anything above MAX_CELLS)

    def spacing(self, length: float) -> float:
        """Cell width on a link of the given length: length / cells(length)."""
        return length / self.cells(length)

    def _lengths(self) -> Tuple[float, float]:
        """(L1, L2) of the owning Config; AttributeError for a standalone grid."""
        try:
            return self.__dict__["_link_lengths"]
        except KeyError:
            raise AttributeError(
                "the derived grid (N1, N2, h1, h2) needs the link lengths: read it from a Config "
                "(cfg.grid.N1 or cfg.N1), or use GridConfig.cells(L) / GridConfig.spacing(L)"
            ) from None

    @property
    def N1(self) -> int:
        """Cells on link 1 (needs the owning Config's L1)."""
        return self.cells(self._lengths()[0])

    @property
    def N2(self) -> int:
        """Cells on link 2 (needs the owning Config's L2)."""
        return self.cells(self._lengths()[1])

    @property
    def h1(self) -> float:
        """Cell width on link 1, L1/N1 (m)."""
        return self.spacing(self._lengths()[0])

    @property
    def h2(self) -> float:
        """Cell width on link 2, L2/N2 (m)."""
        return self.spacing(self._lengths()[1])


@dataclass(frozen=True)
class TimeConfig(_Section):
    """Time integration: scheme, step, duration, recording interval, Newton tolerance (docs/model.md §6).

    ``record_every`` must be a positive integer multiple of ``dt`` (relative tolerance
    :data:`RECORD_TOLERANCE`) and at most ``duration``; ``duration`` must be at least ``dt``.
    """

    _section = "time"

    integrator: str = _param("trapezoidal", "–", "–",
                             "time integrator: 'trapezoidal' (implicit, A-stable), 'explicit' "
                             "(symplectic Euler, step limited by stability) or 'adaptive' (TR-BDF2, "
                             "L-stable, error-controlled steps)", Choice(INTEGRATORS))
    dt: float = _param(5e-4, "s", "Δt", "time step (adaptive: the first step, and the grid on which "
                       "records, control periods and payload changes lie)", Real(lo=0.0, hi=0.1))
    duration: float = _param(15.0, "s", "T", "simulated time, at least dt", _POSITIVE)
    record_every: float = _param(5e-3, "s", "Δtᵣ",
                                 "recording interval, a positive integer multiple of dt",
                                 _POSITIVE)
    newton_tol: float = _param(1e-10, "–", "tol",
                               "Newton tolerance, max|Δy| <= tol (1 + max|y|) (trapezoidal)",
                               Real(lo=0.0, hi=1e-3))
    memory_limit: float = _param(4e9, "bytes", "–",
                                 "most memory the records of one run may take (checked before the run)",
                                 _POSITIVE)
    rtol: float = _param(1e-5, "–", "rtol", "relative error per step (adaptive)", Real(lo=1e-12, hi=0.1,
                                                                                       lo_strict=False))
    atol: float = _param(1e-6, "state units", "atol", "absolute error per step (adaptive)",
                         Real(lo=0.0, hi=1.0))
    max_step: float = _param(math.inf, "s", "Δt_max", "largest step (adaptive; inf: none)",
                             Real(lo=0.0, allow_inf=True))

    def _check(self) -> None:
        """``duration >= dt`` and at most MAX_STEPS steps; ``record_every`` a multiple of ``dt`` and at
        most ``duration``."""
        if self.duration < self.dt:
            raise ConfigError(_message("time.duration", self.duration, "is out of range",
                                       f"duration >= dt = {_fmt(self.dt)} s", "simulated time"),
                              "time.duration")
        steps = self.duration / self.dt
        if not steps <= MAX_STEPS:
            raise ConfigError(_message("time.duration", self.duration, f"is out of range ({_fmt(steps)} steps)",
                                       f"at most {_fmt(MAX_STEPS)} steps of time.dt = {_fmt(self.dt)} s, i.e. "
                                       f"duration <= {_fmt(MAX_STEPS * self.dt)} s", "simulated time"),
                              "time.duration")
        if self.integrator == "adaptive" and not self.duration / self.max_step <= MAX_STEPS:
            raise ConfigError(_message("time.max_step", self.max_step, "is out of range",
                                       f"max_step >= duration / {_fmt(MAX_STEPS)} = {_fmt(self.duration / MAX_STEPS)} s "
                                       f"(at most {_fmt(MAX_STEPS)} steps per run)", "largest step"), "time.max_step")
        if not math.isfinite(self.record_every / self.dt):
            raise ConfigError(_message("time.record_every", self.record_every, "is out of range",
                                       f"record_every <= duration = {_fmt(self.duration)} s",
                                       "recording interval"), "time.record_every")
        n = round(self.record_every / self.dt)
        if n < 1 or abs(self.record_every - n * self.dt) > RECORD_TOLERANCE * self.record_every:
            raise ConfigError(_message(
                "time.record_every", self.record_every,
                f"is not a multiple of time.dt = {_fmt(self.dt)} s",
                f"record_every = n dt for an integer n >= 1 (relative tolerance "
                f"{_fmt(RECORD_TOLERANCE)}), e.g. {_fmt(max(n, 1) * self.dt)} s",
                "recording interval"), "time.record_every")
        if self.record_every > self.duration:
            raise ConfigError(_message("time.record_every", self.record_every, "is out of range",
                                       f"record_every <= duration = {_fmt(self.duration)} s",
                                       "recording interval"), "time.record_every")

    @property
    def record_stride(self) -> int:
        """Steps between records, round(record_every / dt)."""
        return int(round(self.record_every / self.dt))


@dataclass(frozen=True)
class ControlConfig(_Section):
    """Sampled-data control: control period with a zero-order hold, measurement noise, velocity
    estimates ("measured or calculated by the backward difference", Section 3.1) and actuator
    saturation.  The defaults (period 0, no noise, exact rates, no limits) are the paper's
    continuous-time law.  Noise, backward differences and actuator limits act on the sampled
    measurements and inputs, so they need a control period.
    """

    _section = "control"

    period: float = _param(0.0, "s", "T_c", "control period (zero-order hold); 0 = continuous-time "
                           "control; otherwise a positive integer multiple of time.dt", _NONNEGATIVE)
    velocity: str = _param("exact", "–", "–", "rates the controller reads: 'exact', or 'backward' "
                           "differences of the sampled angles and tip deflections", Choice(VELOCITIES))
    noise_angle: float = _param(0.0, "rad", "σ_θ", "std of the noise on θ1, θ2", _NONNEGATIVE)
    noise_rate: float = _param(0.0, "rad/s", "σ_θ̇", "std of the noise on θ̇1, θ̇2", _NONNEGATIVE)
    noise_deflection: float = _param(0.0, "m", "σ_u", "std of the noise on u1(L1), u2(L2)", _NONNEGATIVE)
    noise_velocity: float = _param(0.0, "m/s", "σ_ż", "std of the noise on ż1E, ż2E", _NONNEGATIVE)
    noise_curvature: float = _param(0.0, "1/m", "σ_u''", "std of the noise on u''(0), u''(L)",
                                    _NONNEGATIVE)
    noise_shear: float = _param(0.0, "1/m²", "σ_u'''", "std of the noise on u'''(L), u2'''(0)",
                                _NONNEGATIVE)
    seed: int = _param(0, "–", "–", "seed of the measurement noise", Integer(lo=0, hi=2 ** 63 - 1))
    tau_max: float = _param(math.inf, "N m", "τ_max", "joint torque limit |τ_i| <= tau_max (inf: none)",
                            Real(lo=0.0, allow_inf=True))
    f_max: float = _param(math.inf, "N", "f_max", "tip force limit |f_i| <= f_max (inf: none)",
                          Real(lo=0.0, allow_inf=True))

    def _check(self) -> None:
        """Noise and backward differences are sampled: they need period > 0."""
        if self.period == 0:
            for name in ("noise_angle", "noise_rate", "noise_deflection", "noise_velocity",
                         "noise_curvature", "noise_shear"):
                if getattr(self, name) > 0:
                    raise ConfigError(_message(f"control.{name}", getattr(self, name), "is out of range",
                                               "0 unless control.period > 0 (noise is sampled)",
                                               "measurement noise"), f"control.{name}")
            for name in ("tau_max", "f_max"):
                if getattr(self, name) != math.inf:
                    raise ConfigError(_message(f"control.{name}", getattr(self, name), "is out of range",
                                               "inf unless control.period > 0 (saturation acts on the "
                                               "sampled inputs)", "actuator limit"), f"control.{name}")
            if self.velocity == "backward":
                raise ConfigError("control.velocity = 'backward' needs a control period: "
                                  "set control.period > 0", "control.velocity")

    @property
    def sampled(self) -> bool:
        """Whether the controller runs at a control period (zero-order hold)."""
        return self.period > 0


#: The sections of a :class:`Config`, by attribute name, in order.
DISTURBANCE_KINDS: Tuple[str, ...] = ("none", "constant", "step", "sine", "noise", "series")
#: Components of a "noise" disturbance (the core's kNoiseComponents).
NOISE_COMPONENTS = 32
#: The channels a disturbance acts on: the joint torques, the tip forces, a load along each link.
DISTURBANCE_CHANNELS: Tuple[str, ...] = ("tau1", "tau2", "f1", "f2", "q1", "q2")


@dataclass(frozen=True)
class DisturbanceConfig(_Section):
    """Disturbances the plant receives and no law sees (not a measurement; docs/model.md §3): on each
    joint torque (tau1, tau2), each tip force (f1, f2) and along each link (q1, q2, uniform, per unit
    length).  Each channel ``c`` has ``c_kind``: "none" (default), "constant" (amplitude for all t),
    "step" (amplitude from c_time on), "sine" (amplitude sin(2π c_frequency (t - c_time) + c_phase)
    from c_time on), "noise" (band-limited noise of standard deviation c_amplitude and bandwidth
    c_frequency from c_time on: a random-phase multisine of 32 components at c_frequency k/32, phases
    drawn from c_seed) or "series" (c_amplitude times the linear interpolation of the [t, value] pairs
    c_series, zero outside their span; 1 takes the series as given).

    The loads along the links may be shaped: ``q1_shape`` and ``q2_shape`` are [x/L, factor] pairs
    (linear in between, the end factors held beyond; empty: uniform), the load at x being the channel's
    value times the shape at x/L.

    In TOML a channel may also be written as a sub-table, ``[disturbance.f2]`` with ``kind = "sine"``,
    ``amplitude = 0.5``, ...: the same fields without the channel's prefix.
    """

    _section = "disturbance"

    #: The fields of one channel, as written in a ``[disturbance.<channel>]`` sub-table.
    CHANNEL_FIELDS: ClassVar[Tuple[str, ...]] = ("kind", "amplitude", "frequency", "phase", "time", "seed", "series",
                                                 "shape")

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Any:
        """As :meth:`_Section.from_dict`; a channel may also be a sub-table of its fields without the
        prefix (``{"f2": {"kind": "sine", ...}}`` for ``f2_kind = "sine"``, ...)."""
        return super().from_dict(cls.flatten(d))

    @classmethod
    def flatten(cls, d: Any) -> Any:
        """The mapping with each channel sub-table (``{"f2": {"kind": ...}}``) as flat fields
        (``{"f2_kind": ...}``); anything else as it is. A table under a name that is not a channel is
        refused with the closest channel."""
        if not isinstance(d, Mapping):
            return d
        for key, value in d.items():
            if isinstance(value, Mapping) and key not in DISTURBANCE_CHANNELS:
                close = _suggest(str(key), DISTURBANCE_CHANNELS)
                hint = f"did you mean [disturbance.{close}]?" if close else \
                    "the channels are " + ", ".join(DISTURBANCE_CHANNELS)
                raise ConfigError(f"unknown channel 'disturbance.{key}'; {hint}", f"disturbance.{key}")
        if not any(isinstance(d.get(ch), Mapping) for ch in DISTURBANCE_CHANNELS):
            return d
        flat: Dict[str, Any] = {k: v for k, v in d.items() if not (k in DISTURBANCE_CHANNELS and isinstance(v, Mapping))}
        for ch in DISTURBANCE_CHANNELS:
            table = d.get(ch)
            if not isinstance(table, Mapping):
                continue
            for key, value in table.items():
                if key not in cls.CHANNEL_FIELDS:
                    close = _suggest(str(key), cls.CHANNEL_FIELDS)
                    hint = f"did you mean '{close}'?" if close else "valid keys are " + ", ".join(cls.CHANNEL_FIELDS)
                    raise ConfigError(f"unknown key 'disturbance.{ch}.{key}'; {hint}", f"disturbance.{ch}.{key}")
                name = f"{ch}_{key}"
                if name in flat:
                    raise ConfigError(f"disturbance.{name} is given twice: as {name} and in [disturbance.{ch}] "
                                      f"as {key}; keep one", f"disturbance.{name}")
                flat[name] = value
        return flat

    def active(self) -> Tuple[str, ...]:
        """The channels that act: a kind other than "none" and a nonzero amplitude."""
        return tuple(ch for ch in DISTURBANCE_CHANNELS
                     if getattr(self, f"{ch}_kind") != "none" and getattr(self, f"{ch}_amplitude") != 0.0)

    tau1_kind: str = _param("none", "–", "–", "time course of the disturbance on the joint torque 1: 'none', "
                        "'constant', 'step', 'sine', 'noise' or 'series'", Choice(DISTURBANCE_KINDS))
    tau1_amplitude: float = _param(0.0, "N m", "d_τ₁", "amplitude of the disturbance on the joint torque 1", _FINITE)
    tau1_frequency: float = _param(0.0, "Hz", "–", "frequency of a 'sine' (bandwidth of a 'noise') disturbance on the joint torque 1", _NONNEGATIVE)
    tau1_phase: float = _param(0.0, "rad", "–", "phase of a 'sine' disturbance on the joint torque 1", _FINITE)
    tau1_time: float = _param(0.0, "s", "–", "time from which a 'step', 'sine' or 'noise' disturbance on the joint torque 1 acts",
                        _NONNEGATIVE)
    tau1_seed: int = _param(0, "–", "–", "seed of the phases of a 'noise' disturbance on the joint torque 1",
                        Integer(lo=0, hi=2 ** 63 - 1))
    tau1_series: Tuple[Tuple[float, float], ...] = _param(
        (), "s, N m", "–", "[t, value] pairs of a 'series' disturbance on the joint torque 1 (linear in between, zero outside)",
        Schedule(Real(), t_from_zero=True))

    tau2_kind: str = _param("none", "–", "–", "time course of the disturbance on the joint torque 2: 'none', "
                        "'constant', 'step', 'sine', 'noise' or 'series'", Choice(DISTURBANCE_KINDS))
    tau2_amplitude: float = _param(0.0, "N m", "d_τ₂", "amplitude of the disturbance on the joint torque 2", _FINITE)
    tau2_frequency: float = _param(0.0, "Hz", "–", "frequency of a 'sine' (bandwidth of a 'noise') disturbance on the joint torque 2", _NONNEGATIVE)
    tau2_phase: float = _param(0.0, "rad", "–", "phase of a 'sine' disturbance on the joint torque 2", _FINITE)
    tau2_time: float = _param(0.0, "s", "–", "time from which a 'step', 'sine' or 'noise' disturbance on the joint torque 2 acts",
                        _NONNEGATIVE)
    tau2_seed: int = _param(0, "–", "–", "seed of the phases of a 'noise' disturbance on the joint torque 2",
                        Integer(lo=0, hi=2 ** 63 - 1))
    tau2_series: Tuple[Tuple[float, float], ...] = _param(
        (), "s, N m", "–", "[t, value] pairs of a 'series' disturbance on the joint torque 2 (linear in between, zero outside)",
        Schedule(Real(), t_from_zero=True))

    f1_kind: str = _param("none", "–", "–", "time course of the disturbance on the tip force of link 1: 'none', "
                        "'constant', 'step', 'sine', 'noise' or 'series'", Choice(DISTURBANCE_KINDS))
    f1_amplitude: float = _param(0.0, "N", "d_f₁", "amplitude of the disturbance on the tip force of link 1", _FINITE)
    f1_frequency: float = _param(0.0, "Hz", "–", "frequency of a 'sine' (bandwidth of a 'noise') disturbance on the tip force of link 1", _NONNEGATIVE)
    f1_phase: float = _param(0.0, "rad", "–", "phase of a 'sine' disturbance on the tip force of link 1", _FINITE)
    f1_time: float = _param(0.0, "s", "–", "time from which a 'step', 'sine' or 'noise' disturbance on the tip force of link 1 acts",
                        _NONNEGATIVE)
    f1_seed: int = _param(0, "–", "–", "seed of the phases of a 'noise' disturbance on the tip force of link 1",
                        Integer(lo=0, hi=2 ** 63 - 1))
    f1_series: Tuple[Tuple[float, float], ...] = _param(
        (), "s, N", "–", "[t, value] pairs of a 'series' disturbance on the tip force of link 1 (linear in between, zero outside)",
        Schedule(Real(), t_from_zero=True))

    f2_kind: str = _param("none", "–", "–", "time course of the disturbance on the tip force of link 2: 'none', "
                        "'constant', 'step', 'sine', 'noise' or 'series'", Choice(DISTURBANCE_KINDS))
    f2_amplitude: float = _param(0.0, "N", "d_f₂", "amplitude of the disturbance on the tip force of link 2", _FINITE)
    f2_frequency: float = _param(0.0, "Hz", "–", "frequency of a 'sine' (bandwidth of a 'noise') disturbance on the tip force of link 2", _NONNEGATIVE)
    f2_phase: float = _param(0.0, "rad", "–", "phase of a 'sine' disturbance on the tip force of link 2", _FINITE)
    f2_time: float = _param(0.0, "s", "–", "time from which a 'step', 'sine' or 'noise' disturbance on the tip force of link 2 acts",
                        _NONNEGATIVE)
    f2_seed: int = _param(0, "–", "–", "seed of the phases of a 'noise' disturbance on the tip force of link 2",
                        Integer(lo=0, hi=2 ** 63 - 1))
    f2_series: Tuple[Tuple[float, float], ...] = _param(
        (), "s, N", "–", "[t, value] pairs of a 'series' disturbance on the tip force of link 2 (linear in between, zero outside)",
        Schedule(Real(), t_from_zero=True))

    q1_kind: str = _param("none", "–", "–", "time course of the disturbance on the uniform transverse load along link 1: 'none', "
                        "'constant', 'step', 'sine', 'noise' or 'series'", Choice(DISTURBANCE_KINDS))
    q1_amplitude: float = _param(0.0, "N/m", "d_q₁", "amplitude of the disturbance on the uniform transverse load along link 1", _FINITE)
    q1_frequency: float = _param(0.0, "Hz", "–", "frequency of a 'sine' (bandwidth of a 'noise') disturbance on the uniform transverse load along link 1", _NONNEGATIVE)
    q1_phase: float = _param(0.0, "rad", "–", "phase of a 'sine' disturbance on the uniform transverse load along link 1", _FINITE)
    q1_time: float = _param(0.0, "s", "–", "time from which a 'step', 'sine' or 'noise' disturbance on the uniform transverse load along link 1 acts",
                        _NONNEGATIVE)
    q1_seed: int = _param(0, "–", "–", "seed of the phases of a 'noise' disturbance on the uniform transverse load along link 1",
                        Integer(lo=0, hi=2 ** 63 - 1))
    q1_series: Tuple[Tuple[float, float], ...] = _param(
        (), "s, N/m", "–", "[t, value] pairs of a 'series' disturbance on the uniform transverse load along link 1 (linear in between, zero outside)",
        Schedule(Real(), t_from_zero=True))
    q1_shape: Tuple[Tuple[float, float], ...] = _param(
        (), "–", "–", "[x/L, factor] pairs: the shape of the load along link 1 (linear in between, the end "
        "factors held beyond; empty: uniform)", Schedule(Real(), t_from_zero=True, position=True))

    q2_kind: str = _param("none", "–", "–", "time course of the disturbance on the uniform transverse load along link 2: 'none', "
                        "'constant', 'step', 'sine', 'noise' or 'series'", Choice(DISTURBANCE_KINDS))
    q2_amplitude: float = _param(0.0, "N/m", "d_q₂", "amplitude of the disturbance on the uniform transverse load along link 2", _FINITE)
    q2_frequency: float = _param(0.0, "Hz", "–", "frequency of a 'sine' (bandwidth of a 'noise') disturbance on the uniform transverse load along link 2", _NONNEGATIVE)
    q2_phase: float = _param(0.0, "rad", "–", "phase of a 'sine' disturbance on the uniform transverse load along link 2", _FINITE)
    q2_time: float = _param(0.0, "s", "–", "time from which a 'step', 'sine' or 'noise' disturbance on the uniform transverse load along link 2 acts",
                        _NONNEGATIVE)
    q2_seed: int = _param(0, "–", "–", "seed of the phases of a 'noise' disturbance on the uniform transverse load along link 2",
                        Integer(lo=0, hi=2 ** 63 - 1))
    q2_series: Tuple[Tuple[float, float], ...] = _param(
        (), "s, N/m", "–", "[t, value] pairs of a 'series' disturbance on the uniform transverse load along link 2 (linear in between, zero outside)",
        Schedule(Real(), t_from_zero=True))
    q2_shape: Tuple[Tuple[float, float], ...] = _param(
        (), "–", "–", "[x/L, factor] pairs: the shape of the load along link 2 (linear in between, the end "
        "factors held beyond; empty: uniform)", Schedule(Real(), t_from_zero=True, position=True))


SECTIONS: Mapping[str, type] = types.MappingProxyType({
    "plant": PlantConfig,
    "target": TargetConfig,
    "controller": ControllerConfig,
    "grid": GridConfig,
    "time": TimeConfig,
    "control": ControlConfig,
    "disturbance": DisturbanceConfig,
})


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
        from .reference import build_model  # the laws' state sizes (checked against the core)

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
        for key, value in changes.items():
            if "." in key:
                section, _, name = key.partition(".")
                if section not in SECTIONS:
                    raise _unknown_section(key)
                if name not in SECTIONS[section].field_names():  # type: ignore[attr-defined]
                    raise SECTIONS[section]._unknown_key(name)  # type: ignore[attr-defined]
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
            if isinstance(base, Mapping) and flatten is not None:
                base = flatten(base)
            if isinstance(base, Mapping):
                for key in base:
                    if key not in cls.field_names():  # type: ignore[attr-defined]
                        raise cls._unknown_key(str(key))  # type: ignore[attr-defined]
                updates = {**dict(base), **updates}
                base = getattr(self, name)
            elif not isinstance(base, cls):
                raise ConfigError(f"{name} = {_show(base)} has the wrong type "
                                  f"({type(base).__name__}): expected a {cls.__name__} or a "
                                  f"mapping of its fields", name)
            sections[name] = dataclasses.replace(base, **updates) if updates else base
        return Config(**sections)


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
