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
docstring).  This module is ``flexarm.sweeps``; ``flexarm.sweep`` is its function :func:`sweep`.  It is the engine;
the specification is :mod:`flexarm.studies.sweep_spec`, the table and the store :mod:`flexarm.studies.sweep_store`
(their names are re-exported here).
"""
from __future__ import annotations

import math
import os
import time
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from .batch import one_line
from ..analysis.summary import jsonable
from .sweep_spec import (DEFAULT_METRICS, DISTRIBUTIONS, MAX_AUTO_CHUNK, MAX_RUNS, SPEC_KEYS,  # noqa: F401
                         STATUS_COLUMNS, STATUSES, SpecError, _check_count, _distribution, _field, _flatten,
                         _grid_rows, _is_number, _metrics, _parameters, _rows_with_reasons, _sample_rows,
                         _spec_kwargs, _validate, _value_list, known_metrics, load_spec)
from .sweep_store import (SweepStore, SweepStoreWarning, SweepTable, _cell, _column, _csv_line,  # noqa: F401
                          _large_fields, _parse_column, _spec_hash, _write_atomic, law_identity, laws_identity)
from ..config import (Config, ConfigError, paper_config)
from ..config_fields import check_depth

__all__ = ["sweep", "SweepTable", "SweepStore", "SweepStoreWarning", "SpecError", "SweepError", "load_spec",
           "DEFAULT_METRICS", "DISTRIBUTIONS", "STATUSES", "known_metrics", "law_identity"]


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
          store: Union[str, "os.PathLike[str]", None] = None, restart: bool = False) -> SweepTable:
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
        (not with ``client``).  A store records each run's law (:func:`law_identity`) and refuses
        to resume with another.
    strict : bool
        False (default): every run that gives no result is a row (see ``status`` below) and the
        others are kept.  True: a value or a combination that is not a valid configuration raises
        :class:`SpecError`, and a run the simulator refuses raises ``ValueError``, before any run
        starts; a run that is unstable or fails raises :class:`SweepError` after the others have
        run (the whole table in ``err.table``).
    store : path, optional
        A directory (:class:`SweepStore`) that receives every run as it finishes; rerunning the same
        sweep with the same store runs only the runs it does not hold yet and returns the whole
        table (``table.meta["resumed"]`` counts the runs found there).  A store that holds another
        sweep is refused, naming what differs.
    restart : bool
        With ``store``: discard what the store holds first (taking its lock: a store that a live
        sweep holds is refused and left as it is).

    The column ``status`` of each row is ``"ok"``, ``"invalid"`` (its values make no valid
    configuration; ``error`` says why), ``"refused"`` (the simulator refuses it, e.g. an explicit
    ``time.dt`` above the stability limit), ``"unstable"`` (it blew up or Newton failed while
    running; ``failure_time`` says when) or ``"failed"`` (any other exception while running).
    A bad specification (an unknown field, an empty grid, a bad distribution, ...) raises
    :class:`SpecError` before any run.
    """
    from .batch import (check_controllers, check_steps, check_steps_with, check_workers, execute,
                        explicit_limits, make_progress)
    from ..analysis.summary import TEXT_KEYS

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
    if not isinstance(restart, (bool, np.bool_)):
        raise TypeError(f"restart = {restart!r} has the wrong type ({type(restart).__name__}): expected "
                        "True or False")
    if restart and store is None:
        raise TypeError("restart=True discards a store: give store=DIR too")
    the_store = SweepStore(store) if store is not None else None
    try:
        check_depth(grid if grid is not None else samples, "grid" if grid is not None else "samples")
    except ConfigError as err:
        raise SpecError(str(err)) from None
    if grid is not None:
        if n is not None or seed is not None:
            raise SpecError("n and seed are for Monte Carlo samples, not for a grid (the grid's "
                            "runs are every combination of its values)")
        names, rows, invalid = _grid_rows(grid, strict, base.kind)
        kind, used_seed = "grid", None
    else:
        if seed is None and the_store is not None and not restart:  # resume a sweep whose seed was drawn
            old = the_store.manifest()
            if old is not None and old.get("kind") == "samples" and isinstance(old.get("seed"), int):
                seed = old["seed"]
        names, rows, used_seed, invalid = _sample_rows(samples, n, seed, strict, base.kind)  # type: ignore[arg-type]
        kind = "samples"
    metric_names = _metrics(metrics, base.kind, base)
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
        from ..accuracy import check_configs as check_accuracy  # in the caller's thread: its warnings name it

        check_accuracy(configs)
    else:
        checked = check_steps_with(configs, controllers, on_refusal=on_refusal)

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
        law_text: Optional[str] = None
        law_hash: Optional[str] = None
        if controllers is not None:  # a law of your own: what each run's is, in the sweep's identity
            seen: Dict[int, str] = {}
            law_text, law_hash = laws_identity([None if c is None else seen.setdefault(id(c), law_identity(c))
                                           for c in controllers])
        manifest = {"format": SweepStore.FORMAT, "flexarm": meta["flexarm"],
                    "spec_hash": _spec_hash(base, names, rows, metric_names, law_hash), "kind": kind,
                    "parameters": list(names), "metrics": metric_names, "seed": used_seed,
                    "n": len(rows), "spec": meta["spec"], "base": meta["base"], "controller": law_text,
                    "controller_hash": law_hash}
        kinds = ["run", *["value"] * len(names), "status", "bool",
                 *("text" if name in TEXT_KEYS else "number" for name in metric_names), "number", "text"]
        # holds the store's lock until the table has been read back, below
        values = [[_cell(v) for v in row] for row in rows]  # what each stored row's values must be
        done = the_store.open(manifest, header, kinds, values, restart=bool(restart))
        meta.update(store=the_store.path, resumed=len(done))
        if the_store.damaged:
            meta["damaged"] = len(the_store.damaged)
        if the_store.read_only is not None and len(done) < len(rows):
            the_store.close()
            raise SpecError(f"store {the_store.path} is read-only ({the_store.read_only}): it holds {len(done)} "
                            f"of the {len(rows)} runs, and the other {len(rows) - len(done)} cannot be stored; "
                            "make it writable, or copy it to another directory", None)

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
        meta["wall_time"] = time.perf_counter() - start
        meta["computed"] = len(todo)
        for k, i in enumerate(todo):
            entries[i] = computed[k]

        # the table is parsed from the rows' cells, in memory or from the store: the same table whether a
        # sweep ran at once or was resumed
        if the_store is not None:
            stored = the_store.rows(header, len(rows), kinds, values)
            lost = [i for i in range(len(rows)) if i not in stored]
            if lost:  # pragma: no cover - every run was written above
                raise RuntimeError(f"store {the_store.path}: runs {lost[:5]} are missing after the sweep")
            body = [stored[i] for i in range(len(rows))]
        else:
            body = [cells(i, e) for i, e in enumerate(entries)]
    finally:
        if the_store is not None:
            the_store.close()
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
    from .._version import __version__

    return __version__


