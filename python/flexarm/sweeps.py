"""`flexarm.sweeps`: parameter grids and Monte Carlo samples over any configuration fields.

A sweep varies scalar fields of a base configuration, named by their dotted names
(``"plant.mt"``, ``"controller.k5"``, ``"time.integrator"``), runs every resulting configuration and
returns a :class:`SweepTable` of summary metrics, one row per run::

    import flexarm
    base = flexarm.paper_config().replace(**{"time.duration": 5.0})
    table = flexarm.sweep(base, grid={"plant.mt": [1.5, 2.0, 2.5], "controller.k5": [5, 10, 20]})
    table = flexarm.sweep(base, samples={"plant.mt": ("uniform", 1.5, 2.5),
                                         "plant.m2": ("normal", 0.65, 0.03)}, n=200, seed=1)
    table["settling_time_theta2"], table.columns, table.to_csv("mt.csv")

* ``grid``: dotted name -> list of values; the runs are the Cartesian product, in the order given
  with the last name varying fastest.
* ``samples``: dotted name -> ``("uniform", lo, hi)``, ``("normal", mu, sd)`` or an explicit list of
  ``n`` values; ``n`` runs, drawn with ``numpy.random.default_rng(seed)`` name by name in the order
  given (the same seed gives the same table).  ``seed=None`` draws a seed, kept in
  ``table.meta["seed"]``.

The table's columns are ``run``, the varied fields, ``status``, ``unstable``, the metrics (default
:data:`DEFAULT_METRICS`; any key of :func:`flexarm.summary.summarize`), ``failure_time`` and
``error``.  A point that gives no result is a row that says why (``status`` "invalid", "refused",
"unstable" or "failed", NaN metrics, the message in ``error``; see :func:`sweep`), and the other
rows are kept.  A bad specification raises before any run starts: an unknown field
(:class:`SpecError`, a :class:`flexarm.ConfigError`, with the closest valid name), an empty grid,
a bad distribution.  ``store=DIR`` keeps every finished run on disk, so that the same call after an
interruption computes only what is missing (:class:`SweepStore`; docs/sweeps.md).

With ``client=None`` the runs use :func:`flexarm.run_batch` on this machine (``workers`` threads).
With a ``dask.distributed.Client`` they are split into chunks of ``chunk_size`` runs, each chunk a
Dask task that runs :func:`flexarm.run_batch` on its worker (``workers`` threads per task, default 1:
Dask's own threads run tasks side by side) and returns only the metric rows.  The configurations
are built the same way in both cases, so the tables are identical.  Dask is optional
(``pip install "dask[distributed]"``); it is imported only when a client is given.

:func:`load_spec` reads the TOML specification of ``flexarm sweep SPEC.toml`` (format in its
docstring).  This module is ``flexarm.sweeps``; ``flexarm.sweep`` is its function :func:`sweep`.
"""
from __future__ import annotations

import csv
import dataclasses
import difflib
import hashlib
import io
import itertools
import json
import math
import numbers
import os
import socket
import threading
import time
from typing import Any, Callable, Dict, Iterable, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from .batch import one_line
from .summary import jsonable
from .config import (SECTIONS, Choice, Config, ConfigError, Integer, Real, comparison_config, field_info,
                     paper_config)

__all__ = ["sweep", "SweepTable", "SweepStore", "SpecError", "SweepError", "load_spec", "DEFAULT_METRICS",
           "DISTRIBUTIONS", "STATUSES", "known_metrics"]

#: Metrics of a table when none are asked for: settling times, final errors, peak and residual tip
#: deflections, the time after which â tracks a (see :func:`flexarm.summary.summarize`).
DEFAULT_METRICS: Tuple[str, ...] = (
    "settling_time_theta1", "settling_time_theta2",
    "final_error_theta1", "final_error_theta2",
    "peak_tip_deflection_1", "peak_tip_deflection_2",
    "residual_tip_deflection_1", "residual_tip_deflection_2",
    "a_hat_tracking_time",
)
#: Distributions of a Monte Carlo sample: ("uniform", lo, hi), ("normal", mu, sd).
DISTRIBUTIONS: Tuple[str, ...] = ("uniform", "normal")
#: Columns every table has besides the run index, the varied fields and the metrics.
STATUS_COLUMNS: Tuple[str, ...] = ("status", "unstable", "failure_time", "error")
#: Values of the ``status`` column: a result, or why there is none (see :func:`sweep`).
STATUSES: Tuple[str, ...] = ("ok", "invalid", "refused", "unstable", "failed")
#: Top-level keys of a specification file.
SPEC_KEYS: Tuple[str, ...] = ("base", "n", "seed", "metrics", "chunk_size", "config", "grid",
                              "samples")
#: Most runs of a Dask chunk chosen automatically.
MAX_AUTO_CHUNK = 64
#: Most runs of one sweep (every configuration is built and validated before the runs start, about
#: 3.4 KB each): a larger study is several sweeps.
MAX_RUNS = 1_000_000


class SpecError(ConfigError):
    """An invalid sweep specification (grid, samples, metrics, spec file); a :class:`ConfigError`."""


# ---------------------------------------------------------------------------------------------
# the table


def _is_number(v: Any) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_))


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
        from .summary import unit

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
# the specification


def _flatten(table: Mapping[str, Any], prefix: str = "") -> Dict[str, Any]:
    """Nested tables to dotted names: {"plant": {"mt": v}} -> {"plant.mt": v}."""
    out: Dict[str, Any] = {}
    for key, value in table.items():
        name = f"{prefix}{key}"
        items = _flatten(value, name + ".") if isinstance(value, Mapping) else {name: value}
        for k, v in items.items():
            if k in out:
                raise SpecError(f"{k} is given twice (as a dotted name and in a sub-table): give it once", k)
            out[k] = v
    return out


def _field(name: str, where: str) -> Tuple[Any, Any, str]:
    """(constraint, default, doc) of a scalar field, or a :class:`SpecError` naming it."""
    try:
        field_info(name)
    except ConfigError as err:
        raise SpecError(f"{where}: {err}", err.field) from None
    section, _, key = name.partition(".")
    f = {f.name: f for f in dataclasses.fields(SECTIONS[section])}[key]
    constraint = f.metadata["constraint"]
    if not isinstance(constraint, (Real, Integer, Choice)):
        raise SpecError(f"{where}: {name} is a list-valued field ({constraint.describe(key)}): a "
                        "sweep varies scalar fields (numbers or strings) only", name)
    return constraint, f.default, f.metadata["doc"]


def _validate(name: str, value: Any, where: str, strict: bool = True) -> Tuple[Any, Optional[str]]:
    """(``value`` normalised by the field's own constraint, None), or with ``strict`` a
    :class:`SpecError`, else (``value`` as given, the reason it is not valid)."""
    constraint, _, doc = _field(name, where)
    key = name.partition(".")[2]
    try:
        return constraint.validate(name, key, value, doc), None
    except ConfigError as err:
        if strict:
            raise SpecError(f"{where}: {err}", name) from None
        return value, f"ConfigError: {one_line(err)}"


def _rows_with_reasons(names: Sequence[str], rows: Iterable[Sequence[Tuple[Any, Optional[str]]]]
                       ) -> Tuple[List[Tuple[Any, ...]], Dict[int, str]]:
    """Rows of (value, reason) pairs -> rows of values, and the first reason of each invalid row."""
    out, invalid = [], {}
    for i, row in enumerate(rows):
        out.append(tuple(v for v, _ in row))
        reasons = [r for _, r in row if r is not None]
        if reasons:
            invalid[i] = reasons[0]
    return out, invalid


def _value_list(name: str, values: Any, where: str) -> List[Any]:
    if isinstance(values, (str, bytes, Mapping)) or not isinstance(values, Iterable):
        raise SpecError(f"{where}: {name} = {values!r} is not a list: expected a non-empty list of "
                        "values", name)
    if isinstance(values, np.ndarray) and values.ndim != 1:
        raise SpecError(f"{where}: {name} has shape {values.shape}: expected a 1-D list of values",
                        name)
    items = list(values)
    if not items:
        raise SpecError(f"{where}: {name} is an empty list: expected at least one value", name)
    return items


def _parameters(spec: Any, what: str) -> Dict[str, Any]:
    if not isinstance(spec, Mapping):
        raise SpecError(f"{what} = {spec!r} has the wrong type ({type(spec).__name__}): expected a "
                        "mapping of dotted field names (e.g. 'plant.mt') to values")
    flat = _flatten(spec)
    if not flat:
        raise SpecError(f"the {what} is empty: expected at least one dotted field name "
                        "(e.g. 'plant.mt') with its values")
    for name in flat:
        _field(name, what)
    return flat


def _grid_rows(grid: Mapping[str, Any], strict: bool = True
               ) -> Tuple[List[str], List[Tuple[Any, ...]], Dict[int, str]]:
    flat = _parameters(grid, "grid")
    names, axes = list(flat), []
    lists = {name: _value_list(name, values, "grid") for name, values in flat.items()}
    total = math.prod(len(v) for v in lists.values())
    if total > MAX_RUNS:
        raise SpecError(f"the grid has {total} runs ({' x '.join(str(len(v)) for v in lists.values())}): "
                        f"expected at most {MAX_RUNS} runs per sweep; split it into several sweeps")
    for name, items in lists.items():
        axes.append([_validate(name, v, f"grid: value {j + 1} of {len(items)} for {name}", strict)
                     for j, v in enumerate(items)])
    rows, invalid = _rows_with_reasons(names, itertools.product(*axes))
    return names, rows, invalid


def _distribution(name: str, spec: Any) -> Optional[Tuple[str, float, float]]:
    """(kind, p1, p2) if ``spec`` names a distribution, None for an explicit list of values."""
    if not isinstance(spec, (list, tuple)) or not spec or not isinstance(spec[0], str):
        return None
    constraint, _, _ = _field(name, "samples")
    kind = spec[0]
    if isinstance(constraint, (Choice, Integer)):
        if kind in DISTRIBUTIONS:
            what = "strings" if isinstance(constraint, Choice) else "integers"
            raise SpecError(f"samples: {name} takes {what} ({constraint.describe(name)}): a "
                            f"{kind!r} distribution needs a real-valued field; give an explicit list of "
                            "n values", name)
        return None
    if kind not in DISTRIBUTIONS:
        close = difflib.get_close_matches(kind.lower(), DISTRIBUTIONS, n=1, cutoff=0.5)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise SpecError(f"samples: {name} = {list(spec)!r}: unknown distribution {kind!r}{hint}; "
                        "expected ('uniform', lo, hi), ('normal', mu, sd) or a list of n values",
                        name)
    shape = "('uniform', lo, hi)" if kind == "uniform" else "('normal', mu, sd)"
    def finite(v: Any) -> bool:
        try:
            return _is_number(v) and math.isfinite(float(v))
        except OverflowError:
            return False

    if len(spec) != 3 or not all(finite(v) for v in spec[1:]):
        raise SpecError(f"samples: {name} = {list(spec)!r}: expected {shape} with two finite "
                        "numbers (finite as floats)", name)
    try:
        p1, p2 = float(spec[1]), float(spec[2])
    except OverflowError:
        p1 = p2 = math.inf
    if not (math.isfinite(p1) and math.isfinite(p2) and math.isfinite(p2 - p1)):
        raise SpecError(f"samples: {name} = {list(spec)!r}: expected {shape} with two finite "
                        "numbers whose difference is finite too", name)
    if kind == "uniform" and not p1 < p2:
        raise SpecError(f"samples: {name} = {list(spec)!r}: expected ('uniform', lo, hi) with "
                        "lo < hi", name)
    if kind == "normal" and not p2 > 0:
        raise SpecError(f"samples: {name} = {list(spec)!r}: expected ('normal', mu, sd) with "
                        "sd > 0", name)
    return kind, p1, p2


def _check_count(value: Any, what: str, allow_none: bool = True) -> Optional[int]:
    if value is None and allow_none:
        return None
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise SpecError(f"{what} = {value!r} has the wrong type ({type(value).__name__}): expected "
                        f"an int >= 1")
    if value < 1:
        raise SpecError(f"{what} = {value} is out of range: expected {what} >= 1")
    return int(value)


def _sample_rows(samples: Mapping[str, Any], n: Optional[int], seed: Optional[int], strict: bool = True
                 ) -> Tuple[List[str], List[Tuple[Any, ...]], int, Dict[int, str]]:
    flat = _parameters(samples, "samples")
    n = _check_count(n, "n")
    if n is not None and n > MAX_RUNS:
        raise SpecError(f"n = {n} is out of range: expected n <= {MAX_RUNS} runs per sweep; split it into "
                        "several sweeps (each with its own seed)")
    if seed is not None and (isinstance(seed, (bool, np.bool_)) or
                             not isinstance(seed, (int, np.integer)) or seed < 0):
        raise SpecError(f"seed = {seed!r} is not a valid seed: expected an int >= 0, or None")
    kinds = {name: _distribution(name, spec) for name, spec in flat.items()}
    lists = {name: _value_list(name, spec, "samples")
             for name, spec in flat.items() if kinds[name] is None}
    lengths = {len(v) for v in lists.values()}
    if n is None:
        if not lists:
            raise SpecError("samples: n is missing: expected the number of runs n >= 1 "
                            "(e.g. sweep(..., samples=..., n=100))")
        if len(lengths) != 1:
            raise SpecError("samples: the explicit lists have different lengths "
                            f"({', '.join(f'{k}: {len(v)}' for k, v in lists.items())}): expected n "
                            "values in each")
        n = lengths.pop()
    for name, values in lists.items():
        if len(values) != n:
            raise SpecError(f"samples: {name} lists {len(values)} values: expected n = {n} "
                            "(one per run)", name)
    if n > MAX_RUNS:
        raise SpecError(f"samples: {n} runs: expected at most {MAX_RUNS} runs per sweep; split it into several "
                        "sweeps")
    if seed is None:
        seed = int(np.random.SeedSequence().entropy)  # type: ignore[arg-type]
    rng = np.random.default_rng(int(seed))
    columns = []
    for name in flat:
        kind = kinds[name]
        if kind is None:
            raw: Iterable[Any] = lists[name]
            where = "samples: value {j} of {n} for {name}"
        elif kind[0] == "uniform":
            raw = rng.uniform(kind[1], kind[2], n).tolist()
            where = "samples: draw {j} of {n} for {name}"
        else:
            raw = rng.normal(kind[1], kind[2], n).tolist()
            where = "samples: draw {j} of {n} for {name} (hint: a narrower or 'uniform' distribution)"
        columns.append([_validate(name, v, where.format(j=j + 1, n=n, name=name), strict)
                        for j, v in enumerate(raw)])
    rows, invalid = _rows_with_reasons(list(flat), zip(*columns))
    return list(flat), rows, int(seed), invalid


def known_metrics() -> List[str]:
    """Every key :func:`flexarm.summary.summarize` can return (metrics and run diagnostics)."""
    from .results import Results
    from .summary import DIAGNOSTIC_KEYS, summarize

    cfg = paper_config()
    z = np.zeros
    res = Results(t=np.array([0.0, 1.0]), theta=z((2, 2)), dtheta=z((2, 2)), x1=z(cfg.N1 + 1),
                  x2=z(cfg.N2 + 1), u1=z((2, cfg.N1 + 1)), u2=z((2, cfg.N2 + 1)), tip=z((2, 2)),
                  tip_velocity=z((2, 2)), tau=z((2, 2)), f=z((2, 2)), a=np.ones(2),
                  a_hat=np.ones(2), W=z((2, cfg.K)), b=z((2, 2)), V=z(2), config=cfg)
    names = list(summarize(res))
    return names + [k for k in DIAGNOSTIC_KEYS if k not in names]


def _metrics(metrics: Optional[Sequence[str]]) -> List[str]:
    if metrics is None:
        return list(DEFAULT_METRICS)
    if isinstance(metrics, str) or not isinstance(metrics, Iterable):
        raise SpecError(f"metrics = {metrics!r} has the wrong type ({type(metrics).__name__}): "
                        "expected a list of metric names, e.g. ['settling_time_theta1']")
    known = known_metrics()
    out: List[str] = []
    for m in metrics:
        if m in STATUS_COLUMNS:
            continue  # always there
        if not isinstance(m, str) or m not in known:
            close = difflib.get_close_matches(str(m), known, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else \
                f"; known metrics are {', '.join(known)}"
            raise SpecError(f"metrics: unknown metric {m!r}{hint}")
        if m not in out:
            out.append(m)
    if not out:
        raise SpecError("metrics is empty: expected at least one metric name, e.g. "
                        "'settling_time_theta1'")
    return out


# ---------------------------------------------------------------------------------------------
# running


def _build(base: Config, names: Sequence[str], row: Sequence[Any]) -> Config:
    return base.replace(**dict(zip(names, row)))


def _describe_row(names: Sequence[str], row: Sequence[Any]) -> str:
    return ", ".join(f"{k} = {v!r}" for k, v in zip(names, row))


class _Reducer:
    """Keeps the metrics and the status columns of a summary entry, as one tuple: the metrics (in
    order), then status, unstable, failure_time, error."""

    def __init__(self, metrics: Sequence[str]) -> None:
        self.metrics = tuple(metrics)

    def __call__(self, entry: Mapping[str, Any]) -> Tuple[Any, ...]:
        status = entry.get("status") or ("unstable" if entry.get("unstable") else "ok")
        if status != "ok":
            return ((None,) * len(self.metrics)
                    + (status, status == "unstable", float(entry.get("failure_time", math.nan)),
                       one_line(entry.get("error", ""))))
        return tuple(entry.get(m) for m in self.metrics) + ("ok", False, math.nan, "")


def run_chunk(base: Mapping[str, Any], names: Sequence[str], rows: Sequence[Sequence[Any]],
              checked: Sequence[bool], metrics: Sequence[str],
              workers: int = 1, limits: Optional[Sequence[Optional[float]]] = None) -> List[Tuple[Any, ...]]:
    """One Dask task: build the chunk's configurations from ``base`` (a dict), run them with
    :func:`flexarm.run_batch`'s pool and return a tuple of metric values and status per run (a run
    that raises becomes a "failed" row; the other runs of the chunk go on)."""
    from .batch import execute

    cfg = Config.from_dict(base)
    configs = [_build(cfg, names, row) for row in rows]
    return execute(configs, checked, workers, "summary", None, reduce=_Reducer(metrics), limits=limits,
                   catch=True)


def _chunk_size(chunk_size: Optional[int], n: int, threads: int) -> int:
    if chunk_size is not None:
        return _check_count(chunk_size, "chunk_size", allow_none=False)  # type: ignore[return-value]
    return max(1, min(MAX_AUTO_CHUNK, math.ceil(n / (4 * max(1, threads)))))


def _run_dask(client: Any, base: Config, names: List[str], rows: List[Tuple[Any, ...]],
              checked: List[bool], metrics: List[str], threads: int,
              chunk_size: Optional[int], hook: Any,
              limits: Optional[List[Optional[float]]] = None,
              on_entry: Optional[Callable[[int, Any], None]] = None) -> Tuple[List[Any], int]:
    try:
        import dask.distributed as dd
    except ImportError as err:  # pragma: no cover - depends on the environment
        raise ImportError("sweep(client=...) needs dask.distributed: pip install "
                          "\"dask[distributed]\" (or flexarm[dask])") from err
    if not isinstance(client, dd.Client):
        raise TypeError(f"client has the wrong type ({type(client).__name__}): expected a "
                        "dask.distributed.Client, or None to run on this machine")
    cluster_threads = sum(client.nthreads().values()) or 1
    size = _chunk_size(chunk_size, len(rows), cluster_threads)
    out: List[Any] = [None] * len(rows)
    if not rows:
        return out, size
    base_dict = base.to_dict()
    futures, starts = [], {}
    for start in range(0, len(rows), size):
        future = client.submit(run_chunk, base_dict, names, rows[start:start + size],
                               checked[start:start + size], metrics, threads,
                               None if limits is None else limits[start:start + size], pure=False)
        futures.append(future)
        starts[future.key] = start
    reducer = _Reducer(metrics)
    done = 0
    try:
        for future in dd.as_completed(futures):
            start = starts[future.key]
            count = min(size, len(rows) - start)
            try:
                part = future.result()
            except Exception as err:  # a lost chunk (e.g. its worker died too often): its rows fail
                from .batch import error_entry

                part = [reducer(error_entry("failed", err))] * count
            out[start:start + len(part)] = part
            if on_entry is not None:
                for k, entry in enumerate(part):
                    on_entry(start + k, entry)
            done += len(part)
            if hook is not None:
                hook(done / len(rows))
    except BaseException:
        client.cancel(futures)
        close = getattr(hook, "close", None)
        if callable(close):
            close()
        raise
    return out, size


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


class SweepError(RuntimeError):
    """``sweep(..., strict=True)``: some runs did not give a result.  ``table`` holds every row."""

    def __init__(self, message: str, table: "SweepTable") -> None:
        super().__init__(message)
        self.table = table


def _status_counts(status: Sequence[str]) -> Dict[str, int]:
    return {s: int(sum(1 for v in status if v == s)) for s in STATUSES if any(v == s for v in status)}


def sweep(base_config: Optional[Config] = None, grid: Optional[Mapping[str, Any]] = None,
          samples: Optional[Mapping[str, Any]] = None, metrics: Optional[Sequence[str]] = None,
          client: Any = None, workers: Optional[int] = None, seed: Optional[int] = None,
          chunk_size: Optional[int] = None, n: Optional[int] = None,
          progress: Any = False, controller: Any = None, strict: bool = False,
          store: Union[str, "os.PathLike[str]", None] = None) -> SweepTable:
    """Run a parameter grid or Monte Carlo samples over ``base_config``; a :class:`SweepTable`.

    Parameters
    ----------
    base_config : Config, optional
        What every run starts from (default :func:`flexarm.paper_config`).
    grid : mapping, optional
        Dotted field name -> list of values; the runs are their Cartesian product.
    samples : mapping, optional
        Dotted field name -> ``("uniform", lo, hi)``, ``("normal", mu, sd)`` or a list of ``n``
        values; give exactly one of ``grid`` and ``samples``.
    n, seed : int, optional
        Number of Monte Carlo runs (default: the length of the explicit lists) and the seed of
        ``numpy.random.default_rng`` (default: drawn, then kept in ``table.meta["seed"]``; with a
        ``store`` that already holds this sweep, its seed).
    metrics : list of str, optional
        Keys of :func:`flexarm.summary.summarize` (default :data:`DEFAULT_METRICS`).
    client : dask.distributed.Client, optional
        Run chunks of ``chunk_size`` runs as Dask tasks on that cluster; None: on this machine.
    workers : int, optional
        Threads: for the local run (default ``os.cpu_count()``), or per Dask task (default 1).
    chunk_size : int, optional
        Runs per Dask task (default: about 4 tasks per cluster thread, at most 64 runs).
    progress : bool or callable
        ``True`` draws a bar on stderr; a callable is called with the fraction done.
    controller : Controller or callable, optional
        A law of your own for every run, as for :func:`flexarm.run_batch`: one
        :class:`~flexarm.controllers.Controller` shared by all runs, or a callable
        ``cfg -> Controller`` called once per run before any run starts.  Compiled laws
        (:class:`~flexarm.controllers.CompiledController`) run in parallel threads.  Local runs only
        (not with ``client``).  A store does not record which law ran.
    strict : bool
        False (default): every run that gives no result is a row (see ``status`` below) and the
        others are kept.  True: a value or a combination that is not a valid configuration raises
        :class:`SpecError`, and a run the simulator refuses raises ``ValueError``, before any run
        starts; a run that is unstable or fails raises :class:`SweepError` after the others have
        run (the whole table in ``err.table``).
    store : path, optional
        A directory (:class:`SweepStore`) that receives every run as it finishes; rerunning the same
        sweep with the same store runs only the runs it does not hold yet and returns the whole
        table (``table.meta["resumed"]`` counts the runs found there).

    The column ``status`` of each row is ``"ok"``, ``"invalid"`` (its values make no valid
    configuration; ``error`` says why), ``"refused"`` (the simulator refuses it, e.g. an explicit
    ``time.dt`` above the stability limit), ``"unstable"`` (it blew up or Newton failed while
    running; ``failure_time`` says when) or ``"failed"`` (any other exception while running).
    A bad specification (an unknown field, an empty grid, a bad distribution, ...) raises
    :class:`SpecError` before any run.
    """
    from .batch import (check_controllers, check_steps, check_steps_with, check_workers, execute,
                        explicit_limits, make_progress)

    base = paper_config() if base_config is None else base_config
    if not isinstance(base, Config):
        raise TypeError(f"base_config has the wrong type ({type(base).__name__}): expected a "
                        "flexarm.Config")
    if (grid is None) == (samples is None):
        raise SpecError("expected exactly one of grid (a parameter grid) and samples (Monte Carlo "
                        "samples), got " + ("both" if grid is not None else "neither"))
    if not isinstance(strict, (bool, np.bool_)):
        raise TypeError(f"strict = {strict!r} has the wrong type ({type(strict).__name__}): expected "
                        "True or False")
    the_store = SweepStore(store) if store is not None else None
    if grid is not None:
        if n is not None or seed is not None:
            raise SpecError("n and seed are for Monte Carlo samples, not for a grid (the grid's "
                            "runs are every combination of its values)")
        names, rows, invalid = _grid_rows(grid, strict)
        kind, used_seed = "grid", None
    else:
        if seed is None and the_store is not None:  # resume a sweep whose seed was drawn
            old = the_store.manifest()
            if old is not None and old.get("kind") == "samples" and isinstance(old.get("seed"), int):
                seed = old["seed"]
        names, rows, used_seed, invalid = _sample_rows(samples, n, seed, strict)  # type: ignore[arg-type]
        kind = "samples"
    metric_names = _metrics(metrics)
    threads = check_workers(workers) if (workers is not None or client is None) else 1
    if chunk_size is not None:
        _check_count(chunk_size, "chunk_size", allow_none=False)
    if controller is not None and client is not None:
        raise TypeError("controller= runs the sweep on this machine's threads; it cannot be combined "
                        "with client= (a Dask cluster)")

    # every configuration is built (and so validated) before any run starts; a point that fails
    # becomes its row (status, error), unless strict
    errors: Dict[int, Tuple[str, str]] = {i: ("invalid", msg) for i, msg in invalid.items()}
    configs: List[Optional[Config]] = []
    for i, row in enumerate(rows):
        if i in errors:
            configs.append(None)
            continue
        try:
            configs.append(_build(base, names, row))
        except ConfigError as err:
            if strict:
                raise SpecError(f"run {i} ({_describe_row(names, row)}): {err}", err.field) from None
            errors[i] = ("invalid", f"ConfigError: {one_line(err)}")
            configs.append(None)

    def refuse(i: int, err: Exception) -> None:
        errors[i] = ("refused", f"{type(err).__name__}: {one_line(err)}")

    on_refusal = None if strict else refuse
    controllers: Optional[List[Any]] = None
    if controller is not None:  # one law per point; a factory that fails fails its point only
        check_controllers([], controller)  # the type of `controller` itself
        controllers = []
        for i, c in enumerate(configs):
            if c is None:
                controllers.append(None)
                continue
            try:
                law = check_controllers([c], controller, label=lambda _: f"run {i} ({_describe_row(names, rows[i])})")
                controllers.append(law[0])  # type: ignore[index]
            except (TypeError, RuntimeError) as err:
                if strict:
                    raise
                errors[i] = ("failed", f"{type(err).__name__}: {one_line(err)}")
                configs[i] = None
                controllers.append(None)
    if controllers is None:
        checked = check_steps(configs, label=lambda i: f"run {i} ({_describe_row(names, rows[i])})",
                              on_refusal=on_refusal)
    else:
        checked = check_steps_with(configs, controllers, on_refusal=on_refusal)

    from .summary import TEXT_KEYS

    header = ["run", *names, *STATUS_COLUMNS[:2], *metric_names, *STATUS_COLUMNS[2:]]
    m = len(metric_names)
    missing = ["" if name in TEXT_KEYS else "nan" for name in metric_names]

    def cells(i: int, entry: Sequence[Any]) -> List[str]:
        """Run i's row as CSV cells: the one form of a row, in memory and in a store."""
        return [str(i), *(_cell(v) for v in rows[i]), _cell(entry[m]), _cell(entry[m + 1]),
                *(missing[k] if v is None else _cell(v) for k, v in enumerate(entry[:m])),
                _cell(entry[m + 2]), _cell(entry[m + 3])]

    meta: Dict[str, Any] = {"kind": kind, "parameters": list(names), "metrics": metric_names,
                            "seed": used_seed, "n": len(rows), "flexarm": _version(),
                            "spec": jsonable({kind: _flatten(grid if grid is not None else samples)}),  # type: ignore[arg-type]
                            "base": base.to_toml()}
    done: Dict[int, List[str]] = {}
    if the_store is not None:
        manifest = {"format": SweepStore.FORMAT, "flexarm": meta["flexarm"],
                    "spec_hash": _spec_hash(base, names, rows, metric_names), "kind": kind,
                    "parameters": list(names), "metrics": metric_names, "seed": used_seed,
                    "n": len(rows), "spec": meta["spec"], "base": meta["base"]}
        done = the_store.open(manifest, header)  # holds the store's lock until closed below
        meta.update(store=the_store.path, resumed=len(done))

    entries: List[Any] = [None] * len(rows)
    reducer = _Reducer(metric_names)
    start = time.perf_counter()
    try:
        for i, (status, message) in errors.items():
            entries[i] = (None,) * m + (status, False, math.nan, message)
            if the_store is not None and i not in done:
                the_store.append(cells(i, entries[i]))
        todo = [i for i in range(len(rows)) if i not in errors and i not in done]
        # the explicit limit only when asked for (not a by-product of the step check any more)
        valid_todo: List[Config] = [configs[i] for i in todo]  # type: ignore[misc]  # (not None: todo)
        limits = explicit_limits(valid_todo) if "stability_limit" in metric_names else None
        hook = make_progress(progress, len(todo), f"sweep ({kind})")

        def keep(k: int, entry: Any) -> None:
            if the_store is not None:
                the_store.append(cells(todo[k], entry))

        if client is None:
            computed = execute(valid_todo, [checked[i] for i in todo], threads, "summary",
                               hook, reduce=reducer, limits=limits,
                               controllers=None if controllers is None else [controllers[i] for i in todo],
                               catch=True, on_entry=keep)
            meta.update(backend="local", workers=threads)
        else:
            del configs  # the tasks rebuild them from the base and the rows
            computed, size = _run_dask(client, base, names, [rows[i] for i in todo],
                                       [checked[i] for i in todo], metric_names, threads, chunk_size, hook,
                                       limits, on_entry=keep)
            meta.update(backend="dask", workers=threads, chunk_size=size)
    finally:
        if the_store is not None:
            the_store.close()
    meta["wall_time"] = time.perf_counter() - start
    meta["computed"] = len(todo)
    for k, i in enumerate(todo):
        entries[i] = computed[k]

    # the table is parsed from the rows' cells, in memory or from the store: the same table whether a
    # sweep ran at once or was resumed
    if the_store is not None:
        stored = the_store.rows(header, len(rows))
        lost = [i for i in range(len(rows)) if i not in stored]
        if lost:  # pragma: no cover - every run was written above
            raise RuntimeError(f"store {the_store.path}: runs {lost[:5]} are missing after the sweep")
        body = [stored[i] for i in range(len(rows))]
    else:
        body = [cells(i, e) for i, e in enumerate(entries)]
    table = SweepTable({name: _parse_column([r[j] for r in body]) for j, name in enumerate(header)}, meta)
    table.meta["status"] = _status_counts(table["status"].tolist())
    if strict:
        bad = [i for i, s in enumerate(table["status"].tolist()) if s != "ok"]
        if bad:
            i = bad[0]
            raise SweepError(f"{len(bad)} of {len(rows)} runs gave no result "
                             f"({', '.join(f'{v} {k}' for k, v in table.meta['status'].items() if k != 'ok')}); "
                             f"first: run {i} ({_describe_row(names, rows[i])}): {table['status'][i]}: "
                             f"{table['error'][i]}", table)
    return table


def _version() -> str:
    from . import __version__

    return __version__


# ---------------------------------------------------------------------------------------------
# the specification file


def load_spec(path: Union[str, "os.PathLike[str]"]) -> Dict[str, Any]:
    """Read a sweep specification (TOML); returns the keyword arguments of :func:`sweep`.

    Format (top-level keys first, then the tables; every key but one of [grid]/[samples] optional)::

        base = "paper"        # "paper" (default), "comparison", or a configuration file (TOML,
                              # as written by `flexarm config`), relative to this file
        metrics = ["settling_time_theta1", "peak_tip_deflection_2"]  # default: DEFAULT_METRICS
        n = 200               # [samples] only: number of runs (default: length of the lists)
        seed = 1              # [samples] only: random seed (default: drawn, then reported)
        chunk_size = 16       # runs per Dask task (with --scheduler)

        [config]              # changes to the base for every run, as in a configuration file
        "time.duration" = 5.0 #   (dotted names, or sub-tables such as [config.time])

        [grid]                # EITHER every combination of these values ...
        "plant.mt" = [1.5, 2.0, 2.5]
        "controller.k5" = [5.0, 10.0, 20.0]

        [samples]             # ... OR n random draws (name by name, in this order)
        "plant.mt" = ["uniform", 1.5, 2.5]
        "plant.m2" = ["normal", 0.65, 0.03]
        "controller.kind" = ["rbf", "boundary", ...]   # or an explicit list of n values

    Names may be quoted dotted keys (``"plant.mt"``), bare dotted keys (``plant.mt``) or
    sub-tables (``[grid.plant]``).  Errors raise :class:`SpecError` prefixed with the file name.
    """
    from .config import parse_toml  # the same TOML reader as configuration files

    path = os.fspath(path)
    with open(path, "r", encoding="utf-8") as fh:
        text = fh.read()
    try:
        data = parse_toml(text)
    except ConfigError as err:
        raise SpecError(f"{path}: {err}") from None
    try:
        return _spec_kwargs(data, os.path.dirname(os.path.abspath(path)))
    except ConfigError as err:
        raise SpecError(f"{path}: {err}", err.field) from None


def _spec_kwargs(data: Mapping[str, Any], directory: str) -> Dict[str, Any]:
    for key in data:
        if key not in SPEC_KEYS:
            close = difflib.get_close_matches(key, SPEC_KEYS, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else \
                "; valid keys are " + ", ".join(SPEC_KEYS)
            raise SpecError(f"unknown key {key!r}{hint}")
    base_name = data.get("base", "paper")
    if base_name == "paper":
        base = paper_config()
    elif base_name == "comparison":
        base = comparison_config()
    elif isinstance(base_name, str):
        base_path = os.path.join(directory, base_name)
        if not os.path.isfile(base_path):
            raise SpecError(f"base = {base_name!r}: no such configuration file ({base_path}); "
                            "expected 'paper', 'comparison' or a TOML configuration file")
        base = Config.load(base_path)
    else:
        raise SpecError(f"base = {base_name!r} has the wrong type ({type(base_name).__name__}): "
                        "expected 'paper', 'comparison' or a file name")
    changes = data.get("config", {})
    if not isinstance(changes, Mapping):
        raise SpecError(f"config = {changes!r}: expected a table of changes to the base "
                        "([config] with dotted names or sub-tables)")
    if changes:
        flat = _flatten(changes)
        try:
            base = base.replace(**flat)
        except ConfigError as err:
            raise SpecError(f"[config]: {err}", err.field) from None
    kwargs: Dict[str, Any] = {"base_config": base}
    for key in ("grid", "samples"):
        if key in data:
            if not isinstance(data[key], Mapping):
                raise SpecError(f"{key} = {data[key]!r}: expected a table [{key}] of dotted field "
                                "names and their values")
            kwargs[key] = data[key]
    if "grid" not in kwargs and "samples" not in kwargs:
        raise SpecError("expected a [grid] table (parameter grid) or a [samples] table (Monte "
                        "Carlo samples), found neither")
    metrics = data.get("metrics")
    if metrics is not None:
        if not isinstance(metrics, list) or not all(isinstance(m, str) for m in metrics):
            raise SpecError(f"metrics = {metrics!r}: expected a list of metric names (strings)")
        kwargs["metrics"] = metrics
    for key in ("n", "seed", "chunk_size"):
        if key in data:
            kwargs[key] = data[key]
    return kwargs
