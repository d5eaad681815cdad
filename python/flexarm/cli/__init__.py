"""The ``flexarm`` command (also ``python -m flexarm``).

    flexarm reproduce [--out DIR] [--force] [--quiet]  the paper's Section 5: runs, figures, claims table
    flexarm run CONFIG.toml [--out DIR] [--plots] [--force] [--quiet]
    flexarm config [--paper | --comparison] [--plant KIND]  a complete, commented TOML configuration
    flexarm check CONFIG.toml                        validate; grid, explicit limit, gain condition (72), modes
    flexarm plot {paper,comparison} RESULTS.npz ... [--out DIR] [--force]
    flexarm animate RESULTS.npz [--out arm.gif|arm.mp4] [--exaggerate X] [--fps F] [--duration T]
    flexarm nominal [--out DIR] [--integrator ...] [--no-plots] [--force] [--quiet]
    flexarm sweep SPEC.toml [--out DIR] [--restart] [--strict] [--scheduler ADDRESS] [--workers N] [--quiet]

Progress goes to stderr, results to stdout.  Every error prints one line ``flexarm: error: ...`` on
stderr: exit status 2 for bad input (usage, file, configuration value or key), 1 when a run or an
encoder fails.  Set ``FLEXARM_DEBUG=1`` to get the traceback of an unexpected error instead.

This module is the parser and :func:`main`; the commands are one module per group: ``run`` (reproduce,
nominal, run, config), ``check``, ``figures`` (plot, animate) and ``sweep``, on what they share in ``common``.
"""
from __future__ import annotations

import argparse
import os
import sys
import warnings
from typing import List, Optional

from ..config_sections import INTEGRATORS
from ..studies.batch import one_line as _one_line  # the one form of a message on one line

from .check import _cmd_check, _expected_steps  # noqa: F401  (the commands, by group)
from .common import (EXIT_FAILURE, EXIT_USAGE, MAX_TOML_BYTES, ZOOM_DURATION, InputError, _load_config,  # noqa: F401
                     _load_results, _log, _outputs, _Progress, _read_toml_file, _refuse_overwrite, _show_warning,
                     _simulate, _write_outputs, _zoom_run)
from .figures import _cmd_animate, _cmd_plot
from .run import _cmd_config, _cmd_nominal, _cmd_reproduce, _cmd_run
from .sweep import _cmd_sweep, _dask_client, _load_spec  # noqa: F401

__all__ = ["main"]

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
    from ..plants import DEFAULT_PLANT, PLANTS

    plants = "; ".join(f"{kind}: {entry.summary}" + (", the default" if kind == DEFAULT_PLANT else "")
                       for kind, entry in PLANTS.items())
    p = _Parser(prog="flexarm", description="Flexible manipulators as PDEs under boundary control, simulated by finite "
                f"differences. The plants (plant.kind): {plants}.",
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
    r.add_argument("--plots", action="store_true", help="also write the figures (the paper's Figs. 3-8 and the dashboard; the single link's own)")
    r.add_argument("--controller", default=None, metavar="FILE.py:Class",
                   help="a law of your own (a flexarm.controllers.Controller subclass, built as Class(cfg): it reads "
                   "its parameters from [controller.params]) instead of controller.kind")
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
    c.add_argument("--plant", default=DEFAULT_PLANT, metavar="KIND",
                   help=f"the plant: {', '.join(PLANTS)} (default: {DEFAULT_PLANT}; docs/plants.md)")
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
                       description="Draw the deformed arm in the plane (the first joint or the hub at the origin, "
                       "every link with its deflection, the payload) for every frame of a results "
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
    n.add_argument("--integrator", choices=INTEGRATORS, default="trapezoidal",
                   help="time integrator (explicit uses dt = 4e-4 s, below its stability limit; the "
                        "error-controlled ones the default time.rtol and time.atol)")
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
    w.add_argument("--controller", default=None, metavar="FILE.py:Class",
                   help="a law of your own, built for each run as Class(cfg), so that a grid over "
                   "controller.params.NAME varies its parameters (local runs only)")
    w.add_argument("--quiet", action="store_true", help="no progress on stderr")
    w.add_argument("--json", action="store_true",
                   help="print how the sweep went (meta, status counts, the table's path, min/median/max of "
                   "each metric) as JSON on stdout instead of the text")
    w.set_defaults(func=_cmd_sweep)
    return p


def main(argv: Optional[List[str]] = None) -> int:
    """Entry point of the ``flexarm`` command; returns the exit status."""
    args = _parser().parse_args(argv)
    if sys.stdout is None:  # started with stdout closed (`flexarm run ... >&-`): files are still written
        if args.command == "config" or getattr(args, "json", False):
            what = "config" if args.command == "config" else f"{args.command} --json"
            print(f"flexarm: error: stdout is closed, and flexarm {what} writes its result there: redirect it to "
                  f"a file (flexarm {what} ... > {'my.toml' if args.command == 'config' else 'report.json'})",
                  file=sys.stderr)
            return EXIT_USAGE
        sys.stdout = open(os.devnull, "w")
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
