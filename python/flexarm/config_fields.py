"""The field machinery of every configuration section: constraints, the section base class, TOML.

Every field of a section carries metadata (``unit``, ``symbol`` -- the paper's symbol --, ``doc`` and
``constraint``, written with :func:`_param`) and is validated when the section is constructed: integers
are converted to floats, lists to tuples, and booleans, strings-for-numbers, NaN and infinities are
rejected with a :class:`ConfigError` that names the dotted field, the allowed range and the value given.
The constraint types (:class:`Real`, :class:`Integer`, :class:`Choice`, :class:`RealVector`,
:class:`Schedule`, :class:`RealMatrix`, and the shape-free :class:`NameList`, :class:`Matrix`, :class:`Vector`
whose shapes a plant checks) and :class:`_Section` (validation, dict conversion, replace) are
shared by the common sections (:mod:`flexarm.config_sections`) and each plant's own
(``flexarm/plants/<kind>/config.py``); :mod:`flexarm.config` assembles them into a :class:`Config`.
Only the standard library (``tomllib``, or ``tomli`` on Python < 3.11, for reading TOML).

Longer than 600 lines because every constraint type lives here with its messages and JSON Schema: one
owner for how a field is checked and described, whichever section holds it.
"""
from __future__ import annotations

import dataclasses
import difflib
import re
import json
import math
import numbers
import types
from dataclasses import dataclass, field
from typing import Any, Dict, Iterable, List, Mapping, Optional, Tuple

from .errors import ConfigError, GainConditionWarning  # noqa: F401

try:  # Python >= 3.11
    import tomllib as _toml_reader
except ModuleNotFoundError:  # pragma: no cover - depends on the interpreter
    try:
        import tomli as _toml_reader  # type: ignore[no-redef]
    except ModuleNotFoundError:
        _toml_reader = None  # type: ignore[assignment]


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
    check_depth(data, "invalid TOML")
    return data


def check_depth(data: Any, what: str) -> None:
    """A ConfigError ``"<what>: ... nested more than MAX_TOML_DEPTH levels"`` for mappings and sequences
    nested deeper than any configuration or sweep specification needs (walked iteratively: a deep input
    must not exhaust the recursion limit here either)."""
    stack: List[Tuple[Any, int]] = [(data, 1)]
    while stack:
        value, depth = stack.pop()
        if depth > MAX_TOML_DEPTH:
            raise ConfigError(f"{what}: arrays or tables nested more than {MAX_TOML_DEPTH} levels "
                              "deep (a configuration needs 3)")
        children = value.values() if isinstance(value, Mapping) else value if isinstance(value, (list, tuple)) else ()
        stack.extend((v, depth + 1) for v in children if isinstance(v, (Mapping, list, tuple)))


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
    try:
        text = repr(value)
    except RecursionError:  # a list nested thousands deep: say what it is, not what it holds
        return f"<a {type(value).__name__} nested too deeply to show>"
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


class PlantChoice(Choice):
    """``plant.kind``: one of the registered plants (:data:`PLANT_KINDS`, read when it validates or describes:
    adding a plant is its registry line, not an edit of every plant's section)."""

    def __init__(self) -> None:  # (no fields of its own: its options are the registry's)
        pass

    @property  # type: ignore[override]
    def options(self) -> Tuple[str, ...]:
        return tuple(PLANT_KINDS)

    def __repr__(self) -> str:
        return "PlantChoice()"


@dataclass(frozen=True)
class LawChoice(Choice):
    """``controller.kind``: one of a plant's built-in laws.  A law of another plant is refused as such, with
    this plant's laws and the signals a law of one's own may read (the core's registry)."""

    plant: str = ""

    def validate(self, path: str, name: str, value: Any, doc: str) -> str:
        if isinstance(value, str) and value not in self.options:
            from . import _core  # the compiled registry, at the bottom of the layers

            others = [k for k, entry in _core.PLANTS.items()
                      if k != self.plant and value in (law[0] for law in entry["controllers"])]
            if others:
                signals = ", ".join(m[0] for m in _core.PLANTS[self.plant]["measurements"])
                raise ConfigError(f"{path} = {value!r} is not valid for plant.kind = {self.plant!r}: it is a law of "
                                  f"plant.kind = {others[0]!r}; expected {self.describe(name)} (a law of your own may "
                                  f"read this plant's signals {signals})", path)
        return super().validate(path, name, value, doc)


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


@dataclass(frozen=True)
class NameList(Constraint):
    """A list (possibly empty, unless ``min_items``) of distinct names; stored as a tuple of strings.  Which
    names are valid is the plant's to say (checked with the whole configuration)."""

    min_items: int = 0

    def describe(self, name: str) -> str:
        return "a list of names (strings), each at most once" + (f", at least {self.min_items}" if self.min_items else "")

    def json_schema(self) -> Dict[str, Any]:
        out: Dict[str, Any] = {"type": "array", "items": {"type": "string"}, "uniqueItems": True}
        if self.min_items:
            out["minItems"] = self.min_items
        return out

    def validate(self, path: str, name: str, value: Any, doc: str) -> Tuple[str, ...]:
        items = _as_list(value)
        if items is None:
            raise ConfigError(_message(path, value, f"has the wrong type ({type(value).__name__})",
                                       self.describe(name), doc), path)
        for j, v in enumerate(items):
            if not isinstance(v, str):
                raise ConfigError(_message(f"{path}[{j}]", v, f"has the wrong type ({type(v).__name__})",
                                           "a name (string)", doc), path)
            if v in items[:j]:
                raise ConfigError(_message(f"{path}[{j}]", v, "appears twice", "each name at most once", doc), path)
        if len(items) < self.min_items:
            raise ConfigError(_message(path, items, "is empty" if not items else "is too short",
                                       self.describe(name), doc), path)
        return tuple(items)


@dataclass(frozen=True)
class Matrix(Constraint):
    """A list (possibly empty) of rows of finite reals, all rows of one length; stored as a tuple of
    tuples.  Which shape fits is checked with the whole configuration."""

    def describe(self, name: str) -> str:
        return "a list of rows of finite numbers, all of one length ([]: none)"

    def json_schema(self) -> Dict[str, Any]:
        return {"type": "array", "items": {"type": "array", "items": {"type": "number"}}}

    def validate(self, path: str, name: str, value: Any, doc: str) -> Tuple[Tuple[float, ...], ...]:
        rows = _as_list(value)
        if rows is None:
            raise ConfigError(_message(path, value, f"has the wrong type ({type(value).__name__})",
                                       self.describe(name), doc), path)
        out: List[Tuple[float, ...]] = []
        for j, row in enumerate(rows):
            entries = _as_list(row)
            if entries is None:
                raise ConfigError(_message(f"{path}[{j}]", row, f"has the wrong type ({type(row).__name__})",
                                           "a row: a list of finite numbers", doc), path)
            if out and len(entries) != len(out[0]):
                raise ConfigError(_message(f"{path}[{j}]", row, f"has {len(entries)} entries",
                                           f"{len(out[0])} entries, as row 0 has", doc), path)
            out.append(tuple(_FINITE.validate(f"{path}[{j}][{k}]", f"{name}[j][k]", v, doc)
                             for k, v in enumerate(entries)))
        return tuple(out)


@dataclass(frozen=True)
class Vector(Constraint):
    """A list (possibly empty) of finite reals; stored as a tuple."""

    def describe(self, name: str) -> str:
        return "a list of finite numbers ([]: zeros)"

    def json_schema(self) -> Dict[str, Any]:
        return {"type": "array", "items": {"type": "number"}}

    def validate(self, path: str, name: str, value: Any, doc: str) -> Tuple[float, ...]:
        items = _as_list(value)
        if items is None:
            raise ConfigError(_message(path, value, f"has the wrong type ({type(value).__name__})",
                                       self.describe(name), doc), path)
        return tuple(_FINITE.validate(f"{path}[{j}]", f"{name}[j]", v, doc) for j, v in enumerate(items))


class Params(Mapping):
    """An immutable, hashable table of named numbers: a law of your own's parameters
    (``cfg.controller.params["gain"]``), written ``[controller.params]`` in TOML."""

    __slots__ = ("_items",)
    _items: Dict[str, float]

    def __init__(self, items: Any = ()) -> None:
        object.__setattr__(self, "_items", dict(items))

    def __getitem__(self, key: str) -> float:
        return self._items[key]

    def __iter__(self) -> Any:
        return iter(self._items)

    def __len__(self) -> int:
        return len(self._items)

    def __hash__(self) -> int:
        return hash(tuple(sorted(self._items.items())))

    def __eq__(self, other: Any) -> bool:
        return isinstance(other, Mapping) and dict(self._items) == dict(other)

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError("Params is immutable: Config.replace(**{'controller.params.NAME': value}) changes one")

    def __repr__(self) -> str:
        return f"Params({self._items!r})"

    def __reduce__(self) -> Any:  # pickle and copy: rebuilt from its items
        return (Params, (dict(self._items),))


_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")


@dataclass(frozen=True)
class ParamTable(Constraint):
    """A table (possibly empty) of finite numbers by name (letters, digits and underscores, not starting
    with a digit); stored as :class:`Params`."""

    def describe(self, name: str) -> str:
        return "a table of finite numbers by name ({}: none), names of letters, digits and _"

    def json_schema(self) -> Dict[str, Any]:
        return {"type": "object", "additionalProperties": {"type": "number"},
                "propertyNames": {"pattern": "^[A-Za-z_][A-Za-z0-9_]*$"}}

    def validate(self, path: str, name: str, value: Any, doc: str) -> Params:
        if not isinstance(value, Mapping):
            raise ConfigError(_message(path, value, f"has the wrong type ({type(value).__name__})",
                                       self.describe(name), doc), path)
        out: Dict[str, float] = {}
        for key, v in value.items():
            if not isinstance(key, str) or not _NAME.match(key):
                raise ConfigError(_message(f"{path}", key, "has a key that is not a valid name",
                                           "a name of letters, digits and _, not starting with a digit", doc), path)
            out[key] = _FINITE.validate(f"{path}.{key}", key, v, doc)
        return Params(out)


@dataclass(frozen=True)
class BlockTable(ParamTable):
    """A table (possibly empty) of numbers in [lo, hi] by state-block name (``theta``, ``v1``, ``W``, ...:
    the names of ``Simulator.layout``); the names are checked against the plant's layout when a
    simulator is built."""

    lo: float = 0.0
    hi: float = 1.0
    lo_strict: bool = True

    def describe(self, name: str) -> str:
        low = f"{_fmt(self.lo)} <{'' if self.lo_strict else '='} value <= {_fmt(self.hi)}"
        return f"a table of numbers by state block ({{}}: none), each {low}"

    def json_schema(self) -> Dict[str, Any]:
        bound = {"exclusiveMinimum": self.lo} if self.lo_strict else {"minimum": self.lo}
        return {"type": "object", "additionalProperties": {"type": "number", **bound, "maximum": self.hi},
                "propertyNames": {"pattern": "^[A-Za-z_][A-Za-z0-9_]*$"}}

    def validate(self, path: str, name: str, value: Any, doc: str) -> Params:
        if isinstance(value, Mapping):
            for key, v in value.items():
                if not (isinstance(key, str) and _NAME.match(key)):
                    continue  # (the name's own message, below)
                wrong = isinstance(v, bool) or not isinstance(v, (int, float))
                if wrong or not math.isfinite(v):
                    raise ConfigError(_message(f"{path}.{key}", v, f"has the wrong type ({type(v).__name__})"
                                               if wrong else "is not finite",
                                               f"a number, {_fmt(self.lo)} <{'' if self.lo_strict else '='} {key} <= "
                                               f"{_fmt(self.hi)}", doc), f"{path}.{key}")
        table = super().validate(path, name, value, doc)
        for key, v in table.items():
            if not ((v > self.lo if self.lo_strict else v >= self.lo) and v <= self.hi):
                raise ConfigError(_message(f"{path}.{key}", v, "is out of range",
                                           f"{_fmt(self.lo)} <{'' if self.lo_strict else '='} {key} <= "
                                           f"{_fmt(self.hi)}", doc), f"{path}.{key}")
        return table


def is_table_field(cls: type, name: str) -> bool:
    """Whether field ``name`` of section class ``cls`` is a :class:`ParamTable` (dotted sub-keys allowed)."""
    for f in dataclasses.fields(cls):  # type: ignore[arg-type]
        if f.name == name:
            return isinstance(f.metadata.get("constraint"), ParamTable)
    return False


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


#: Allowed values of ``plant.kind``: the plants, in their registry's order.  The registry
#: (:data:`flexarm.plants.PLANTS`) fills this list as it registers them, once their sections (which read it
#: through :class:`PlantChoice`) are defined; a test checks it against the core's ``flexarm._core.PLANTS``.
PLANT_KINDS: List[str] = []
#: Each plant's own sections by name (``{kind: {"plant": ..., ...}}``), filled by the registry with
#: :data:`PLANT_KINDS`: an unknown key that is another plant's field says so.
PLANT_SECTIONS: Dict[str, Mapping[str, type]] = {}

#: The sections of a :class:`flexarm.config.Config` by name, filled by :mod:`flexarm.config` once they are
#: all defined: the suggestion for an unknown key looks in every section ("did you mean 'plant.mt'?").
_ALL_SECTIONS: Dict[str, type] = {}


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
        for name, section_cls in _ALL_SECTIONS.items():
            if name != cls._section and key in section_cls.field_names():  # type: ignore[attr-defined]
                return ConfigError(f"unknown key {path!r}; did you mean '{name}.{key}'?", path)
        close = _suggest(key, cls.field_names())
        for kind, sections in PLANT_SECTIONS.items():  # another plant's field
            other = sections.get(cls._section)
            if other is not None and other is not cls and key in other.field_names():  # type: ignore[attr-defined]
                hint = f"; did you mean '{cls._section}.{close}'?" if close is not None else ""
                return ConfigError(f"unknown key {path!r}: it is a field of plant.kind = {kind!r}, not of this "
                                   f"plant's [{cls._section}]{hint}", path)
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
    """Tuples (nested) to lists, parameter tables to dicts, for dictionaries and TOML."""
    if isinstance(value, Params):
        return dict(value)
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    return value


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
    if isinstance(value, Params):  # an inline table; its names are bare keys
        return "{" + ", ".join(f"{k} = {_toml_value(v)}" for k, v in value.items()) + "}"
    if isinstance(value, tuple):
        if value and all(isinstance(v, tuple) for v in value):
            rows = ",\n".join("    " + _toml_value(v) for v in value)
            return "[\n" + rows + ",\n]"
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise TypeError(f"cannot write {type(value).__name__} as TOML")  # pragma: no cover


def json_schema_of(sections_by_name: Mapping[str, type]) -> Dict[str, Any]:
    """A JSON Schema (draft 2020-12) of a configuration made of these sections (flexarm.config.json_schema)."""
    sections: Dict[str, Any] = {}
    for name, cls in sections_by_name.items():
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


def record_row_bytes(N1: int, N2: int, nc: int) -> float:
    """Bytes of one record row of the two-link arm (every field of flexarm._core.RECORD_FIELDS) for the grid
    and a law state of ``nc`` entries (``tests/test_schema.py`` checks it against the core's widths)."""
    return 8.0 * (28 + N1 + N2 + nc)


def workspace_bytes(n_state: int, integrator: str) -> float:
    """Estimated peak bytes of a simulator's own memory besides its records: the trapezoidal rule's
    sparsity probe (one byte per entry of dF/dy, n², at set-up) and its banded Newton matrix and
    vectors (about 800 bytes per state); the explicit scheme's vectors and its border block.
    Measured peak RSS above the interpreter: 27, 97 and 321 MB at 4 678, 9 346 and 17 512 states
    (trapezoidal), 4 MB at 17 512 (explicit)."""
    n = float(n_state)
    return (n * n if integrator != "explicit" else 5e5) + 800.0 * n


def _unknown_section(name: str, sections: Mapping[str, type]) -> ConfigError:
    """A :class:`ConfigError` for an unknown section (or dotted key), with the closest name."""
    candidates = list(sections) + [f"{s}.{f}" for s, c in sections.items()
                                   for f in c.field_names()]  # type: ignore[attr-defined]
    close = _suggest(name, candidates)
    if close is None:
        for s, c in sections.items():
            if name in c.field_names():  # type: ignore[attr-defined]
                close = f"{s}.{name}"
                break
    hint = f"; did you mean {close!r}?" if close else \
        "; valid sections are " + ", ".join(sections)
    return ConfigError(f"unknown section {name!r}{hint}", name)


def _blame(err: ConfigError, changed: List[str], given: bool = False) -> ConfigError:
    """err, raised after the fields ``changed`` changed (``given``: were set in a file or mapping): as it is
    when it names one of them, else naming them (the user set time.dt; record_every is what the check
    finds wrong)."""
    named = err.field.split("[")[0] if err.field else ""  # controller.sigma[5]: sigma's
    if not err.field or not changed or any(named == c or named.startswith(c + ".") for c in changed):
        return err
    if given:
        return ConfigError(f"{err} (this configuration sets {', '.join(changed)}; {err.field} keeps its default: "
                           f"set {err.field} to fit, or change what this configuration sets)", err.field)
    return ConfigError(f"{err} (after the change of {', '.join(changed)}: change {err.field} with it, or keep "
                       "the old value)", err.field)


def _kind_of(plant: Any) -> str:
    """The plant kind a [plant] section (an object, a mapping or None) names."""
    if plant is None:
        return PLANT_KINDS[0]
    if isinstance(plant, Mapping):
        kind = plant.get("kind", PLANT_KINDS[0])
        if not isinstance(kind, str):
            raise ConfigError(f"plant.kind = {_show(kind)} has the wrong type ({type(kind).__name__}): expected "
                              "one of " + ", ".join(repr(k) for k in PLANT_KINDS), "plant.kind")
        return kind
    kind = getattr(plant, "kind", PLANT_KINDS[0])
    return kind if isinstance(kind, str) else PLANT_KINDS[0]


# ---------------------------------------------------------------------------------------------
# the whole configuration
