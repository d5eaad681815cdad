"""What a sweep is: the vocabulary of its tables, its grids and samples, its metrics and its file.

The specification of :func:`flexarm.sweep` (``grid=``, ``samples=``, ``metrics=``) turned into rows of
validated values, with the reasons for invalid ones; :func:`load_spec` reads the TOML specification of
``flexarm sweep SPEC.toml`` (format in its docstring).  Used by :mod:`flexarm.studies.sweeps` (the engine).
"""
from __future__ import annotations

import dataclasses
import difflib
import itertools
import math
import numbers
import os
import re
from typing import Any, Dict, Iterable, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from .batch import one_line
from ..config_fields import is_table_field
from ..plants import DEFAULT_PLANT, PLANTS, get_plant
from ..config import (Choice, Config, ConfigError, Integer, Real, comparison_config, field_info, paper_config,
                     sections_of)

#: The constraint of a parameter table's entry (controller.params.NAME): a finite real number.
_FINITE_REAL = Real()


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


def _is_number(v: Any) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_))


class SpecError(ConfigError):
    """An invalid sweep specification (grid, samples, metrics, spec file); a :class:`ConfigError`."""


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


def _field(name: str, where: str, kind: str = DEFAULT_PLANT) -> Tuple[Any, Any, str]:
    """(constraint, default, doc) of a scalar field of plant ``kind``'s configuration, or a
    :class:`SpecError` naming it.  An entry of a parameter table, ``controller.params.NAME``, is a real
    number (a law of your own's parameter)."""
    section, _, rest = name.partition(".")
    table, _, entry = rest.partition(".")
    if entry and section in sections_of(kind) and is_table_field(sections_of(kind)[section], table):
        if not re.match(r"[A-Za-z_][A-Za-z0-9_]*\Z", entry):
            raise SpecError(f"{where}: {name}: {entry!r} is not a valid parameter name (letters, digits and _, not "
                            "starting with a digit)", name)
        return _FINITE_REAL, 0.0, f"the parameter {entry!r} of a law of your own"
    try:
        field_info(name, kind)
    except ConfigError as err:
        raise SpecError(f"{where}: {err}", err.field) from None
    section, _, key = name.partition(".")
    f = {f.name: f for f in dataclasses.fields(sections_of(kind)[section])}[key]
    constraint = f.metadata["constraint"]
    if not isinstance(constraint, (Real, Integer, Choice)):
        raise SpecError(f"{where}: {name} is a list-valued field ({constraint.describe(key)}): a "
                        "sweep varies scalar fields (numbers or strings) only", name)
    return constraint, f.default, f.metadata["doc"]


def _validate(name: str, value: Any, where: str, strict: bool = True, kind: str = DEFAULT_PLANT
              ) -> Tuple[Any, Optional[str]]:
    """(``value`` normalised by the field's own constraint, None), or with ``strict`` a
    :class:`SpecError`, else (``value`` as given, the reason it is not valid)."""
    constraint, _, doc = _field(name, where, kind)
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


def _parameters(spec: Any, what: str, kind: str = DEFAULT_PLANT) -> Dict[str, Any]:
    if not isinstance(spec, Mapping):
        raise SpecError(f"{what} = {spec!r} has the wrong type ({type(spec).__name__}): expected a "
                        "mapping of dotted field names (e.g. 'plant.mt') to values")
    flat = _flatten(spec)
    if not flat:
        raise SpecError(f"the {what} is empty: expected at least one dotted field name "
                        "(e.g. 'plant.mt') with its values")
    for name in flat:
        _field(name, what, kind)
    return flat


def _grid_rows(grid: Mapping[str, Any], strict: bool = True, kind: str = DEFAULT_PLANT
               ) -> Tuple[List[str], List[Tuple[Any, ...]], Dict[int, str]]:
    flat = _parameters(grid, "grid", kind)
    names, axes = list(flat), []
    lists = {name: _value_list(name, values, "grid") for name, values in flat.items()}
    total = math.prod(len(v) for v in lists.values())
    if total > MAX_RUNS:
        raise SpecError(f"the grid has {total} runs ({' x '.join(str(len(v)) for v in lists.values())}): "
                        f"expected at most {MAX_RUNS} runs per sweep; split it into several sweeps")
    for name, items in lists.items():
        axes.append([_validate(name, v, f"grid: value {j + 1} of {len(items)} for {name}", strict, kind)
                     for j, v in enumerate(items)])
    rows, invalid = _rows_with_reasons(names, itertools.product(*axes))
    return names, rows, invalid


def _distribution(name: str, spec: Any, kind_of_plant: str = DEFAULT_PLANT) -> Optional[Tuple[str, float, float]]:
    """(kind, p1, p2) if ``spec`` names a distribution, None for an explicit list of values."""
    if not isinstance(spec, (list, tuple)) or not spec or not isinstance(spec[0], str):
        return None
    constraint, _, _ = _field(name, "samples", kind_of_plant)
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


def _sample_rows(samples: Mapping[str, Any], n: Optional[int], seed: Optional[int], strict: bool = True,
                 plant: str = DEFAULT_PLANT) -> Tuple[List[str], List[Tuple[Any, ...]], int, Dict[int, str]]:
    flat = _parameters(samples, "samples", plant)
    n = _check_count(n, "n")
    if n is not None and n > MAX_RUNS:
        raise SpecError(f"n = {n} is out of range: expected n <= {MAX_RUNS} runs per sweep; split it into "
                        "several sweeps (each with its own seed)")
    if seed is not None and (isinstance(seed, (bool, np.bool_)) or
                             not isinstance(seed, (int, np.integer)) or seed < 0):
        raise SpecError(f"seed = {seed!r} is not a valid seed: expected an int >= 0, or None")
    kinds = {name: _distribution(name, spec, plant) for name, spec in flat.items()}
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
        columns.append([_validate(name, v, where.format(j=j + 1, n=n, name=name), strict, plant)
                        for j, v in enumerate(raw)])
    rows, invalid = _rows_with_reasons(list(flat), zip(*columns))
    return list(flat), rows, int(seed), invalid


#: The default plant's metrics of a table when none are asked for (the two-link arm's: settling times, final
#: errors, peak and residual tip deflections, the time after which â tracks a; see
#: :func:`flexarm.summary.summarize`); every plant's are its registry entry's ``Plant.sweep_metrics`` (also here
#: as ``<KIND>_METRICS``).
DEFAULT_METRICS: Tuple[str, ...] = get_plant(DEFAULT_PLANT).sweep_metrics


def __getattr__(name: str) -> Any:
    """``<KIND>_METRICS``: a plant's default metrics by name (as earlier versions named the second plant's)."""
    for kind in PLANTS:
        if name == f"{kind.upper()}_METRICS":
            return get_plant(kind).sweep_metrics
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def known_metrics(kind: str = DEFAULT_PLANT, recorded: Optional[Sequence[str]] = None) -> List[str]:
    """Every key :func:`flexarm.summary.summarize` can return for plant ``kind`` (metrics and run
    diagnostics), or for runs that record only the fields ``recorded`` (a configuration's ``recorded``)."""
    from ..analysis.summary import DIAGNOSTIC_KEYS, summarize
    from ..results import RESULTS_CLASSES

    c = Config.from_dict({"plant": {"kind": kind}})
    one, grids = get_plant(kind).analysis.specimen(c)
    cls = RESULTS_CLASSES[kind]
    if recorded is not None:
        c = c.replace(**{"time.record": [k for k in recorded if k != "t"] or ["t"]})
        one = {k: v for k, v in one.items() if k in recorded}
    res = cls(t=np.array([0.0, 1.0]), config=c, **grids, **one)
    names = list(summarize(res))
    return names + [k for k in DIAGNOSTIC_KEYS if k not in names]


def _metrics(metrics: Optional[Sequence[str]], kind: str = DEFAULT_PLANT, base: Any = None) -> List[str]:
    """The metric columns of a sweep: ``metrics`` checked (the defaults for none), each one that runs of the
    base configuration ``base`` can give (its time.record may leave the fields of some out)."""
    kept = base.recorded if base is not None and base.time.record != ("all",) else None
    available = known_metrics(kind, kept) if kept is not None else None
    if metrics is None:
        default = list(get_plant(kind).sweep_metrics)
        if available is None:
            return default
        kept_default = [m for m in default if m in available]
        if not kept_default:
            raise SpecError(f"the base configuration's time.record = {list(base.time.record)!r} keeps none of the "
                            f"fields of the default metrics ({', '.join(default)}): name metrics it can give "
                            f"({', '.join(available)}), or record more")
        return kept_default
    if isinstance(metrics, str) or not isinstance(metrics, Iterable):
        raise SpecError(f"metrics = {metrics!r} has the wrong type ({type(metrics).__name__}): "
                        "expected a list of metric names, e.g. ['settling_time_theta1']")
    known = known_metrics(kind)
    out: List[str] = []
    for m in metrics:
        if m in STATUS_COLUMNS:
            continue  # always there
        if not isinstance(m, str) or m not in known:
            close = difflib.get_close_matches(str(m), known, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else \
                f"; known metrics are {', '.join(known)}"
            raise SpecError(f"metrics: unknown metric {m!r}{hint}")
        if available is not None and m not in available:
            raise SpecError(f"metrics: {m!r} needs a field that the base configuration's time.record = "
                            f"{list(base.time.record)!r} leaves out: record it, or choose among "
                            f"{', '.join(available)}")
        if m not in out:
            out.append(m)
    if not out:
        raise SpecError("metrics is empty: expected at least one metric name, e.g. "
                        "'settling_time_theta1'")
    return out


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
    from ..config import parse_toml  # the same TOML reader as configuration files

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
    fixed = _flatten(changes) if changes else {}
    for key in ("grid", "samples"):
        for name in _flatten(kwargs[key]) if key in kwargs else ():
            if name in fixed:  # the fixed value would be silently replaced by every run's
                raise SpecError(f"[config] sets {name} = {fixed[name]!r} and [{key}] varies it: give it in one "
                                "of them (the fixed value would apply to no run)", name)
    metrics = data.get("metrics")
    if metrics is not None:
        if not isinstance(metrics, list) or not all(isinstance(m, str) for m in metrics):
            raise SpecError(f"metrics = {metrics!r}: expected a list of metric names (strings)")
        kwargs["metrics"] = metrics
    for key in ("n", "seed", "chunk_size"):
        if key in data:
            kwargs[key] = data[key]
    return kwargs
