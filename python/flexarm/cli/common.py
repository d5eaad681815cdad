"""What the commands share: messages, progress, reading inputs, one simulation with its outputs."""
from __future__ import annotations

import json
import os
import sys
from typing import Callable, List, Optional

from ..studies.batch import one_line as _one_line  # the one form of a message on one line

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


def _check_out(out: str) -> None:
    """Before any run: --out is a directory that exists or can be made, and is writable."""
    probe = os.path.abspath(out)
    while not os.path.exists(probe):  # the first part of the path that exists must be a writable directory
        parent = os.path.dirname(probe)
        if parent == probe:
            break
        probe = parent
    if os.path.lexists(out) and not os.path.exists(out):
        raise InputError(f"--out {out} is a dangling link: expected a directory")
    if not os.path.isdir(probe):
        raise InputError(f"--out {out} is not valid: {probe} is not a directory")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise InputError(f"--out {out} is not writable ({probe}): choose another directory")


def _outputs(out: str, stem: str, plots: bool) -> List[str]:
    """What _write_outputs writes (the figures by their prefix)."""
    paths = [os.path.join(out, f"{stem}{ext}") for ext in (".npz", ".toml", "_summary.json")]
    if plots and os.path.isdir(out):
        paths += [os.path.join(out, f) for f in sorted(os.listdir(out))
                  if f.startswith(f"{stem}_") and f.endswith(".png")]
    return paths


def _law_factory(spec: str):
    """``cfg -> Class(cfg)`` for the law ``FILE.py:Class`` (flexarm.controllers.load_law), or an InputError."""
    from ..control.controllers import load_law

    try:
        cls = load_law(spec)
    except ValueError as err:
        raise InputError(f"--controller: {err}") from None

    def factory(cfg):
        return cls(cfg)

    factory.__name__ = cls.__name__
    return factory


def _simulate(cfg, label: str, quiet: bool, source: str = "", out: Optional[str] = None,
              stem: str = "run", controller: Optional[str] = None):
    from ..errors import NumericalInstabilityError
    from ..simulator import Simulator

    try:
        sim = Simulator(cfg, controller=None if controller is None else _law_factory(controller)(cfg))
    except ValueError as err:  # e.g. an unstable explicit time.dt
        raise InputError(f"{source}: {err}" if source else str(err)) from None
    try:
        res = sim.run(progress=_Progress(label, quiet))
    except KeyboardInterrupt as err:  # Ctrl-C: keep what was recorded too, marked as partial
        partial = getattr(err, "partial_results", None)
        if out is not None and partial is not None and len(partial) > 0:
            partial.diagnostics.update(partial=True, error="interrupted", failure_time=float(partial.t[-1]))
            os.makedirs(out, exist_ok=True)
            path = partial.save(os.path.join(out, f"{stem}.partial.npz"))
            print(f"flexarm: the {len(partial)} records up to t = {partial.t[-1]:.6g} s are saved, marked partial, "
                  f"in {path}", file=sys.stderr)
        raise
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

        figures = paper_figures(res, _zoom_run(res))
        if not figures:
            print(f"note: --plots drew no figure: the run's time.record = {list(res.config.time.record)!r} keeps "
                  f"none of the fields the figures draw", file=sys.stderr)
        written += save_figures(figures, out, prefix=f"{stem}_")
    if not quiet:
        print(f"wrote {len(written)} files to {out}{os.sep}", file=sys.stderr)
    return written
