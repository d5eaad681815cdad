"""What a sweep gives and keeps: :class:`SweepTable` (one row per run; CSV, pandas, xarray) and
:class:`SweepStore`, the directory of a resumable sweep (``store=DIR``), whose identity is the hash of
the base configuration's TOML, the varied names and values and the metrics (docs/sweeps.md).
"""
from __future__ import annotations

import csv
import difflib
import hashlib
import io
import json
import math
import os
import socket
import threading
from typing import Any, Dict, List, Mapping, Optional, Sequence, Union

import numpy as np

from ..analysis.summary import jsonable
from .sweep_spec import STATUS_COLUMNS, SpecError, _is_number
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


def _write_atomic(path: str, text: str) -> None:
    tmp = f"{path}.{os.getpid()}.{threading.get_ident()}.part"
    with open(tmp, "w", encoding="utf-8", newline="") as fh:
        fh.write(text)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


class SweepStore:
    """A directory that holds a sweep while it runs, so that a rerun computes only what is missing.

    ``manifest.json``: what the sweep is (its hash, over the base configuration, the varied
    names, every run's values and the metrics), the flexarm version, the seed, the varied names and
    the metrics; ``rows.csv``: a header, then one line per finished run, appended (and flushed) as
    each run finishes, in completion order; a later line for a run supersedes an earlier one.  A
    line cut short by a kill is dropped when the store is opened again, and rows whose status is
    ``"failed"`` (an exception, a lost task) are computed again; invalid, refused and unstable rows
    are results and are kept.  One sweep at a time uses a store (a lock file, ``.lock``).  Opening
    a store that holds another sweep, or one made by another flexarm version, raises
    :class:`SpecError`.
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
        if os.path.exists(self.path) and not os.path.isdir(self.path):
            raise SpecError(f"store = {self.path!r} is a file: expected a directory (it is created "
                            "if missing)")
        self._fh: Any = None
        self._lock_fh: Any = None
        self._lock = threading.Lock()

    @property
    def manifest_path(self) -> str:
        return os.path.join(self.path, self.MANIFEST)

    @property
    def rows_path(self) -> str:
        return os.path.join(self.path, self.ROWS)

    def manifest(self) -> Optional[Dict[str, Any]]:
        """The stored manifest, or None for a new (or empty) directory."""
        if not os.path.exists(self.manifest_path):
            return None
        try:
            with open(self.manifest_path, "r", encoding="utf-8") as fh:
                data = json.load(fh)
        except (OSError, ValueError) as err:
            raise SpecError(f"store {self.path}: cannot read {self.MANIFEST} ({err}): not a sweep "
                            "store, or a damaged one; use another directory") from None
        if not isinstance(data, dict) or data.get("format") != self.FORMAT:
            raise SpecError(f"store {self.path}: {self.MANIFEST} is not a flexarm sweep manifest; use "
                            "another directory")
        return data

    def _take_lock(self) -> None:
        try:
            import fcntl
        except ImportError:  # pragma: no cover - not POSIX: no lock
            return
        fh = open(os.path.join(self.path, self.LOCK), "a+", encoding="utf-8")
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            fh.seek(0)
            who = fh.read().strip() or "another process"
            fh.close()
            raise SpecError(f"store {self.path} is in use by another sweep ({who}): wait for it to "
                            "finish, or use another directory") from None
        fh.seek(0)
        fh.truncate()
        fh.write(f"pid {os.getpid()} on {socket.gethostname()}\n")
        fh.flush()
        self._lock_fh = fh

    def open(self, manifest: Mapping[str, Any], header: Sequence[str]) -> Dict[int, List[str]]:
        """Start or resume (holding the store's lock until :meth:`close`): check (or write) the
        manifest; return the rows that need no new run, by run index."""
        os.makedirs(self.path, exist_ok=True)
        self._take_lock()
        try:
            old = self.manifest()
            if old is None:
                if self._has_rows():
                    raise SpecError(f"store {self.path}: {self.ROWS} holds runs but there is no "
                                    f"{self.MANIFEST}; use another directory")
                # the manifest first: a kill before rows.csv exists leaves a store that resumes
                _write_atomic(self.manifest_path, json.dumps(dict(manifest), indent=1, default=repr) + "\n")
            else:
                for key, what in (("flexarm", "flexarm version"), ("spec_hash", "sweep")):
                    if old.get(key) != manifest[key]:
                        detail = (f"{old.get(key)} there, {manifest[key]} here" if key == "flexarm"
                                  else f"its {', '.join(map(str, old.get('parameters', [])))} sweep of "
                                       f"{old.get('n')} runs has hash {str(old.get(key))[:12]}, this one "
                                       f"{manifest[key][:12]}")
                        raise SpecError(f"store {self.path} holds another {what} ({detail}): resume with "
                                        "the same specification, or use another directory")
            if not self._has_rows():
                _write_atomic(self.rows_path, _csv_line(header))
            rows = self.rows(header, int(manifest["n"]))
        except BaseException:
            self.close()
            raise
        return {i: r for i, r in rows.items() if r[header.index("status")] not in self.RETRY}

    def _has_rows(self) -> bool:
        """Whether rows.csv exists with more than its header."""
        try:
            with open(self.rows_path, "r", encoding="utf-8", newline="") as fh:
                fh.readline()
                return bool(fh.readline().strip())
        except FileNotFoundError:
            return False

    def rows(self, header: Sequence[str], n: int) -> Dict[int, List[str]]:
        """Every stored row (the latest line of each run), by run index."""
        with open(self.rows_path, "r", encoding="utf-8", newline="") as fh:
            text = fh.read()
        if text and not text.endswith("\n"):  # a line cut short by a kill: drop it
            keep = text.rfind("\n") + 1
            with open(self.rows_path, "r+", encoding="utf-8", newline="") as fh:
                fh.truncate(len(text[:keep].encode("utf-8")))
            text = text[:keep]
        with _large_fields():
            lines = [cells for cells in csv.reader(io.StringIO(text)) if cells]
        if not lines or lines[0] != list(header):
            raise SpecError(f"store {self.path}: {self.ROWS} has another header than this sweep's; use "
                            "another directory")
        done: Dict[int, List[str]] = {}
        for k, cells in enumerate(lines[1:], start=2):
            try:
                i = int(cells[0]) if cells[0].isascii() and cells[0].isdigit() else -1
            except ValueError:
                i = -1
            if len(cells) != len(header) or not 0 <= i < n:
                raise SpecError(f"store {self.path}: {self.ROWS}, line {k} is damaged ({len(cells)} cells, "
                                f"expected {len(header)}, run {cells[0]!r} of 0 ... {n - 1}); use another "
                                "directory")
            done[i] = cells  # a later line supersedes an earlier one (a failed run computed again)
        return done

    def append(self, cells: Sequence[str]) -> None:
        """Append one finished run (one write, flushed: a kill loses at most this line)."""
        with self._lock:
            if self._fh is None:
                self._fh = open(self.rows_path, "a", encoding="utf-8", newline="")
            self._fh.write(_csv_line(cells))
            self._fh.flush()

    def close(self) -> None:
        """Close the rows file and release the lock."""
        with self._lock:
            if self._fh is not None:
                self._fh.close()
                self._fh = None
            if self._lock_fh is not None:
                self._lock_fh.close()  # closing the file releases the flock
                self._lock_fh = None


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
               metrics: Sequence[str]) -> str:
    text = json.dumps({"base": base.to_toml(), "names": list(names),
                       "rows": [[type(v).__name__, _cell(v)] for row in rows for v in row],
                       "metrics": list(metrics)},
                      sort_keys=True)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


