"""The ``flexarm`` command (also ``python -m flexarm``).

    flexarm reproduce [--out DIR] [--force] [--quiet]  the paper's Section 5: runs, figures, claims table
    flexarm run CONFIG.toml [--out DIR] [--plots] [--force] [--quiet]
    flexarm config [--paper | --comparison]          a complete, commented TOML configuration
    flexarm check CONFIG.toml                        validate; grid, explicit limit, gain condition (72), modes
    flexarm plot {paper,comparison} RESULTS.npz ... [--out DIR] [--force]
    flexarm animate RESULTS.npz [--out arm.gif|arm.mp4] [--exaggerate X] [--fps F] [--duration T]
    flexarm nominal [--out DIR] [--integrator ...] [--no-plots] [--force] [--quiet]
    flexarm sweep SPEC.toml [--out DIR] [--restart] [--strict] [--scheduler ADDRESS] [--workers N] [--quiet]

Progress goes to stderr, results to stdout.  Every error prints one line ``flexarm: error: ...`` on
stderr: exit status 2 for bad input (usage, file, configuration value or key), 1 when a run or an
encoder fails.  Set ``FLEXARM_DEBUG=1`` to get the traceback of an unexpected error instead.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
import warnings
from typing import Callable, List, Optional

from ..studies.batch import one_line as _one_line  # the one form of a message on one line

__all__ = ["main"]

#: Exit status for bad input (usage, files, configuration) and for failed runs.
EXIT_USAGE = 2
EXIT_FAILURE = 1


class InputError(Exception):
    """Bad input named in one line (a missing file, an unreadable results file, ...)."""


# ---------------------------------------------------------------------------------------------
# progress and messages


def _Progress(label: str, quiet: bool) -> Callable[[float], None]:
    """A one-line progress bar on stderr (tqdm), drawn only on a terminal and when not quiet, and
    erased when done."""
    from ..progress import Bar

    return Bar(label, enabled=False if quiet else None, leave=False)


def _log(quiet: bool) -> Callable[[str], None]:
    def log(line: str) -> None:
        if not quiet:
            print(line, file=sys.stderr, flush=True)
    return log


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    print(f"flexarm: warning: {_one_line(message)}", file=sys.stderr)


# ---------------------------------------------------------------------------------------------
# inputs


#: Largest TOML input (a configuration or a sweep specification) the command line reads.
MAX_TOML_BYTES = 10_000_000


def _read_toml_file(path: str, what: str, loader):
    """``loader(path)`` with one-line errors for a missing file, a folder, binary or unreadable data."""
    if not os.path.exists(path):
        raise InputError(f"no such file: {path}")
    if os.path.isdir(path):
        raise InputError(f"{path} is a directory, expected a {what}")
    if not os.path.isfile(path):  # a device or a pipe (/dev/zero would be read forever)
        raise InputError(f"{path} is not a regular file, expected a {what}")
    if os.path.getsize(path) > MAX_TOML_BYTES:
        raise InputError(f"{path} has {os.path.getsize(path)} bytes: not a {what} "
                         f"(at most {MAX_TOML_BYTES} bytes)")
    try:
        return loader(path)
    except UnicodeDecodeError:
        raise InputError(f"{path} is not a text (UTF-8) file, expected a {what}") from None
    except OSError as err:
        raise InputError(f"cannot read {path}: {err.strerror or err}") from None


def _load_config(path: str):
    from ..config import Config

    return _read_toml_file(path, "TOML configuration file", Config.load)


def _load_results(path: str):
    import zipfile

    from ..results import Results

    if not os.path.exists(path):
        raise InputError(f"no such file: {path}")
    if os.path.isdir(path):
        raise InputError(f"{path} is a directory, expected a results file (.npz)")
    if not zipfile.is_zipfile(path):
        raise InputError(f"{path} is not a results file: expected a .npz written by `flexarm run` "
                         "or `flexarm reproduce`")
    try:
        return Results.load(path)
    except (ValueError, OSError, KeyError, EOFError, zipfile.BadZipFile) as err:
        # a config error inside an otherwise valid file keeps its own message
        from ..config import ConfigError

        if str(err).startswith(path):  # Results.load names the file and the damage
            raise InputError(_one_line(err)) from None
        if isinstance(err, ConfigError):
            raise InputError(f"{path}: the embedded configuration is invalid: {err}") from None
        raise InputError(f"{path} is not a flexarm results file (.npz written by `flexarm run`): "
                         f"{_one_line(err)}") from None


# ---------------------------------------------------------------------------------------------
# commands


def _refuse_overwrite(paths: List[str], force: bool) -> None:
    """Before any run: refuse to replace existing outputs unless --force."""
    if force:
        return
    existing = [p for p in paths if os.path.exists(p)]
    if existing:
        more = f" (and {len(existing) - 1} more)" if len(existing) > 1 else ""
        raise InputError(f"{existing[0]} exists{more}: pass --force to overwrite, or --out another "
                         "directory")


def _outputs(out: str, stem: str, plots: bool) -> List[str]:
    """What _write_outputs writes (the figures by their prefix)."""
    paths = [os.path.join(out, f"{stem}{ext}") for ext in (".npz", ".toml", "_summary.json")]
    if plots and os.path.isdir(out):
        paths += [os.path.join(out, f) for f in sorted(os.listdir(out))
                  if f.startswith(f"{stem}_") and f.endswith(".png")]
    return paths


def _simulate(cfg, label: str, quiet: bool, source: str = "", out: Optional[str] = None,
              stem: str = "run"):
    from ..errors import NumericalInstabilityError
    from ..simulator import Simulator

    try:
        sim = Simulator(cfg)
    except ValueError as err:  # e.g. an unstable explicit time.dt
        raise InputError(f"{source}: {err}" if source else str(err)) from None
    try:
        res = sim.run(progress=_Progress(label, quiet))
    except NumericalInstabilityError as err:  # keep what was recorded, marked as partial
        partial = err.partial_results
        if out is None or partial is None or len(partial) == 0:
            raise
        partial.diagnostics.update(partial=True, error=str(err), failure_time=float(err.time),
                                   failure_step=int(err.step), failure_component=str(err.component))
        os.makedirs(out, exist_ok=True)
        path = partial.save(os.path.join(out, f"{stem}.partial.npz"))
        raise NumericalInstabilityError(
            f"{err} (the {len(partial)} records up to t = {partial.t[-1]:.6g} s are saved, marked "
            f"partial, in {path})", err.time, err.step, err.component, err.value, partial) from None
    # the limit for the summary: about 20 dense eigenvalue problems, cheap up to a few hundred states
    # (0.02 s at 58) and seconds beyond (dx = 0.006: 478 states); `flexarm check` reports it anyway
    if res.diagnostics.get("stability_limit") is None and cfg.n_state <= 400:
        res.diagnostics["stability_limit"] = sim.stability_limit()
    return res


#: Simulated time of the dense run behind the zoom panels of Figs. 7-8 (the t = 0 step of the inputs).
ZOOM_DURATION = 0.02


def _zoom_run(res):
    """The first ZOOM_DURATION s of the same configuration recorded at every step, for the zoom panels
    of Figs. 7-8 (None when the run's own records are that dense, or the run is a sampled one: the zoom
    would not show its held inputs any better)."""
    from ..simulator import Simulator

    cfg = res.config
    if cfg is None or cfg.time.record_every <= cfg.time.dt * (1 + 1e-9):
        return None
    duration = min(ZOOM_DURATION, cfg.time.duration)
    dense = cfg.replace(**{"time.duration": duration, "time.record_every": cfg.time.dt})
    return Simulator(dense, check_stability=False).run()


def _write_outputs(res, out: str, stem: str, plots: bool, quiet: bool) -> List[str]:
    from ..analysis.summary import jsonable, summarize

    os.makedirs(out, exist_ok=True)
    written = [res.save(os.path.join(out, f"{stem}.npz"))]
    cfg_path = os.path.join(out, f"{stem}.toml")
    res.config.save(cfg_path)
    written.append(cfg_path)
    summary_path = os.path.join(out, f"{stem}_summary.json")
    with open(summary_path, "w", encoding="utf-8") as fh:
        json.dump(jsonable(summarize(res)), fh, indent=2, ensure_ascii=False, allow_nan=False)
        fh.write("\n")
    written.append(summary_path)
    if plots:
        import matplotlib

        matplotlib.use("Agg")
        from ..viz.plot import paper_figures, save_figures

        written += save_figures(paper_figures(res, _zoom_run(res)), out, prefix=f"{stem}_")
    if not quiet:
        print(f"wrote {len(written)} files to {out}{os.sep}", file=sys.stderr)
    return written


def _cmd_reproduce(args) -> int:
    import matplotlib

    matplotlib.use("Agg")
    from ..studies.reproduce import reproduce

    _refuse_overwrite([os.path.join(args.out, name) for name in ("summary.md", "summary.json", "figures", "runs")],
                      args.force)
    log = _log(args.quiet)
    log(f"reproducing Section 5 of He, Zhang & Jiang (2020) into {args.out}{os.sep}")
    report = reproduce(args.out, log=log, bar=lambda label: _Progress(label, args.quiet))
    print("Claims of Section 5 (details and criteria in summary.md):")
    for row in report["claims"]:
        print(f"  {row['id']:>3}  {row['verdict']:<15} {row['claim']}")
        print(f"       {'':<15} flexarm: {row['flexarm']}")
    print(f"wrote {len(report['files'])} files to {args.out}{os.sep} in {report['wall_time']:.1f} s "
          f"(summary.md, summary.json, figures{os.sep}, runs{os.sep})")
    return 0


def _cmd_nominal(args) -> int:
    from ..config import paper_config
    from ..analysis.summary import format_summary, summarize

    cfg = paper_config()
    if args.integrator == "explicit":
        cfg = cfg.replace(**{"time.integrator": "explicit", "time.dt": 4e-4})
    elif args.integrator == "adaptive":
        cfg = cfg.replace(**{"time.integrator": "adaptive"})
    _refuse_overwrite(_outputs(args.out, "nominal", not args.no_plots), args.force)
    res = _simulate(cfg, "nominal case (eq. 80-85)", args.quiet, out=args.out, stem="nominal")
    print("Paper nominal case, eq. (80)-(85): rbf controller, "
          f"{cfg.time.integrator} integrator, dt = {cfg.time.dt:g} s, N1 = {cfg.N1}, N2 = {cfg.N2}")
    print(format_summary(summarize(res)))
    _write_outputs(res, args.out, "nominal", not args.no_plots, args.quiet)
    return 0


def _cmd_run(args) -> int:
    from ..analysis.summary import format_summary, summarize

    cfg = _load_config(args.config)
    stem = os.path.splitext(os.path.basename(args.config))[0]
    written_config = os.path.join(args.out, f"{stem}.toml")
    if os.path.exists(written_config) and os.path.samefile(written_config, args.config):
        raise InputError(f"--out {args.out} would write the run's configuration over {args.config} itself: "
                         "use --out another directory")
    _refuse_overwrite(_outputs(args.out, stem, args.plots), args.force)
    res = _simulate(cfg, os.path.basename(args.config), args.quiet, source=args.config, out=args.out,
                    stem=stem)
    if args.json:
        from ..analysis.summary import jsonable

        written = _write_outputs(res, args.out, stem, args.plots, True)
        print(json.dumps(jsonable({"config": args.config, "summary": summarize(res), "files": written}),
                         indent=2, ensure_ascii=False, allow_nan=False))
        return 0
    print(f"{args.config}: {cfg.controller.kind} controller, {cfg.time.integrator} integrator, "
          f"dt = {cfg.time.dt:g} s, N1 = {cfg.N1}, N2 = {cfg.N2}")
    print(format_summary(summarize(res)))
    _write_outputs(res, args.out, stem, args.plots, args.quiet)
    return 0


def _cmd_config(args) -> int:
    from ..config import comparison_config, paper_config

    if args.schema:
        from ..config import json_schema

        print(json.dumps(json_schema(), indent=2, ensure_ascii=False))
        return 0
    cfg = comparison_config() if args.comparison else paper_config()
    sys.stdout.write(cfg.to_toml())
    return 0


#: Largest state for which `flexarm check` computes the modes (a dense eigenproblem, O(n³)).
MODES_MAX_STATE = 2000
#: Share of time.duration that `flexarm check` integrates to estimate an adaptive run's steps, and
#: the most wall time it spends on it (s).
PILOT_SHARE = 0.1
PILOT_SECONDS = 5.0


def _expected_steps(cfg) -> dict:
    """The steps a run of cfg takes: duration/dt for the fixed-step schemes; for the adaptive one,
    counted over a pilot run of the first PILOT_SHARE of the duration and extrapolated."""
    import math
    import time as _time

    from ..simulator import Simulator

    grid = int(math.ceil(cfg.time.duration / cfg.time.dt - 1e-9))
    if cfg.time.integrator != "adaptive":
        return {"kind": "fixed", "steps": grid}
    from ..errors import NumericalInstabilityError

    class _Budget(Exception):
        pass

    t0 = _time.perf_counter()

    def budget(_fraction: float) -> None:          # the pilot takes at most PILOT_SECONDS of wall time
        if _time.perf_counter() - t0 > PILOT_SECONDS:
            raise _Budget

    sim = Simulator(cfg)
    failure = None
    try:
        sim.run(PILOT_SHARE * cfg.time.duration, progress=budget)
    except _Budget:
        pass
    except NumericalInstabilityError as err:
        failure = _one_line(err)
    wall = _time.perf_counter() - t0
    st = sim.newton_stats()
    share = sim.time / cfg.time.duration
    if failure is not None or share <= 0:
        return {"kind": "adaptive", "steps": None, "pilot_time": sim.time, "pilot_wall_time": wall,
                "pilot_accepted": st["accepted_steps"], "pilot_rejected": st["rejected_steps"],
                "wall_time_estimate": None, "failure": failure or "no step completed"}
    return {"kind": "adaptive", "pilot_time": sim.time, "pilot_wall_time": wall,
            "pilot_accepted": st["accepted_steps"], "pilot_rejected": st["rejected_steps"],
            "steps": int(round(st["accepted_steps"] / share)), "wall_time_estimate": wall / share,
            "failure": None}


def _cmd_check(args) -> int:
    from ..config import BOUNDARY_LAWS, GainConditionWarning, describe
    from ..simulator import Simulator

    cfg = _load_config(args.config)
    explicit = cfg.replace(**{"time.integrator": "explicit"})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", GainConditionWarning)  # describe() reports it already
        limit = Simulator(explicit, check_stability=False).stability_limit()
        try:  # the very test `flexarm run` applies to an explicit time.dt
            Simulator(explicit)
            stable = True
        except ValueError:
            stable = False
    found = None
    if cfg.n_state <= MODES_MAX_STATE:
        from ..analysis import modes

        with warnings.catch_warnings():  # the modes do not depend on the integrator (nor on its dt test)
            warnings.simplefilter("ignore", GainConditionWarning)
            found = modes(cfg.replace(**{"time.integrator": "trapezoidal"}))
    if args.json:
        import numpy as np

        from ..analysis.summary import jsonable

        k5, bound, satisfied = cfg.gain_condition()
        rows, row_bytes, work = cfg.memory_estimate()
        report = {
            "config": args.config, "valid": True, "controller": cfg.controller.kind,
            "integrator": cfg.time.integrator,
            "grid": {"N1": cfg.N1, "N2": cfg.N2, "h1": cfg.h1, "h2": cfg.h2, "dx": cfg.grid.dx},
            "n_state": cfg.n_state,
            "records": {"rows": rows, "bytes": rows * row_bytes},
            "workspace_bytes": work,
            "explicit_stability_limit": limit, "dt": cfg.time.dt, "dt_stable_explicit": stable,
            "expected_steps": _expected_steps(cfg),
            "gain_condition": ({"k5": k5, "bound": bound, "satisfied": satisfied}
                               if cfg.controller.kind in BOUNDARY_LAWS else None),
            "modes": None,
        }
        if found is not None:
            k = int(np.argmax(found.growth)) if found.growth.size else -1
            report["modes"] = {
                "lowest": [{"omega": float(found.omega[i]), "hz": float(found.hz[i]), "zeta": float(found.zeta[i]),
                            "growth": float(found.growth[i])} for i in range(min(4, found.omega.size))],
                "least_damped": (None if found.least_damped < 0 else
                                 {"mode": found.least_damped + 1, "omega": float(found.omega[found.least_damped]),
                                  "zeta": float(found.zeta[found.least_damped])}),
                "unstable": found.unstable,
                "fastest_growth": None if k < 0 else {"omega": float(found.omega[k]), "growth": float(found.growth[k])},
            }
        print(json.dumps(jsonable(report), indent=2, ensure_ascii=False, allow_nan=False))
        return 0
    print(f"{args.config}: valid")
    print(describe(cfg))
    if cfg.time.integrator == "explicit":
        verdict = "ok" if stable else "TOO LARGE: `flexarm run` will refuse it"
    else:
        verdict = "ok" if stable else f"above it, fine for the {cfg.time.integrator} integrator"
    print(f"explicit stability limit: {limit:.4g} s (time.dt = {cfg.time.dt:g} s: {verdict})")
    steps = _expected_steps(cfg)
    if steps["kind"] == "fixed":
        print(f"steps: {steps['steps']} of dt = {cfg.time.dt:g} s")
    elif steps["failure"] is not None:
        print(f"steps: not estimated: the pilot run over the first {PILOT_SHARE * cfg.time.duration:g} s failed "
              f"({steps['failure']})")
    else:
        print(f"steps: {steps['pilot_accepted']} accepted (+{steps['pilot_rejected']} rejected) over the first "
              f"{steps['pilot_time']:g} s (a pilot run, {steps['pilot_wall_time']:.3g} s of wall time); about "
              f"{steps['steps']} for the {cfg.time.duration:g} s run and {steps['wall_time_estimate']:.3g} s "
              f"(extrapolated: the start, with its transient, is usually the busiest part)")
    if found is None:
        print(f"modes: not computed ({cfg.n_state} states; the dense eigen-analysis is done up to "
              f"{MODES_MAX_STATE}: flexarm.analysis.modes computes them on request)")
        return 0
    import numpy as np

    print("modes of the closed loop at rest at the target (linearised):")
    print(found.table())
    if found.unstable:
        k = int(np.argmax(found.growth)) if found.growth.size else -1
        where = (f"the mode at {found.omega[k]:.6g} rad/s ({found.hz[k]:.5g} Hz) grows at "
                 f"Re λ = {found.growth[k]:.3g} 1/s" if k >= 0 and found.growth[k] > found.tolerance
                 else f"an eigenvalue has Re λ = {float(np.max(found.eigenvalues.real)):.3g} 1/s")
        print(f"warning: the linearised closed loop is unstable at the target: {where}")
    return 0


def _cmd_plot(args) -> int:
    import matplotlib

    matplotlib.use("Agg")
    from ..viz.plot import comparison_figures, paper_figures, save_figures

    runs = [_load_results(p) for p in args.results]
    for path, res in zip(args.results, runs):
        if res.config is None:
            raise InputError(f"{path} carries no configuration: flexarm plot needs results written by "
                             "flexarm (Results.save, `flexarm run`)")
    if args.kind == "paper":
        if len(runs) != 1:
            raise InputError(f"flexarm plot paper takes one results file, got {len(runs)}")
        stem = os.path.splitext(os.path.basename(args.results[0]))[0]
        figures, prefix = paper_figures(runs[0], _zoom_run(runs[0])), f"{stem}_"
    else:
        if not 2 <= len(runs) <= 4:
            raise InputError(f"flexarm plot comparison takes 2 to 4 results files (the first is the reference, "
                             f"e.g. rbf), got {len(runs)}")
        try:
            figures = comparison_figures(*runs)
        except ValueError as err:  # runs of different cases or grids
            raise InputError(f"cannot compare these runs: {err}") from None
        prefix = ""
    targets = [os.path.join(args.out, f"{prefix}{name}.png") for name in figures]
    try:
        _refuse_overwrite(targets, args.force)
    except InputError:
        import matplotlib.pyplot as plt

        plt.close("all")
        raise
    written = save_figures(figures, args.out, prefix=prefix)
    for path in written:
        print(path)
    return 0


def _cmd_animate(args) -> int:
    import matplotlib

    matplotlib.use("Agg")
    from ..viz.animation import animate

    res = _load_results(args.results)
    out = args.out or os.path.splitext(args.results)[0] + ".gif"
    bar = _Progress(f"animating {os.path.basename(out)}", args.quiet)
    t0 = time.perf_counter()
    path = animate(res, out, exaggerate=args.exaggerate, fps=args.fps, duration=args.duration,
                   progress=lambda i, n: bar(i / n))
    if not args.quiet:
        print(f"wrote {path} ({os.path.getsize(path) / 1e6:.1f} MB) in {time.perf_counter() - t0:.1f} s",
              file=sys.stderr)
    return 0


def _load_spec(path: str):
    from ..studies.sweeps import load_spec

    return _read_toml_file(path, "sweep specification (TOML)", load_spec)


def _dask_client(address: str):
    try:
        from dask.distributed import Client
    except ImportError:
        raise InputError("--scheduler needs dask.distributed: pip install \"dask[distributed]\" "
                         "(or flexarm[dask])") from None
    try:
        return Client(address, timeout="10s")
    except ValueError as err:  # a malformed address
        raise InputError(f"--scheduler {address}: {_one_line(err)}") from None
    except (OSError, TimeoutError) as err:
        raise RuntimeError(f"cannot connect to the Dask scheduler at {address}: {_one_line(err)}") from None


def _cmd_sweep(args) -> int:

    from ..studies.sweeps import SweepError, SweepStore, sweep

    kwargs = _load_spec(args.spec)
    stem = os.path.splitext(os.path.basename(args.spec))[0]
    out = args.out or os.path.join("flexarm-output", stem)
    if os.path.splitext(out)[1].lower() == ".csv" or (os.path.exists(out) and not os.path.isdir(out)):
        raise InputError(f"--out {out}: expected a directory (it receives {stem}.csv, its "
                         f"{stem}.meta.json and the store that lets a rerun resume)")
    if args.restart:
        for name in (SweepStore.MANIFEST, SweepStore.ROWS):
            if os.path.isfile(os.path.join(out, name)):
                os.remove(os.path.join(out, name))
    client = _dask_client(args.scheduler) if args.scheduler else None
    bar = _Progress(os.path.basename(args.spec), args.quiet)
    failure = None
    try:
        table = sweep(**kwargs, client=client, workers=args.workers, progress=bar, store=out,
                      strict=args.strict)
    except SweepError as err:  # --strict: some runs are unstable or failed; the table is kept
        table, failure = err.table, err
    except ValueError as err:  # a bad grid or sample, or a store of another sweep
        from ..config import ConfigError

        raise (ConfigError if isinstance(err, ConfigError) else InputError)(f"{args.spec}: {err}") from None
    finally:
        if client is not None:
            client.close()
    bar(1.0)
    meta = table.meta
    where = (f"Dask scheduler {args.scheduler}, chunks of {meta['chunk_size']} runs"
             if client is not None else f"{meta['workers']} threads")
    what = (f"grid over {', '.join(meta['parameters'])}" if meta["kind"] == "grid"
            else f"Monte Carlo samples of {', '.join(meta['parameters'])} (seed {meta['seed']})")
    path = table.to_csv(os.path.join(out, f"{stem}.csv"))
    counts = meta["status"]
    status = ", ".join(f"{v} {k}" for k, v in counts.items())
    if args.json:
        from ..analysis.summary import jsonable

        keep = {k: v for k, v in meta.items() if k not in ("base",)}
        print(json.dumps(jsonable({"spec": args.spec, "table": path, "meta": keep,
                                   "metrics": table.metric_statistics()}),
                         indent=2, ensure_ascii=False, allow_nan=False))
    else:
        print(f"{args.spec}: {what}")
    resumed = (f"; {meta['resumed']} found in {out}, {meta['computed']} computed"
               if meta.get("resumed") else "")
    runs = "1 run" if len(table) == 1 else f"{len(table)} runs"
    if not args.json:
        print(f"{runs} ({status}) in {meta['wall_time']:.1f} s on {where}{resumed}")
        print(table.format_metrics())
    if not args.quiet:
        print(f"wrote {path} and {os.path.basename(table.meta_path(path))}", file=sys.stderr)
    if failure is not None:
        raise RuntimeError(f"{args.spec}: {failure} (--strict; the table is in {path})")
    statuses = table["status"].tolist()
    if "ok" not in statuses:  # a sweep that computed nothing is not a success
        i = 0
        text = (f"{args.spec}: none of the {len(table)} runs gave a result; run {i} ({statuses[i]}): "
                f"{table['error'][i]}")
        raise (InputError if all(s in ("invalid", "refused") for s in statuses) else RuntimeError)(text)
    return 0


# ---------------------------------------------------------------------------------------------
# parser


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error message."""

    def error(self, message: str):  # type: ignore[override]
        self.exit(EXIT_USAGE, f"{self.prog}: error: {_one_line(message)} (see {self.prog} --help)\n")


def _positive(text: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (x > 0 and x < float("inf")):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return x


def _count(text: str) -> int:
    try:
        x = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if x < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}")
    return x


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="flexarm", description="Two-link flexible manipulator under adaptive boundary "
                "control (He, Zhang & Jiang 2020), simulated by finite differences.",
                epilog="Run `flexarm COMMAND --help` for the options of a command.")
    from .._version import __version__

    p.add_argument("--version", action="version", version=f"flexarm {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True

    rp = sub.add_parser("reproduce", help="reproduce the paper's Section 5: runs, figures, claims table",
                        description="Run the nominal case (eq. 80-85, rbf) and the comparison case "
                        "(Tables 1-2, rbf and pure boundary control), plus checks of the stated dt "
                        "and dx; write Figs. 3-9, summary.md and summary.json (with the claims "
                        "table) and the TOML configuration and results of every run.")
    rp.add_argument("--out", default="flexarm-output", metavar="DIR",
                    help="output directory (default: %(default)s)")
    rp.add_argument("--quiet", action="store_true", help="no progress on stderr")
    rp.add_argument("--force", action="store_true",
                    help="overwrite the outputs of an earlier reproduction in DIR (without it, existing "
                    "outputs are refused before any run)")
    rp.set_defaults(func=_cmd_reproduce)

    r = sub.add_parser("run", help="run one simulation from a TOML config",
                       description="Run one simulation from a TOML configuration; print its summary; "
                       "write <stem>.npz, <stem>.toml, <stem>_summary.json (and figures with --plots).")
    r.add_argument("config", metavar="CONFIG.toml", help="configuration file (start from `flexarm config`)")
    r.add_argument("--out", default="flexarm-output", metavar="DIR",
                   help="output directory (default: %(default)s)")
    r.add_argument("--plots", action="store_true", help="also write the figures (Figs. 3-8, dashboard)")
    r.add_argument("--quiet", action="store_true", help="no progress on stderr")
    r.add_argument("--json", action="store_true",
                   help="print the summary (and the files written) as JSON on stdout instead of the text")
    r.add_argument("--force", action="store_true",
                   help="overwrite existing <stem>.* outputs in DIR (without it, they are refused before the "
                   "run); a run that fails saves what it recorded as <stem>.partial.npz")
    r.set_defaults(func=_cmd_run)

    c = sub.add_parser("config", help="print a complete, commented TOML config",
                       description="Print a complete, commented TOML configuration on stdout: "
                       "`flexarm config > my.toml`, edit, `flexarm run my.toml`.")
    g = c.add_mutually_exclusive_group()
    g.add_argument("--paper", action="store_true", help="the nominal case, eq. (80)-(85) (default)")
    g.add_argument("--comparison", action="store_true", help="the comparison case, Tables 1-2")
    g.add_argument("--schema", action="store_true",
                   help="print a JSON Schema of the configuration instead (types, ranges, defaults, units)")
    c.set_defaults(func=_cmd_config)

    k = sub.add_parser("check", help="validate a config; print the grid, the explicit limit, the gain condition, the modes",
                       description="Validate a TOML configuration and print the derived grid, the "
                       "state size, the explicit scheme's stability limit and the gain condition (72).")
    k.add_argument("config", metavar="CONFIG.toml", help="configuration file")
    k.add_argument("--json", action="store_true", help="print the report as JSON on stdout")
    k.set_defaults(func=_cmd_check)

    pl = sub.add_parser("plot", help="draw the paper's figures from results files (Figs. 3-8, or Fig. 9 of 2-4 runs)",
                        description="Draw figures from results files written by `flexarm run` or `flexarm "
                        "reproduce`: `paper` draws Figs. 3-8 and the dashboard of one run (the zoom of Figs. "
                        "7-8 from a dense rerun of its first 20 ms); `comparison` draws Fig. 9 and the tip "
                        "deflections of 2 to 4 runs of one case (the first is the reference, e.g. the rbf "
                        "law).")
    pl.add_argument("kind", choices=("paper", "comparison"), help="which figures")
    pl.add_argument("results", metavar="RESULTS.npz", nargs="+", help="results files")
    pl.add_argument("--out", default=os.path.join("flexarm-output", "plots"), metavar="DIR",
                    help="output directory (default: %(default)s)")
    pl.add_argument("--force", action="store_true", help="overwrite existing figures")
    pl.set_defaults(func=_cmd_plot)

    a = sub.add_parser("animate", help="animate the deformed arm of a results file (GIF or MP4)",
                       description="Draw the deformed arm in the plane (joint 1 at the origin, both "
                       "links with their deflections, the payload) for every frame of a results "
                       "file and write a GIF (always available) or an MP4 (needs ffmpeg).")
    a.add_argument("results", metavar="RESULTS.npz", help="results file written by `flexarm run` or "
                   "`flexarm reproduce` (runs/*.npz)")
    a.add_argument("--out", default=None, metavar="FILE.gif|FILE.mp4",
                   help="output file (default: RESULTS with the extension .gif)")
    a.add_argument("--exaggerate", type=_positive, default=1.0, metavar="X",
                   help="multiply the deflections by X (default: 1, true scale)")
    a.add_argument("--fps", type=_positive, default=25.0, help="frames per second (default: %(default)g)")
    a.add_argument("--duration", type=_positive, default=None, metavar="SECONDS",
                   help="animate the first SECONDS of the run, in real time (default: all of it)")
    a.add_argument("--quiet", action="store_true", help="no progress on stderr")
    a.set_defaults(func=_cmd_animate)

    n = sub.add_parser("nominal", help="run only the nominal case (eq. 80-85); print its summary, write figures",
                       description="The quick path: run the paper's nominal case, print its summary "
                       "and write nominal.npz, nominal.toml, nominal_summary.json and its figures.")
    n.add_argument("--out", default="flexarm-output", metavar="DIR",
                   help="output directory (default: %(default)s)")
    n.add_argument("--integrator", choices=("trapezoidal", "explicit", "adaptive"), default="trapezoidal",
                   help="time integrator (explicit uses dt = 4e-4 s, below its stability limit; adaptive "
                        "the default time.rtol and time.atol)")
    n.add_argument("--no-plots", action="store_true", help="skip the figures")
    n.add_argument("--quiet", action="store_true", help="no progress on stderr")
    n.add_argument("--force", action="store_true",
                   help="overwrite existing nominal.* outputs in DIR (without it, they are refused)")
    n.set_defaults(func=_cmd_nominal)

    w = sub.add_parser("sweep", help="run a parameter grid or Monte Carlo samples; write a CSV table",
                       description="Run every configuration of a sweep specification (a parameter grid "
                       "or Monte Carlo samples over dotted config fields) and write one row of summary "
                       "metrics per run as CSV. SPEC.toml: top-level keys base (\"paper\", "
                       "\"comparison\" or a configuration file), metrics, n, seed, chunk_size; tables "
                       "[config] (changes to the base), and [grid] (name = [values]) or [samples] "
                       "(name = [\"uniform\", lo, hi] | [\"normal\", mu, sd] | [n values]). See "
                       "flexarm.sweeps.load_spec for the full format.")
    w.add_argument("spec", metavar="SPEC.toml", help="sweep specification")
    w.add_argument("--out", default=None, metavar="DIR",
                   help="output directory (default: flexarm-output/<SPEC stem>): the table <stem>.csv, "
                   "its <stem>.meta.json, and the store (manifest.json, rows.csv) that receives each run "
                   "as it finishes; rerunning the same command resumes, computing only the missing runs")
    w.add_argument("--restart", action="store_true",
                   help="discard the runs stored in DIR and start over")
    w.add_argument("--strict", action="store_true",
                   help="refuse a point whose configuration is invalid or refused before any run (exit 2), "
                   "and exit 1 after the runs if any is unstable or failed (the table is written); without "
                   "it such points are rows of the table, and the exit status is 0 unless no run gave a "
                   "result")
    w.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run on this Dask scheduler (e.g. tcp://10.0.0.5:8786); needs dask.distributed")
    w.add_argument("--workers", type=_count, default=None, metavar="N",
                   help="threads: on this machine (default: all cores), or per Dask task (default: 1)")
    w.add_argument("--quiet", action="store_true", help="no progress on stderr")
    w.add_argument("--json", action="store_true",
                   help="print how the sweep went (meta, status counts, the table's path, min/median/max of "
                   "each metric) as JSON on stdout instead of the text")
    w.set_defaults(func=_cmd_sweep)
    return p


def main(argv: Optional[List[str]] = None) -> int:
    """Entry point of the ``flexarm`` command; returns the exit status."""
    args = _parser().parse_args(argv)
    old_show = warnings.showwarning
    warnings.showwarning = _show_warning
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print("flexarm: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # stdout closed early (`flexarm config | head`): stop quietly
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return EXIT_FAILURE
    except Exception as err:  # every error ends in one line, unless debugging
        if os.environ.get("FLEXARM_DEBUG"):
            raise
        return _report(err)
    finally:
        warnings.showwarning = old_show


def _report(err: Exception) -> int:
    from ..config import ConfigError
    from ..errors import NumericalInstabilityError

    if isinstance(err, (InputError, ConfigError)):
        status, text = EXIT_USAGE, str(err)
    elif isinstance(err, NumericalInstabilityError):
        status, text = EXIT_FAILURE, f"the simulation failed: {err}"
    elif isinstance(err, ValueError):  # e.g. an explicit dt above the stability limit
        status, text = EXIT_USAGE, str(err)
    elif isinstance(err, OSError):
        name = getattr(err, "filename", None)
        status, text = EXIT_FAILURE, (f"{name}: {err.strerror or err}" if name else str(err))
    elif isinstance(err, RuntimeError):
        status, text = EXIT_FAILURE, str(err)
    else:
        status, text = EXIT_FAILURE, (f"unexpected {type(err).__name__}: {err} "
                                      "(set FLEXARM_DEBUG=1 to see the traceback)")
    print(f"flexarm: error: {_one_line(text)}", file=sys.stderr)
    return status


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
