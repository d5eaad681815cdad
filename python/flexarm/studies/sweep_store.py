"""What a sweep gives and keeps: :class:`SweepTable` (one row per run; CSV, pandas, xarray) and
:class:`SweepStore`, the directory of a resumable sweep (``store=DIR``), whose identity is the hash of
the base configuration's TOML, the varied names and values, the metrics and a law of your own
(:func:`law_identity`); its lock, the checks of what it reads back, and its errors (docs/sweeps.md).

Longer than 600 lines because the table and the store share one cell format (what :func:`_cell` writes
is what :func:`_row_problem` checks when a store is read back), and the store's rules (its identity, its
lock, those checks, its errors) are one contract: a split would put a writer and its checker apart.
"""
from __future__ import annotations

import csv
import difflib
import errno
import hashlib
import io
import json
import math
import os
import re
import socket
import threading
import warnings
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from ..analysis.summary import jsonable
from .sweep_spec import STATUS_COLUMNS, STATUSES, SpecError, _is_number
from ..config import (Config, ConfigError, field_info)

# ---------------------------------------------------------------------------------------------
# the table


def _column(values: Sequence[Any]) -> np.ndarray:
    """A typed column: bool, int64, float64 (None -> NaN) or str (None -> "") (used for
    tables built from values; a sweep's own tables are parsed from their cells)."""
    vals = list(values)
    if vals and all(isinstance(v, (bool, np.bool_)) for v in vals):
        return np.array(vals, dtype=bool)
    if vals and all(isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_))
                    for v in vals):
        return np.array(vals, dtype=np.int64)
    if all(v is None or _is_number(v) for v in vals):  # also: no values, or all missing
        return np.array([math.nan if v is None else float(v) for v in vals], dtype=float)
    return np.array(["" if v is None else str(v) for v in vals], dtype=object)


def _cell(v: Any) -> str:
    if isinstance(v, (bool, np.bool_)):
        return "True" if v else "False"
    if isinstance(v, (float, np.floating)):
        return repr(float(v))  # shortest round-trip form; nan, inf
    return str(v)


def _parse_column(cells: List[str]) -> np.ndarray:
    """The inverse of :func:`_cell` for a whole column (int, float, bool, else str)."""
    if not cells:
        return np.array([], dtype=float)
    for kind in (int, float):
        try:
            return np.array([kind(c) for c in cells], dtype=np.int64 if kind is int else float)
        except (ValueError, OverflowError):  # e.g. an integer beyond int64: then a float, or text
            pass
    if all(c in ("True", "False") for c in cells):
        return np.array([c == "True" for c in cells], dtype=bool)
    return np.array(cells, dtype=object)


class SweepTable:
    """Column-oriented table of a sweep: one row per run, one typed numpy column per name.

    ``table.columns`` (names, in order), ``table["plant.mt"]`` (a column), ``table[3]`` (a row as a
    dict), ``len(table)``, iteration over rows, :meth:`to_dict`, :meth:`to_csv`,
    :meth:`from_csv`.  ``meta`` holds how it was made (kind, parameters, metrics, seed, the
    specification, the base configuration as TOML, the flexarm version, the status counts, ...); :meth:`to_csv`
    writes it beside the table as ``<name>.meta.json``.  Tables compare equal when their columns do
    (NaN equal to NaN; ``meta`` is not compared).
    """

    def __init__(self, columns: Mapping[str, Union[Sequence[Any], np.ndarray]],
                 meta: Optional[Mapping[str, Any]] = None) -> None:
        self._data: Dict[str, np.ndarray] = {}
        n = None
        for name, values in columns.items():
            col = values if isinstance(values, np.ndarray) else _column(values)
            if n is not None and len(col) != n:
                raise ValueError(f"column {name!r} has {len(col)} entries, expected {n}")
            n = len(col)
            self._data[str(name)] = col
        self._n = n or 0
        self.meta: Dict[str, Any] = dict(meta or {})

    @property
    def columns(self) -> List[str]:
        """Column names, in order."""
        return list(self._data)

    def __len__(self) -> int:
        return self._n

    def __getitem__(self, key: Union[str, int]) -> Any:
        if isinstance(key, str):
            if key not in self._data:
                close = difflib.get_close_matches(key, self._data, n=1)
                hint = f"; did you mean {close[0]!r}?" if close else ""
                raise KeyError(f"no column {key!r}{hint}")
            return self._data[key]
        if isinstance(key, (int, np.integer)) and not isinstance(key, bool):
            i = int(key)
            if not -self._n <= i < self._n:
                raise IndexError(f"row {i} is out of range for a table of {self._n} rows")
            return {name: col[i].item() if hasattr(col[i], "item") else col[i]
                    for name, col in self._data.items()}
        raise TypeError(f"expected a column name (str) or a row index (int), got "
                        f"{type(key).__name__}")

    def __iter__(self):
        return (self[i] for i in range(self._n))

    def __contains__(self, name: object) -> bool:
        return name in self._data

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, SweepTable):
            return NotImplemented
        if self.columns != other.columns or len(self) != len(other):
            return False
        for name, a in self._data.items():
            b = other._data[name]
            if a.dtype.kind != b.dtype.kind:
                return False
            if a.dtype.kind == "f":
                if not np.array_equal(a, b, equal_nan=True):
                    return False
            elif not np.array_equal(a, b):
                return False
        return True

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        names = ", ".join(self.columns[:6]) + (", ..." if len(self.columns) > 6 else "")
        return f"SweepTable({self._n} runs x {len(self.columns)} columns: {names})"

    def to_dict(self) -> Dict[str, List[Any]]:
        """Columns as plain lists (Python scalars)."""
        return {name: col.tolist() for name, col in self._data.items()}

    def units(self) -> Dict[str, str]:
        """The unit of each column that has one: the varied fields' (from the configuration schema)
        and the metrics' (:func:`flexarm.summary.unit`); "1" for counts, "" for text and status."""
        from ..analysis.summary import unit

        out: Dict[str, str] = {}
        for name in self._data:
            if name == "run" or name in STATUS_COLUMNS[:2] or name == "error":
                out[name] = ""
            elif name == "failure_time":
                out[name] = "s"
            elif "." in name:
                try:
                    out[name] = str(field_info(name)["unit"])
                except ConfigError:
                    out[name] = ""
            else:
                try:
                    out[name] = unit(name)
                except KeyError:
                    out[name] = ""
        return out

    def to_pandas(self) -> Any:
        """The table as a ``pandas.DataFrame`` (one row per run, the typed columns), with
        ``df.attrs["units"]`` (:meth:`units`) and ``df.attrs["meta"]`` (how the table was made)."""
        import pandas as pd

        df = pd.DataFrame({name: col for name, col in self._data.items()})
        df.attrs["units"] = self.units()
        df.attrs["meta"] = dict(self.meta)
        return df

    def to_csv(self, path: Union[str, "os.PathLike[str]", None] = None) -> str:
        """Write CSV (a header row, then one row per run; floats in round-trip form) to ``path``,
        and ``meta`` as JSON to the sidecar :meth:`meta_path` (``t.csv`` -> ``t.meta.json``).

        Returns the path, or the CSV text when ``path`` is None.  ``from_csv`` (or any CSV reader)
        reads it back; ``nan`` marks a metric that never happened within the run (or a run with
        no result: see its ``status`` and ``error``).
        """
        buf = io.StringIO()
        writer = csv.writer(buf, lineterminator="\n")
        writer.writerow(self.columns)
        cols = list(self._data.values())
        for i in range(self._n):
            writer.writerow([_cell(c[i]) for c in cols])
        text = buf.getvalue()
        if path is None:
            return text
        path = os.fspath(path)
        directory = os.path.dirname(os.path.abspath(path))
        os.makedirs(directory, exist_ok=True)
        _write_atomic(path, text)
        if self.meta:
            _write_atomic(self.meta_path(path), json.dumps(jsonable(self.meta), indent=1, default=repr) + "\n")
        elif os.path.exists(self.meta_path(path)):  # not another table's sidecar beside this one
            os.remove(self.meta_path(path))
        return path

    @staticmethod
    def meta_path(path: Union[str, "os.PathLike[str]"]) -> str:
        """The sidecar of a table file: ``t.csv`` -> ``t.meta.json``."""
        stem, ext = os.path.splitext(os.fspath(path))
        return (stem if ext.lower() == ".csv" else os.fspath(path)) + ".meta.json"

    @classmethod
    def from_csv(cls, path: Union[str, "os.PathLike[str]"]) -> "SweepTable":
        """Read a table written by :meth:`to_csv` (column types inferred: int, float, bool, str), with
        its ``meta`` from the sidecar when there is one."""
        with open(os.fspath(path), "r", encoding="utf-8", newline="") as fh, _large_fields():
            rows = list(csv.reader(fh))
        if not rows:
            raise ValueError(f"{os.fspath(path)} is empty: expected a header row")
        header, body = rows[0], rows[1:]
        for k, row in enumerate(body, start=2):
            if len(row) != len(header):
                raise ValueError(f"{os.fspath(path)}, line {k}: {len(row)} cells, expected "
                                 f"{len(header)}")
        meta = None
        side = cls.meta_path(path)
        if os.path.isfile(side):
            try:
                with open(side, "r", encoding="utf-8") as fh:
                    meta = json.load(fh)
            except (OSError, ValueError):
                meta = None  # the table itself is intact; a damaged sidecar is ignored
        return cls({name: _parse_column([row[j] for row in body])
                    for j, name in enumerate(header)}, meta if isinstance(meta, dict) else None)

    def metric_statistics(self) -> Dict[str, Dict[str, float]]:
        """min, median and max of every numeric metric column over the runs with a result (status
        "ok"), and how many of them have a finite value (``count``; 0: it never happened)."""
        skip = {"run", *self.meta.get("parameters", ()), *STATUS_COLUMNS}
        if "status" in self._data:
            stable = self._data["status"] == "ok"
        else:
            stable = ~self._data["unstable"] if "unstable" in self._data else np.ones(self._n, bool)
        out: Dict[str, Dict[str, float]] = {}
        for name, col in self._data.items():
            if name in skip or "." in name or col.dtype.kind not in "fi":
                continue
            vals = col[stable].astype(float)
            vals = vals[np.isfinite(vals)]
            out[name] = ({"min": float(np.min(vals)), "median": float(np.median(vals)),
                          "max": float(np.max(vals)), "count": int(vals.size)} if vals.size else
                         {"min": math.nan, "median": math.nan, "max": math.nan, "count": 0})
        return out

    def format_metrics(self) -> str:
        """min / median / max of every numeric metric column over the runs with a result, as text."""
        lines = [f"{'metric':<30} {'min':>12} {'median':>12} {'max':>12}"]
        for name, st in self.metric_statistics().items():
            if st["count"] == 0:
                lines.append(f"{name:<30} {'never':>12} {'':>12} {'':>12}")
                continue
            lines.append(f"{name:<30} {st['min']:12.5g} {st['median']:12.5g} {st['max']:12.5g}")
        return "\n".join(lines)


# ---------------------------------------------------------------------------------------------
# the store of a resumable sweep


class SweepStoreWarning(UserWarning):
    """A sweep store held damaged rows: they were dropped and their runs are computed again."""


#: Why a directory cannot be written (errno), for the messages of a read-only store.
_READ_ONLY = (errno.EROFS, errno.EACCES, errno.EPERM)


def _os_reason(err: OSError) -> str:
    """What an OSError says, without its errno prefix and file name (the message names the file)."""
    if isinstance(err, IsADirectoryError):
        return "it is a directory, expected a file"
    if isinstance(err, NotADirectoryError):
        return "a part of the path is a file, expected a directory"
    return err.strerror or type(err).__name__


def _write_atomic(path: str, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file beside it, renamed over ``path`` once it is
    complete; a write that fails (a full disk, ...) removes the temporary file and leaves ``path`` as
    it was."""
    tmp = f"{path}.{os.getpid()}.{threading.get_ident()}.part"
    try:
        with open(tmp, "w", encoding="utf-8", newline="") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.remove(tmp)
        except OSError:
            pass  # never made, or already renamed
        raise


def _stable(value: Any, depth: int = 0) -> str:
    """``repr(value)`` in a form that is the same in every process (no memory addresses): the part of
    a law's identity that its attributes give."""
    from ..config import Config
    from ..control.controllers import Controller

    if depth > 8:
        return "..."
    if value is None or isinstance(value, (bool, str, bytes)):
        return repr(value)
    if isinstance(value, np.bool_):
        return repr(bool(value))
    if isinstance(value, (int, np.integer)):
        return repr(int(value))
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    if isinstance(value, np.ndarray):
        return f"array({_stable(value.tolist(), depth + 1)})"
    if isinstance(value, Config):
        return f"Config(sha256 {hashlib.sha256(value.to_toml().encode('utf-8')).hexdigest()[:12]})"
    if isinstance(value, Controller):
        return law_identity(value, depth + 1)
    if isinstance(value, (list, tuple)):
        inner = ", ".join(_stable(v, depth + 1) for v in value)
        return f"[{inner}]" if isinstance(value, list) else f"({inner}{',' if len(value) == 1 else ''})"
    if isinstance(value, (set, frozenset)):
        return "{" + ", ".join(sorted(_stable(v, depth + 1) for v in value)) + "}"
    if isinstance(value, Mapping):
        items = sorted((_stable(k, depth + 1), _stable(v, depth + 1)) for k, v in value.items())
        return "{" + ", ".join(f"{k}: {v}" for k, v in items) + "}"
    if callable(value) and hasattr(value, "__qualname__"):  # a function, a class
        return f"<{type(value).__name__} {value.__qualname__}>"
    text = repr(value)
    return f"<{type(value).__qualname__}>" if " at 0x" in text or text.startswith("<") else text


def law_identity(law: Any, _depth: int = 0) -> str:
    """What a sweep's store records of a law of your own, e.g. ``"MyLaw(k=1.0)"``: its class's qualified
    name and, in this order of preference, what its ``sweep_identity()`` returns, a compiled law's
    function name, parameters, state size, initial state and ``uses_oracle``, its ``params`` attribute,
    or its public instance attributes (not starting with ``_``), each in a stable form (docs/sweeps.md)."""
    from ..control.controllers import CompiledController

    name = type(law).__qualname__
    hook = getattr(law, "sweep_identity", None)
    if callable(hook):
        return f"{name}({_stable(hook(), _depth)})"
    if isinstance(law, CompiledController):
        fn = getattr(law.law, "py_func", law.law)
        return (f"{name}({getattr(fn, '__qualname__', repr(fn))}, name={law.name!r}, "
                f"params={_stable(law.params.tolist())}, state_size={law.state_size}, "
                f"initial_state={_stable(law.initial_state())}, uses_oracle={law.uses_oracle})")
    params = getattr(law, "params", None)
    if params is not None and not callable(params):
        return f"{name}(params={_stable(params, _depth)})"
    attrs = dict(vars(law)) if hasattr(law, "__dict__") else {}
    for cls in type(law).__mro__:  # and those of a class with __slots__
        slots = getattr(cls, "__slots__", ())
        for slot in (slots,) if isinstance(slots, str) else slots:
            if slot not in ("__dict__", "__weakref__") and hasattr(law, slot):
                attrs.setdefault(slot, getattr(law, slot))
    return f"{name}(" + ", ".join(f"{k}={_stable(v, _depth + 1)}" for k, v in sorted(attrs.items())
                                  if not k.startswith("_")) + ")"


def laws_identity(identities: Sequence[Optional[str]]) -> Tuple[str, str]:
    """(description, hash) of the laws of a sweep's runs (None: a run without one): the description
    names the distinct laws (at most three), the hash covers every run's."""
    distinct = list(dict.fromkeys(i for i in identities if i is not None))
    text = "; ".join(distinct[:3]) + (f" and {len(distinct) - 3} other laws" if len(distinct) > 3 else "")
    if len(distinct) > 1:
        text = f"{len(distinct)} laws, one per run: {text}"
    digest = hashlib.sha256(json.dumps(list(identities)).encode("utf-8")).hexdigest()
    return text or "no law (no run has one)", digest


def _short(text: Any, limit: int = 160) -> str:
    text = str(text)
    return text if len(text) <= limit else text[:limit - 3] + "..."


def _toml_fields(text: Any) -> Dict[str, str]:
    """The fields of a configuration's TOML (as :meth:`Config.to_toml` writes it), dotted name ->
    value text: what two base configurations are compared by, to name the fields that differ."""
    out: Dict[str, str] = {}
    section = ""
    for line in str(text or "").splitlines():
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        if line.startswith("[") and line.endswith("]"):
            section = line.strip("[]").strip() + "."
            continue
        key, eq, value = line.partition("=")
        if eq:
            out[section + key.strip()] = value.strip()
    return out


def _differences(old: Mapping[str, Any], new: Mapping[str, Any]) -> List[str]:
    """What differs between a stored manifest and this sweep's, each as a phrase naming it."""
    out: List[str] = []
    if old.get("kind") != new.get("kind"):
        out.append(f"it holds a {old.get('kind')} sweep, this is a {new.get('kind')} sweep")
    a, b = _toml_fields(old.get("base")), _toml_fields(new.get("base"))
    fields = [k for k in dict.fromkeys([*a, *b]) if a.get(k) != b.get(k)]
    if fields:
        shown = "; ".join(f"{k} = {a.get(k, '(none)')} there, {b.get(k, '(none)')} here" for k in fields[:3])
        more = f" and {len(fields) - 3} other fields" if len(fields) > 3 else ""
        out.append(f"its base configuration differs ({shown}{more})")
    elif old.get("base") != new.get("base"):
        out.append("its base configuration differs")
    if old.get("parameters") != new.get("parameters"):
        out.append(f"it varies {', '.join(map(str, old.get('parameters') or []))}; this sweep varies "
                   f"{', '.join(map(str, new.get('parameters') or []))}")
    elif old.get("spec") != new.get("spec") and old.get("kind") == new.get("kind"):
        kind = str(new.get("kind"))
        was = dict((old.get("spec") or {}).get(kind) or {})
        now = dict((new.get("spec") or {}).get(kind) or {})
        for name in dict.fromkeys([*was, *now]):
            if was.get(name) != now.get(name):
                out.append(f"its {kind} has {name} = {_short(json.dumps(was.get(name)))}; this sweep's has "
                           f"{_short(json.dumps(now.get(name)))}")
    for key, what in (("seed", "seed"), ("n", "number of runs")):
        if old.get(key) != new.get(key) and old.get("kind") == new.get("kind"):
            out.append(f"its {what} is {old.get(key)}, this sweep's {new.get(key)}")
    if old.get("metrics") != new.get("metrics"):
        out.append(f"its metrics are {', '.join(map(str, old.get('metrics') or []))}; this sweep's are "
                   f"{', '.join(map(str, new.get('metrics') or []))}")
    if old.get("controller_hash") != new.get("controller_hash"):
        builtin = "the built-in law (controller.kind)"
        if "controller_hash" not in old:
            out.append(f"it was made by a flexarm that did not record a law of your own; this sweep uses "
                       f"{_short(new.get('controller') or builtin)}: start it over (--restart, or restart=True)")
        else:
            made, uses = str(old.get("controller") or builtin), str(new.get("controller") or builtin)
            if made == uses:  # the same laws named, another one in some run
                uses = f"{_short(uses)}, with another law in some runs"
            out.append(f"it was made with controller {_short(made)}; this sweep uses {_short(uses)}")
    return out


class SweepStore:
    """A directory that holds a sweep while it runs, so that a rerun computes only what is missing.

    ``manifest.json``: what the sweep is (its hash, over the base configuration, the varied
    names, every run's values, the metrics and a law of your own, see :func:`law_identity`), the
    flexarm version, the seed, the varied names, the metrics and the law; ``rows.csv``: a header,
    then one line per finished run, appended (and flushed) as each run finishes, in completion order;
    a later line for a run supersedes an earlier one.  A line cut short by a kill is dropped when the
    store is opened again; every other line is checked cell by cell against its column (the run
    index, the run's own values, a status, a number, ...), and a damaged one is reported
    (:class:`SweepStoreWarning`), dropped and its run computed again.  Rows whose status is
    ``"failed"`` (an exception, a lost task) are computed again; invalid, refused and unstable rows
    are results and are kept.  One sweep at a time uses a store: it holds the lock file ``.lock``
    from :meth:`open` until :meth:`close`, and every step that changes or discards the store
    (:meth:`discard`, ``restart``) takes it first.  A finished store on read-only media can still be
    read.  Opening a store that holds another sweep, or one made by another flexarm version, and
    every problem of the directory itself raise :class:`SpecError` naming the path.
    """

    MANIFEST = "manifest.json"
    ROWS = "rows.csv"
    LOCK = ".lock"
    FORMAT = "flexarm-sweep-store"
    #: Statuses a rerun computes again: not a property of the point, but of what happened to its run.
    RETRY = ("failed",)

    def __init__(self, path: Union[str, "os.PathLike[str]"]) -> None:
        self.path = os.fspath(path)
        if not self.path:
            raise SpecError("store = '' is not a directory name: expected a path (it is created if missing)")
        if os.path.islink(self.path) and not os.path.exists(self.path):
            raise SpecError(f"store = {self.path!r} is a symbolic link to {os.readlink(self.path)!r}, which "
                            "does not exist: expected a directory (it is created if missing)")
        if os.path.exists(self.path) and not os.path.isdir(self.path):
            raise SpecError(f"store = {self.path!r} is a file: expected a directory (it is created "
                            "if missing)")
        self._fh: Any = None
        self._lock_fh: Any = None
        self._locked = False
        self._lock = threading.Lock()
        #: Why the store cannot be written (a read-only directory), or None.
        self.read_only: Optional[str] = None
        #: The damaged lines found by the last :meth:`open` or :meth:`rows` (line number, why).
        self.damaged: List[Tuple[int, str]] = []

    @property
    def manifest_path(self) -> str:
        return os.path.join(self.path, self.MANIFEST)

    @property
    def rows_path(self) -> str:
        return os.path.join(self.path, self.ROWS)

    def _error(self, what: str, err: OSError, name: str = "") -> SpecError:
        """The store's error for an OSError: the path, what was being done, what is wrong."""
        where = os.path.join(self.path, name) if name else self.path
        hint = ("make it writable, or use another directory" if err.errno in _READ_ONLY
                else "free some space, or use another directory" if err.errno == errno.ENOSPC
                else "use another directory")
        return SpecError(f"store {self.path}: cannot {what} {where} ({_os_reason(err)}): {hint}")

    def manifest(self) -> Optional[Dict[str, Any]]:
        """The stored manifest, or None for a new (or empty) directory."""
        if not os.path.lexists(self.manifest_path):
            return None
        try:
            with open(self.manifest_path, "r", encoding="utf-8") as fh:
                data = json.load(fh)
        except (OSError, ValueError) as err:
            why = _os_reason(err) if isinstance(err, OSError) else str(err)
            raise SpecError(f"store {self.path}: cannot read {self.MANIFEST} ({why}): not a sweep "
                            "store, or a damaged one; use another directory") from None
        if not isinstance(data, dict) or data.get("format") != self.FORMAT:
            raise SpecError(f"store {self.path}: {self.MANIFEST} is not a flexarm sweep manifest; use "
                            "another directory")
        return data

    def _make_directory(self) -> None:
        try:
            os.makedirs(self.path, exist_ok=True)
        except OSError as err:
            if not os.path.isdir(self.path):
                raise self._error("create the directory", err) from None

    def _take_lock(self) -> None:
        """Hold the store's lock (an exclusive flock of ``.lock``), or refuse: another sweep holds it.
        In a directory that cannot be written, a shared lock of an existing lock file (a reader
        waits for no one, but a sweep that writes is seen), or none: the store is read-only."""
        if self._locked:
            return
        try:
            import fcntl
        except ImportError:  # pragma: no cover - not POSIX: no lock
            self._locked = True
            return
        lock_path = os.path.join(self.path, self.LOCK)
        write = True
        try:
            fh = open(lock_path, "a+", encoding="utf-8")
        except OSError as err:
            if err.errno not in _READ_ONLY:
                raise self._error("open the lock file", err, self.LOCK) from None
            self.read_only = _os_reason(err)
            write = False
            try:
                fh = open(lock_path, "r", encoding="utf-8")
            except FileNotFoundError:
                fh = None
            except OSError as err2:
                raise self._error("open the lock file", err2, self.LOCK) from None
        if fh is not None:
            try:
                fcntl.flock(fh.fileno(), (fcntl.LOCK_EX if write else fcntl.LOCK_SH) | fcntl.LOCK_NB)
            except OSError:
                fh.seek(0)
                who = fh.read().strip() or "another process"
                fh.close()
                raise SpecError(f"store {self.path} is in use by another sweep ({who}): wait for it to "
                                "finish, or use another directory") from None
            if write:
                fh.seek(0)
                fh.truncate()
                fh.write(f"pid {os.getpid()} on {socket.gethostname()}\n")
                fh.flush()
        self._lock_fh = fh
        self._locked = True

    def _check_writable(self, what: str) -> None:
        if self.read_only is not None:
            raise SpecError(f"store {self.path} is read-only ({self.read_only}): cannot {what}; make it "
                            "writable, or copy it to another directory")

    def discard(self) -> None:
        """Remove the stored sweep (its manifest and rows), holding the store's lock: a store that a
        live sweep holds is refused and left as it is.  A directory whose manifest is not a sweep's is
        refused too (nothing is removed)."""
        if not os.path.isdir(self.path):
            return
        held = self._locked
        self._take_lock()
        try:
            self._discard_locked()
        finally:
            if not held:
                self.close()

    def _discard_locked(self) -> None:
        if os.path.lexists(self.manifest_path):
            self.manifest()  # refuses a directory that is not a sweep store
        elif not os.path.lexists(self.rows_path):
            return
        self._check_writable("discard it")
        for name in (self.MANIFEST, self.ROWS):
            try:
                os.remove(os.path.join(self.path, name))
            except FileNotFoundError:
                pass
            except OSError as err:
                raise self._error("remove", err, name) from None

    def open(self, manifest: Mapping[str, Any], header: Sequence[str], kinds: Optional[Sequence[str]] = None,
             values: Optional[Sequence[Sequence[str]]] = None, restart: bool = False) -> Dict[int, List[str]]:
        """Start or resume (holding the store's lock until :meth:`close`): check (or write) the
        manifest; return the rows that need no new run, by run index.  ``kinds`` and ``values``: what
        each stored row is checked against (see :meth:`rows`); ``restart``: discard what the store
        holds first (under the lock)."""
        self._make_directory()
        self._take_lock()
        try:
            self._remove_stale_parts()
            if restart:
                self._discard_locked()
            old = self.manifest()
            if old is None:
                if self._has_rows():
                    raise SpecError(f"store {self.path}: {self.ROWS} holds runs but there is no "
                                    f"{self.MANIFEST}; use another directory")
                self._check_writable("start a sweep in it")
                # the manifest first: a kill before rows.csv exists leaves a store that resumes
                self._write(self.MANIFEST, json.dumps(dict(manifest), indent=1, default=repr) + "\n")
            else:
                if old.get("flexarm") != manifest["flexarm"]:
                    raise SpecError(f"store {self.path} holds another flexarm version ({old.get('flexarm')} "
                                    f"there, {manifest['flexarm']} here): resume with the same version, or "
                                    "start over (--restart, or restart=True), or use another directory")
                if old.get("spec_hash") != manifest["spec_hash"]:
                    found = _differences(old, manifest) or [
                        f"its {', '.join(map(str, old.get('parameters', [])))} sweep of {old.get('n')} runs has "
                        f"hash {str(old.get('spec_hash'))[:12]}, this one {str(manifest['spec_hash'])[:12]}"]
                    raise SpecError(f"store {self.path} holds another sweep ({'; '.join(found)}): resume with "
                                    "the same specification, or start over (--restart, or restart=True), or use "
                                    "another directory")
            if not self._has_rows():
                if self.read_only is None:
                    self._write(self.ROWS, _csv_line(header))
                elif not os.path.exists(self.rows_path):
                    return {}
            rows = self.rows(header, int(manifest["n"]), kinds, values)
        except BaseException:
            self.close()
            raise
        return {i: r for i, r in rows.items() if r[header.index("status")] not in self.RETRY}

    def _remove_stale_parts(self) -> None:
        """Remove the temporary files of writes that a kill interrupted (only under the lock: no other
        sweep writes this store)."""
        if self.read_only is not None:
            return
        try:
            names = os.listdir(self.path)
        except OSError as err:
            raise self._error("list", err) from None
        for name in names:
            if name.startswith((self.MANIFEST + ".", self.ROWS + ".")) and name.endswith(".part"):
                try:
                    os.remove(os.path.join(self.path, name))
                except OSError:
                    pass  # not ours to insist on: it is never read

    def _write(self, name: str, text: str) -> None:
        try:
            _write_atomic(os.path.join(self.path, name), text)
        except OSError as err:
            raise self._error("write", err, name) from None

    def _has_rows(self) -> bool:
        """Whether rows.csv exists with more than its header."""
        try:
            with open(self.rows_path, "rb") as fh:
                fh.readline()
                return bool(fh.readline().strip())
        except FileNotFoundError:
            return False
        except OSError as err:
            raise self._error("read", err, self.ROWS) from None

    def rows(self, header: Sequence[str], n: int, kinds: Optional[Sequence[str]] = None,
             values: Optional[Sequence[Sequence[str]]] = None) -> Dict[int, List[str]]:
        """Every stored row that is intact (the latest line of each run), by run index.

        A line cut short by a kill (the last one, without its newline) is dropped.  Every other line
        is checked: its number of cells, no NUL byte and valid UTF-8 in any cell, a run index of
        0 ... n - 1, and with ``kinds`` (one per column: "run", "value", "status", "bool", "number",
        "text") each cell against its column, the varied values against ``values[run]`` (the cells of
        that run's values), ``unstable`` against ``status``.  A damaged line is dropped (its run is
        computed again), reported as a :class:`SweepStoreWarning` and kept in :attr:`damaged`; when
        the store is held and writable, the file is rewritten without it.
        """
        try:
            with open(self.rows_path, "rb") as fh:
                data = fh.read()
        except OSError as err:
            raise self._error("read", err, self.ROWS) from None
        text = data.decode("utf-8", errors="surrogateescape")
        cut = bool(text) and not text.endswith("\n")
        if cut:  # a line cut short by a kill: drop it
            text = text[:text.rfind("\n") + 1]
        records = _records(text)
        if not records or records[0][1] != list(header):
            raise SpecError(f"store {self.path}: {self.ROWS} has another header than this sweep's; use "
                            "another directory")
        done: Dict[int, List[str]] = {}
        kept: List[str] = [records[0][2]]
        damaged: List[Tuple[int, str]] = []
        todo = records[:0:-1]  # a stack: the records after the header, first on top
        while todo:
            line, cells, raw = todo.pop()
            if not cells:
                continue  # a blank line
            why = _row_problem(cells, header, n, kinds, values)
            if why is not None and raw.count("\n") > 1:  # e.g. an unbalanced quote swallowed the lines after it
                parts = raw.splitlines(keepends=True)
                with _large_fields():
                    todo.extend((line + k, next(csv.reader([part]), []), part)
                                for k, part in reversed(list(enumerate(parts))))
                continue
            if why is None:
                i = int(cells[0])
                done[i] = cells  # a later line supersedes an earlier one (a failed run computed again)
                kept.append(raw)
                continue
            damaged.append((line, why))
            j = _run_index(cells, n)
            if j is not None:
                done.pop(j, None)  # never an earlier line instead of a damaged later one: run it again
        self.damaged = damaged
        if (damaged or cut) and self._lock_fh is not None and self.read_only is None:
            self._write(self.ROWS, "".join(kept))  # under the lock: the file holds intact lines only
        if damaged:
            shown = "; ".join(f"line {k}: {why}" for k, why in damaged[:3])
            more = f"; and {len(damaged) - 3} more" if len(damaged) > 3 else ""
            warnings.warn(SweepStoreWarning(
                f"store {self.path}: {self.ROWS} holds {len(damaged)} damaged line"
                f"{'s' if len(damaged) > 1 else ''} ({shown}{more}): "
                + (f"dropped, {'their runs are' if len(damaged) > 1 else 'its run is'} computed again"
                   if self.read_only is None else "not used (the store is read-only)")), stacklevel=2)
        return done

    def append(self, cells: Sequence[str]) -> None:
        """Append one finished run (one write, flushed: a kill loses at most this line)."""
        with self._lock:
            try:
                if self._fh is None:
                    self._fh = open(self.rows_path, "a", encoding="utf-8", newline="")
                self._fh.write(_csv_line(cells))
                self._fh.flush()
            except OSError as err:
                raise self._error(f"append run {cells[0]} to", err, self.ROWS) from None

    def close(self) -> None:
        """Close the rows file and release the lock."""
        with self._lock:
            if self._fh is not None:
                try:
                    self._fh.close()
                except OSError:
                    pass  # its lines were flushed one by one; what failed was reported then
                self._fh = None
            if self._lock_fh is not None:
                self._lock_fh.close()  # closing the file releases the flock
                self._lock_fh = None
            self._locked = False


def _records(text: str) -> List[Tuple[int, List[str], str]]:
    """The CSV records of ``text``: (first line number, cells, the record's text).  A record that the
    reader cannot parse (e.g. an unbalanced quote) gives no cells; it spans its physical lines."""
    lines = text.splitlines(keepends=True)
    out: List[Tuple[int, List[str], str]] = []
    reader = csv.reader(lines)
    start = 0
    with _large_fields():
        while start < len(lines):
            try:
                cells = next(reader)
            except StopIteration:
                break
            except csv.Error:
                cells = ["\x00"]  # damaged: it fails every check
            end = reader.line_num
            out.append((start + 1, cells, "".join(lines[start:end])))
            start = end
    return out


def _run_index(cells: Sequence[str], n: int) -> Optional[int]:
    c = cells[0] if cells else ""
    return int(c) if c.isascii() and c.isdigit() and int(c) < n else None


#: A number as :func:`_cell` writes it: an int, a float's repr, inf or nan.
_NUMBER = re.compile(r"-?(?:\d+(?:\.\d+)?(?:e[-+]\d+)?|inf|nan)")


def _is_float(cell: str) -> bool:
    return _NUMBER.fullmatch(cell) is not None


def _row_problem(cells: Sequence[str], header: Sequence[str], n: int, kinds: Optional[Sequence[str]],
                 values: Optional[Sequence[Sequence[str]]]) -> Optional[str]:
    """Why a stored row is damaged, or None when every cell is what its column holds."""
    if len(cells) != len(header):
        return f"{len(cells)} cells, expected {len(header)}"
    for name, cell in zip(header, cells):
        if "\x00" in cell:
            return f"a NUL byte in {name}"
        if any("\udc80" <= ch <= "\udcff" for ch in cell):
            return f"bytes that are not UTF-8 in {name}"
    i = _run_index(cells, n)
    if i is None:
        return f"run {_short(cells[0], 40)!r} is not a run of 0 ... {n - 1}"
    if kinds is None:
        return None
    k_value = 0
    for name, kind, cell in zip(header, kinds, cells):
        if kind == "value":
            expected = values[i][k_value] if values is not None else cell
            k_value += 1
            if cell != expected:
                return f"{name} = {_short(cell, 40)!r}, expected run {i}'s {_short(expected, 40)!r}"
        elif kind == "status" and cell not in STATUSES:
            return f"status = {_short(cell, 40)!r}, expected one of {', '.join(STATUSES)}"
        elif kind == "bool" and cell not in ("True", "False"):
            return f"{name} = {_short(cell, 40)!r}, expected True or False"
        elif kind == "number" and not _is_float(cell):
            return f"{name} = {_short(cell, 40)!r}, expected a number (or nan)"
    status = dict(zip(header, cells)).get("status")
    unstable = dict(zip(header, cells)).get("unstable")
    if status is not None and unstable is not None and (unstable == "True") != (status == "unstable"):
        return f"unstable = {unstable} with status = {status}"
    return None


class _large_fields:
    """csv fields of any length for this scope (a long error message or value must not make a table
    that cannot be read back)."""

    def __enter__(self) -> None:
        self.old = csv.field_size_limit()
        csv.field_size_limit(2 ** 31 - 1)

    def __exit__(self, *exc: Any) -> None:
        csv.field_size_limit(self.old)


def _csv_line(cells: Sequence[Any]) -> str:
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(list(cells))
    return buf.getvalue()


def _spec_hash(base: Config, names: Sequence[str], rows: Sequence[Sequence[Any]],
               metrics: Sequence[str], controller_hash: Optional[str] = None) -> str:
    """The identity of a sweep: its base, its varied names and every run's values, its metrics and,
    for a law of your own, the hash of its runs' laws (:func:`laws_identity`; without one the hash
    is what it was before laws were recorded, so those stores still resume)."""
    what: Dict[str, Any] = {"base": base.to_toml(), "names": list(names),
                            "rows": [[type(v).__name__, _cell(v)] for row in rows for v in row],
                            "metrics": list(metrics)}
    if controller_hash is not None:
        what["controller"] = controller_hash
    text = json.dumps(what, sort_keys=True)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()
