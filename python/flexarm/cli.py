"""Command line: ``flexarm nominal`` runs the paper's nominal case, prints its summary and writes figures.

    flexarm nominal [--out DIR] [--integrator trapezoidal|explicit] [--no-plots] [--quiet]
    flexarm run CONFIG.toml [--out DIR] [--plots] [--quiet]
    flexarm config [--paper | --comparison]
    flexarm check CONFIG.toml

Errors print one line and exit with status 2; ``python -m flexarm`` works too.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from typing import List, Optional

__all__ = ["main"]


class _Progress:
    """A one-line progress bar on stderr (silent when quiet or not a terminal and CI-free)."""

    def __init__(self, label: str, quiet: bool) -> None:
        self.label = label
        self.quiet = quiet
        self.start = time.perf_counter()
        self.last = -1

    def __call__(self, fraction: float) -> None:
        if self.quiet:
            return
        pct = int(fraction * 100)
        if pct == self.last:
            return
        self.last = pct
        bar = "#" * (pct // 4)
        sys.stderr.write(f"\r{self.label:<28} [{bar:<25}] {pct:3d}%  {time.perf_counter() - self.start:5.1f} s")
        if fraction >= 1.0:
            sys.stderr.write("\n")
        sys.stderr.flush()


def _simulate(cfg, label: str, quiet: bool):
    from .simulator import Simulator

    sim = Simulator(cfg)
    return sim.run(progress=_Progress(label, quiet))


def _write_outputs(res, out: str, stem: str, plots: bool, quiet: bool) -> List[str]:
    from .summary import summarize

    os.makedirs(out, exist_ok=True)
    written = [res.save(os.path.join(out, f"{stem}.npz"))]
    cfg_path = os.path.join(out, f"{stem}.toml")
    res.config.save(cfg_path)
    written.append(cfg_path)
    summary_path = os.path.join(out, f"{stem}_summary.json")
    with open(summary_path, "w", encoding="utf-8") as fh:
        json.dump(summarize(res), fh, indent=2, default=float)
    written.append(summary_path)
    if plots:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        from .plot import paper_figures

        for name, fig in paper_figures(res).items():
            path = os.path.join(out, f"{stem}_{name}.png")
            fig.savefig(path, dpi=130)
            plt.close(fig)
            written.append(path)
    if not quiet:
        print(f"wrote {len(written)} files to {out}/")
    return written


def _cmd_nominal(args) -> int:
    from .config import paper_config
    from .summary import format_summary, summarize

    cfg = paper_config()
    if args.integrator == "explicit":
        cfg = cfg.replace(**{"time.integrator": "explicit", "time.dt": 4e-4})
    res = _simulate(cfg, "nominal case (eq. 80-85)", args.quiet)
    print("Paper nominal case, eq. (80)-(85): rbf controller, "
          f"{cfg.time.integrator} integrator, dt = {cfg.time.dt:g} s, N1 = {cfg.N1}, N2 = {cfg.N2}")
    print(format_summary(summarize(res)))
    _write_outputs(res, args.out, "nominal", not args.no_plots, args.quiet)
    return 0


def _cmd_run(args) -> int:
    from .config import Config
    from .summary import format_summary, summarize

    cfg = Config.load(args.config)
    res = _simulate(cfg, os.path.basename(args.config), args.quiet)
    print(format_summary(summarize(res)))
    stem = os.path.splitext(os.path.basename(args.config))[0]
    _write_outputs(res, args.out, stem, args.plots, args.quiet)
    return 0


def _cmd_config(args) -> int:
    from .config import comparison_config, paper_config

    cfg = comparison_config() if args.comparison else paper_config()
    sys.stdout.write(cfg.to_toml())
    return 0


def _cmd_check(args) -> int:
    from .config import Config, describe
    from .simulator import Simulator

    cfg = Config.load(args.config)
    print(describe(cfg))
    explicit = cfg.replace(**{"time.integrator": "explicit"})
    limit = Simulator(explicit, check_stability=False).stability_limit()
    verdict = "ok" if cfg.time.dt <= limit else "too large for the explicit scheme"
    print(f"explicit stability limit: {limit:.4g} s (time.dt = {cfg.time.dt:g} s: {verdict})")
    return 0


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="flexarm", description="Two-link flexible manipulator under adaptive "
                                "boundary control (He, Zhang & Jiang 2020), simulated by finite differences.")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    n = sub.add_parser("nominal", help="run the paper's nominal case (eq. 80-85), print its summary, write figures")
    n.add_argument("--out", default="flexarm-output", help="output directory (default: %(default)s)")
    n.add_argument("--integrator", choices=("trapezoidal", "explicit"), default="trapezoidal",
                   help="time integrator (explicit uses dt = 4e-4 s, below its stability limit)")
    n.add_argument("--no-plots", action="store_true", help="skip the figures")
    n.add_argument("--quiet", action="store_true", help="no progress bar")
    n.set_defaults(func=_cmd_nominal)
    r = sub.add_parser("run", help="run one simulation from a TOML config")
    r.add_argument("config", help="TOML file (start from `flexarm config`)")
    r.add_argument("--out", default="flexarm-output", help="output directory (default: %(default)s)")
    r.add_argument("--plots", action="store_true", help="also write the standard figures")
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    r.set_defaults(func=_cmd_run)
    c = sub.add_parser("config", help="print a complete, commented TOML config")
    g = c.add_mutually_exclusive_group()
    g.add_argument("--paper", action="store_true", help="the nominal case, eq. (80)-(85) (default)")
    g.add_argument("--comparison", action="store_true", help="the comparison case, Tables 1-2")
    c.set_defaults(func=_cmd_config)
    k = sub.add_parser("check", help="validate a config; print the grid, the explicit limit, the gain condition")
    k.add_argument("config", help="TOML file")
    k.set_defaults(func=_cmd_check)
    return p


def main(argv: Optional[List[str]] = None) -> int:
    """Entry point of the ``flexarm`` command."""
    args = _parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print("flexarm: interrupted", file=sys.stderr)
        return 130
    except (ValueError, OSError, RuntimeError) as err:
        print(f"flexarm: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
