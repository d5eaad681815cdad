"""`run_batch`: many configurations at once, one :class:`flexarm.Simulator` per thread.

The C++ loop of :meth:`flexarm.Simulator.run` releases the GIL, so plain threads run simulations in
parallel on every core of the machine, without the start-up and pickling cost of processes::

    cfgs = [flexarm.paper_config().replace(**{"plant.mt": mt}) for mt in (1.5, 2.0, 2.5)]
    results = flexarm.run_batch(cfgs)                        # [Results, Results, Results]
    rows = flexarm.run_batch(cfgs, record="summary")         # [dict, dict, dict], arrays dropped

Contract
--------
* Results come back in the order of ``configs`` and are exactly those of sequential runs
  (``Simulator(cfg).run()`` for each ``cfg``; only ``diagnostics["wall_time"]`` differs).
* Invalid input raises before any run starts: ``configs`` that are not :class:`flexarm.Config`
  (``TypeError``), ``workers`` < 1, an unknown ``record`` mode, and configurations the simulator
  refuses at construction -- an unstable explicit ``time.dt`` (its message states the limit)
  (``ValueError`` naming the run, as ``Simulator(cfg)`` would raise it).
* A run that fails while running (:class:`flexarm.NumericalInstabilityError`: a blow-up, a Newton
  failure) does not stop the batch.  With ``record="summary"`` its entry is
  ``{"unstable": True, "error": ..., "failure_time": ..., "failure_step": ...,
  "failure_component": ...}`` (no metrics); every successful summary carries ``"unstable": False``.
  With ``record="full"`` its entry is the partial :class:`~flexarm.results.Results` recorded up to
  the failure, with the same keys in its ``diagnostics``.
* Any other exception in a run (or Ctrl-C) stops the batch: the runs in progress are interrupted
  within about 50 ms, the others are not started, and the exception is raised in the caller.
* Warnings of :class:`flexarm.Simulator` (the gain condition (72)) are issued from the worker
  threads under the caller's warning filters.

The explicit scheme's time step is checked before the runs start (one eigenvalue problem of the
one-step amplification matrix, about 2 ms for the nominal grid, with the GIL held), once per distinct
plant/target/controller/grid/dt; the limit itself is computed only to word the error.
"""
from __future__ import annotations

import os
import queue
import threading
from typing import Any, Callable, Dict, Iterable, List, Optional, Sequence, Union

from ..config import Config
from ..errors import NumericalInstabilityError
from ..progress import Bar

__all__ = ["run_batch", "RECORD_MODES"]

#: Allowed values of ``record``: whole Results, or only their :func:`flexarm.summary.summarize` dict.
RECORD_MODES = ("full", "summary")


Progress = Union[bool, Callable[[float], None], None]


class _Cancelled(Exception):
    """Raised inside a run's progress hook to stop it when the batch is abandoned."""


# ---------------------------------------------------------------------------------------------
# argument checks


def check_workers(workers: Any) -> int:
    """``workers`` as a positive int (``None``: ``os.cpu_count()``); ``ValueError``/``TypeError``."""
    if workers is None:
        return max(1, os.cpu_count() or 1)
    if isinstance(workers, bool) or not isinstance(workers, int):
        raise TypeError(f"workers = {workers!r} has the wrong type ({type(workers).__name__}): "
                        "expected an int >= 1, or None for os.cpu_count()")
    if workers < 1:
        raise ValueError(f"workers = {workers} is out of range: expected workers >= 1 "
                         "(None for os.cpu_count())")
    return workers


def check_configs(configs: Any) -> List[Config]:
    """``configs`` as a list of :class:`Config`, or a ``TypeError`` naming the first bad entry."""
    if isinstance(configs, Config):
        raise TypeError("configs is a single flexarm.Config: expected a sequence of them "
                        "(hint: run_batch([cfg]))")
    if isinstance(configs, (str, bytes, dict)) or not isinstance(configs, Iterable):
        raise TypeError(f"configs has the wrong type ({type(configs).__name__}): expected a "
                        "sequence of flexarm.Config")
    items = list(configs)
    for i, cfg in enumerate(items):
        if not isinstance(cfg, Config):
            hint = " (hint: flexarm.Config.from_dict(d))" if isinstance(cfg, dict) else ""
            raise TypeError(f"configs[{i}] has the wrong type ({type(cfg).__name__}): expected a "
                            f"flexarm.Config{hint}")
    return items


def _check_record(record: Any) -> str:
    if record not in RECORD_MODES:
        raise ValueError(f"record = {record!r} is not a valid choice: expected one of "
                         + ", ".join(repr(m) for m in RECORD_MODES))
    return record


def check_steps(configs: Sequence[Optional[Config]],
                label: Callable[[int], str] = lambda i: f"configs[{i}]",
                on_refusal: Optional[Callable[[int, Exception], None]] = None) -> List[bool]:
    """Check the time step of every explicit run against the scheme's stability (True: checked).

    The test is the simulator's own (the spectral radius of the one-step amplification matrix at
    ``time.dt``), done once per distinct (plant, target, controller, grid, dt).  A run whose step is
    unstable raises the simulator's ``ValueError``, which states the limit, prefixed with ``label(i)``.
    Trapezoidal runs have no step-size limit (False: nothing to check).  With ``on_refusal``, a
    refusal calls ``on_refusal(i, err)`` instead of raising; ``None`` entries are skipped.
    """
    from .. import _core

    seen = set()
    checked: List[bool] = []
    refused: Dict[Any, Exception] = {}
    for i, cfg in enumerate(configs):
        if cfg is None or cfg.time.integrator != "explicit":
            checked.append(False)
            continue
        key = (cfg.plant, cfg.target, cfg.controller, cfg.grid, cfg.time.dt)
        if key not in seen:
            try:  # the core directly: no gain-condition warning here, the run itself issues it
                _core.Simulator(cfg.to_dict(), True)
            except ValueError as err:
                if on_refusal is None:
                    raise ValueError(f"{label(i)}: {err}") from None
                refused[key] = err
            seen.add(key)
        if key in refused:
            on_refusal(i, refused[key])  # type: ignore[misc]
        checked.append(True)
    return checked


def explicit_limits(configs: Sequence[Config]) -> List[Optional[float]]:
    """The explicit scheme's stability limit of every explicit run (None for trapezoidal runs), for
    the ``stability_limit`` metric of a sweep: computed once per distinct (plant, target,
    controller, grid), about 20 dense eigenvalue problems each (25 ms on the nominal grid)."""
    from .. import _core

    cache: Dict[Any, float] = {}
    limits: List[Optional[float]] = []
    for cfg in configs:
        if cfg.time.integrator != "explicit":
            limits.append(None)
            continue
        key = (cfg.plant, cfg.target, cfg.controller, cfg.grid)
        if key not in cache:
            cache[key] = _core.Simulator(cfg.to_dict(), False).stability_limit()
        limits.append(cache[key])
    return limits


# ---------------------------------------------------------------------------------------------
# one run


def check_controllers(configs: Sequence[Config], controller: Any,
                      label: Callable[[int], str] = lambda i: f"run {i}") -> Optional[List[Any]]:
    """One controller per configuration from ``controller`` (None, a Controller used for every run, or
    a callable ``cfg -> Controller``); a TypeError naming the run (``label(i)``) when a factory returns
    anything else, a RuntimeError when it raises."""
    if controller is None:
        return None
    from ..control.controllers import Controller

    if isinstance(controller, Controller):
        return [controller] * len(configs)
    if not callable(controller):
        raise TypeError(f"controller = {controller!r} has the wrong type ({type(controller).__name__}): expected "
                        "a flexarm.controllers.Controller or a callable cfg -> Controller")
    out = []
    for i, cfg in enumerate(configs):
        try:
            c = controller(cfg)
        except Exception as err:
            raise RuntimeError(f"{label(i)}: the controller factory {getattr(controller, '__name__', controller)!r} "
                               f"raised {type(err).__name__}: {err}") from err
        if not isinstance(c, Controller):
            raise TypeError(f"{label(i)}: controller(cfg) returned {type(c).__name__}, expected a "
                            "flexarm.controllers.Controller (or CompiledController)")
        out.append(c)
    return out


def check_steps_with(configs: Sequence[Optional[Config]], controllers: Sequence[Any],
                     on_refusal: Optional[Callable[[int, Exception], None]] = None) -> List[bool]:
    """check_steps for runs driven by their own controllers: each explicit run is built once here (its
    stability test uses its own closed loop), so that a refusal raises before any run starts (or
    calls ``on_refusal(i, err)``)."""
    from ..simulator import Simulator

    checked = []
    for i, (cfg, ctrl) in enumerate(zip(configs, controllers)):
        if cfg is not None and cfg.time.integrator == "explicit":
            try:
                Simulator(cfg, controller=ctrl)
            except ValueError as err:
                if on_refusal is None:
                    raise ValueError(f"run {i}: {err}") from None
                on_refusal(i, err)
        checked.append(True)
    return checked


def _simulator(cfg: Config, checked: bool, limit: Optional[float] = None, controller: Any = None):
    from ..simulator import Simulator

    # an explicit run already checked by check_steps is not checked again; a limit computed by
    # explicit_limits goes into the diagnostics as Simulator.stability_limit() would put it
    sim = Simulator(cfg, check_stability=not checked, controller=controller)
    if limit is not None:
        sim._stability_limit = limit
    return sim


def failure_summary(err: NumericalInstabilityError) -> Dict[str, Any]:
    """The summary entry of a run that failed with ``err``."""
    return {"unstable": True, "error": str(err), "failure_time": float(err.time),
            "failure_step": int(err.step), "failure_component": str(err.component)}


def one_line(text: Any) -> str:
    """``text`` on one line (its non-empty lines joined by "; ")."""
    lines = [part.strip() for part in str(text).splitlines() if part.strip()]
    return "; ".join(lines) if lines else "(no message)"


def error_entry(status: str, err: BaseException) -> Dict[str, Any]:
    """The summary entry of a run that could not give a result: ``status`` "refused" (the simulator
    would not build it) or "failed" (any other exception while it ran), with the exception's type
    and message on one line."""
    return {"status": status, "unstable": False, "error": f"{type(err).__name__}: {one_line(err)}",
            "failure_time": float("nan")}


def _run_one(cfg: Config, checked: bool, limit: Optional[float], record: str,
             hook: Callable[[float], None], controller: Any = None, catch: bool = False) -> Any:
    from ..analysis.summary import summarize

    if not catch:
        sim = _simulator(cfg, checked, limit, controller)
    else:  # a sweep: whatever one run does, the others go on and the failure becomes its row
        try:
            sim = _simulator(cfg, checked, limit, controller)
        except (ValueError, MemoryError, OverflowError) as err:
            return error_entry("refused", err)
        except Exception as err:
            return error_entry("failed", err)
        try:
            return _run_one_with(sim, record, hook, summarize)
        except _Cancelled:
            raise
        except Exception as err:
            return error_entry("failed", err)
    return _run_one_with(sim, record, hook, summarize)


def _run_one_with(sim: Any, record: str, hook: Callable[[float], None], summarize: Callable) -> Any:
    try:
        res = sim.run(progress=hook)
    except NumericalInstabilityError as err:
        info = failure_summary(err)
        if record == "summary":
            return info
        partial = err.partial_results
        if partial is None:  # pragma: no cover - run() always attaches what it recorded
            raise
        partial.diagnostics.update(info)
        return partial
    if record == "full":
        return res
    out = summarize(res)
    out["unstable"] = False
    return out


# ---------------------------------------------------------------------------------------------
# progress bar


class ProgressBar(Bar):
    """A bar of finished runs on a stream (stderr by default): ``tqdm.auto``, one line, at most 10
    redraws a second."""

    def __init__(self, total: int, label: str = "runs", stream: Any = None) -> None:
        super().__init__(label, total=total, unit="runs", stream=stream, enabled=True)


def make_progress(progress: Progress, total: int, label: str = "runs") -> Optional[Callable[[float], None]]:
    """``True``: a :class:`ProgressBar` on stderr; a callable: itself; ``False``/``None``: nothing."""
    if progress is True:
        return ProgressBar(total, label)
    if progress is False or progress is None:
        return None
    if callable(progress):
        return progress
    raise TypeError(f"progress = {progress!r} has the wrong type ({type(progress).__name__}): "
                    "expected True, False or a callable taking the fraction done")


# ---------------------------------------------------------------------------------------------
# the pool


def execute(configs: Sequence[Config], checked: Sequence[bool], workers: int, record: str,
            progress: Optional[Callable[[float], None]] = None,
            reduce: Optional[Callable[[Any], Any]] = None,
            limits: Optional[Sequence[Optional[float]]] = None,
            controllers: Optional[Sequence[Any]] = None,
            catch: bool = False,
            on_entry: Optional[Callable[[int, Any], None]] = None) -> List[Any]:
    """Run validated ``configs`` (``checked``: from :func:`check_steps`) on ``workers`` threads.

    ``limits`` (from :func:`explicit_limits`), if given, are recorded in each run's diagnostics.

    ``reduce``, if given, is applied to each entry in its worker thread (e.g. to keep a few metrics
    of a summary).  ``progress`` is called with the fraction done (finished runs plus the fractions
    of the runs in progress), serialised, never decreasing.  Entries come back in input order.

    ``catch`` (summary mode, for sweeps): an exception of one run becomes its entry
    (:func:`error_entry`) instead of stopping the batch; Ctrl-C still stops it.  ``on_entry(i,
    entry)`` is called as each run finishes (serialised, in completion order), e.g. to store it.
    """
    n = len(configs)
    out: List[Any] = [None] * n
    if n == 0:
        return out
    cancel = threading.Event()
    lock = threading.Lock()
    running: Dict[int, float] = {}
    state = {"done": 0, "shown": -1.0}

    def report() -> None:  # with the lock held
        if progress is None:
            return
        fraction = min(1.0, (state["done"] + sum(running.values())) / n)
        if fraction > state["shown"]:
            state["shown"] = fraction
            progress(fraction)

    def task(i: int) -> None:
        if cancel.is_set():
            return

        def hook(fraction: float) -> None:
            if cancel.is_set():
                raise _Cancelled()
            with lock:
                running[i] = min(1.0, max(running.get(i, 0.0), float(fraction)))
                try:
                    report()
                except BaseException as err:  # the caller's progress callback: the batch stops with it,
                    failures.append(err)      # and the runs it interrupts are not results
                    cancel.set()
                    raise _Cancelled() from None

        entry = _run_one(configs[i], checked[i], None if limits is None else limits[i], record, hook,
                         None if controllers is None else controllers[i], catch)
        out[i] = reduce(entry) if reduce is not None else entry
        with lock:
            if on_entry is not None:
                on_entry(i, out[i])
            running.pop(i, None)
            state["done"] += 1
            report()

    indices: "queue.SimpleQueue[int]" = queue.SimpleQueue()
    for i in range(n):
        indices.put(i)
    failures: List[BaseException] = []

    def worker() -> None:
        while not cancel.is_set():
            try:
                i = indices.get_nowait()
            except queue.Empty:
                return
            try:
                task(i)
            except _Cancelled:
                return
            except BaseException as err:  # the batch stops; the caller raises the first failure
                with lock:
                    failures.append(err)
                cancel.set()
                return

    def close_progress() -> None:
        close = getattr(progress, "close", None)
        if callable(close):
            close()

    # daemon threads: a batch that runs in a daemon thread does not hold up the interpreter's exit
    threads = [threading.Thread(target=worker, name=f"flexarm-batch-{k}", daemon=True)
               for k in range(min(workers, n))]
    for t in threads:
        t.start()
    try:
        for t in threads:
            while t.is_alive():
                t.join(0.2)  # a timeout, so that Ctrl-C reaches the main thread while the workers run
    except BaseException:
        cancel.set()
        for t in threads:
            t.join()          # the runs in progress stop within about 50 ms (their hook raises)
        close_progress()
        raise
    if failures:
        close_progress()
        raise failures[0]
    return out


def run_batch(configs: Iterable[Config], workers: Optional[int] = None, record: str = "full",
              progress: Progress = False, controller: Any = None) -> List[Any]:
    """Run every configuration of ``configs`` concurrently; return their entries in input order.

    Parameters
    ----------
    configs : sequence of flexarm.Config
    workers : int, optional
        Threads (each with its own Simulator); default ``os.cpu_count()``, never more than runs.
    record : {"full", "summary"}
        ``"full"``: a :class:`~flexarm.results.Results` per run.  ``"summary"``: the
        :func:`~flexarm.summary.summarize` dict of each run, computed in the worker, whose arrays
        are then dropped (memory stays bounded by ``workers`` runs), with ``"unstable": False``.
    progress : bool or callable
        ``True`` draws a bar on stderr; a callable is called with the fraction done.
    controller : Controller or callable, optional
        A law of your own for every run: a :class:`~flexarm.controllers.Controller` (shared by all
        runs, so it must be pure), or a callable ``cfg -> Controller`` called once per run before any
        run starts.  Compiled laws (:class:`~flexarm.controllers.CompiledController`) run in parallel
        like the built-in ones; Python laws hold the GIL, so their runs take turns.

    A run that fails while running is flagged, not raised (see the module docstring); invalid
    arguments and configurations the simulator refuses raise before any run starts.
    """
    items = check_configs(configs)
    n_workers = check_workers(workers)
    mode = _check_record(record)
    controllers = check_controllers(items, controller)
    hook = make_progress(progress, len(items))
    checked = check_steps(items) if controllers is None else check_steps_with(items, controllers)
    if controllers is None:  # the accuracy guard here, in the caller's thread: its warnings name the caller
        from ..accuracy import check_configs as check_accuracy

        check_accuracy(items)
    return execute(items, checked, n_workers, mode, hook, controllers=controllers)
