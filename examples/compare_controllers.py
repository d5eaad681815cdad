"""Compare a controller of your own with the paper's law on the same configuration.

Runs the paper's adaptive law (the built-in ``rbf`` controller, (31)-(41)) and a Python controller on
the same plant, grid and integrator, then writes into ``--out``::

    comparison.png        the paper-style Fig. 9: (a) joint angles, (b) a(t) and both estimates,
                          (c), (d) the deflection surfaces of the paper's law
    tip_deflections.png   both runs' tip deflections, linear and on a log scale
    summary.md            a markdown table of both runs' metrics (flexarm.summary)
    summary.json          the full summaries
    runs/paper.npz, runs/<name>.npz, config.toml

The controller is given as ``FILE.py:ClassName`` or ``package.module:ClassName``; the class is called
with the configuration (``ClassName(cfg)``) and must be a ``flexarm.controllers.Controller``::

    python examples/compare_controllers.py                                   # examples/my_controller.py
    python examples/compare_controllers.py --controller mylaws.py:MyLaw --case nominal --duration 5
    python examples/compare_controllers.py --config my.toml --out my-comparison
"""
from __future__ import annotations

import argparse
import copy
import json
import math
import os
import re
import sys
import time
from typing import Dict, List, Tuple

import flexarm
from flexarm.controllers import load_law
from flexarm.summary import jsonable, summarize

HERE = os.path.dirname(os.path.abspath(__file__))
DEFAULT_CONTROLLER = os.path.join(HERE, "my_controller.py") + ":GradientBoundaryController"

#: Rows of the summary table: (key of flexarm.summary.summarize, label, unit).
ROWS: Tuple[Tuple[str, str, str], ...] = (
    ("settling_time_theta1", "2 % settling time θ1", "s"),
    ("settling_time_theta2", "2 % settling time θ2", "s"),
    ("final_error_theta1", "final error e1", "rad"),
    ("final_error_theta2", "final error e2", "rad"),
    ("peak_tip_deflection_1", "peak \\|u1(L1)\\|", "m"),
    ("peak_tip_deflection_2", "peak \\|u2(L2)\\|", "m"),
    ("residual_tip_deflection_1", "max \\|u1(L1)\\| over the last 1 s", "m"),
    ("residual_tip_deflection_2", "max \\|u2(L2)\\| over the last 1 s", "m"),
    ("peak_tau1", "peak \\|τ1\\|", "N m"),
    ("peak_tau2", "peak \\|τ2\\|", "N m"),
    ("peak_tau1_after_0.01s", "peak \\|τ1\\| after 10 ms", "N m"),
    ("peak_tau2_after_0.01s", "peak \\|τ2\\| after 10 ms", "N m"),
    ("peak_f1", "peak \\|f1\\|", "N"),
    ("peak_f2", "peak \\|f2\\|", "N"),
    ("a_hat_tracking_time", "\\|a − â\\| ≤ 2 % of a from", "s"),
    ("final_a", "final a (the true value)", "kg"),
    ("final_a_hat", "final â", "kg"),
    ("V_final", "final Lyapunov V", "J"),
    ("wall_time", "wall time of the run", "s"),
)


def load_controller(spec: str):
    """The class named by ``FILE.py:ClassName`` or ``module:ClassName`` (flexarm.controllers.load_law)."""
    return load_law(spec)


def relabel(fig, mapping: Dict[str, str]) -> None:
    """Replace substrings in every text of ``fig`` (titles, labels, legends), all at once."""
    import matplotlib.text

    pattern = re.compile("|".join(re.escape(k) for k in sorted(mapping, key=len, reverse=True)))
    for text in fig.findobj(matplotlib.text.Text):
        old = text.get_text()
        new = pattern.sub(lambda match: mapping[match.group(0)], old)
        if new != old:
            text.set_text(new)


def _cell(value, unit: str) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "never"
    return f"{value:.4g} {unit}"


def summary_table(paper: Dict, user: Dict, name: str) -> List[str]:
    """Markdown rows comparing two summaries of :func:`flexarm.summary.summarize`."""
    lines = [f"| metric | paper's law (rbf) | {name} |", "|---|---|---|"]
    for key, label, unit in ROWS:
        if key in paper or key in user:
            lines.append(f"| {label} | {_cell(paper.get(key), unit)} | {_cell(user.get(key), unit)} |")
    return lines


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description="Compare a Python controller with the paper's law.")
    parser.add_argument("--controller", default=DEFAULT_CONTROLLER,
                        help="FILE.py:ClassName or module:ClassName (default: examples/my_controller.py:"
                             "GradientBoundaryController)")
    parser.add_argument("--case", choices=("comparison", "nominal"), default="comparison",
                        help="the paper's comparison case of Tables 1-2 (Fig. 9, default) or its nominal case")
    parser.add_argument("--config", help="a TOML configuration instead of --case")
    parser.add_argument("--duration", type=float, help="simulated seconds (default: the configuration's)")
    parser.add_argument("--out", default="compare-output", help="output directory (default compare-output)")
    parser.add_argument("--force", action="store_true", help="overwrite the files of an earlier comparison in --out")
    args = parser.parse_args(argv)

    try:
        cls = load_controller(args.controller)
    except ValueError as err:
        parser.error(str(err))
    if args.config:
        cfg = flexarm.Config.load(args.config)
    else:
        cfg = flexarm.comparison_config() if args.case == "comparison" else flexarm.paper_config()
    if args.duration is not None:
        if not args.duration > 0:
            parser.error(f"--duration must be > 0, got {args.duration}")
        cfg = cfg.replace(**{"time.duration": args.duration,
                             "time.record_every": min(cfg.time.record_every, args.duration)})
    cfg = cfg.replace(**{"controller.kind": "rbf"})
    name = cls.__name__
    outputs = [os.path.join(args.out, f) for f in ("config.toml", "comparison.png", "tip_deflections.png",
                                                   "summary.md", "summary.json",
                                                   os.path.join("runs", "paper.npz"), os.path.join("runs", f"{name}.npz"))]
    existing = [p for p in outputs if os.path.exists(p)]
    if existing and not args.force:
        parser.error(f"{existing[0]} exists (and {len(existing) - 1} more of this comparison's files): "
                     "pass --force to overwrite them, or choose another --out")

    print(f"paper's law (rbf) on {args.config or args.case}, {cfg.time.duration:g} s ...", flush=True)
    start = time.perf_counter()
    paper = flexarm.Simulator(cfg).run()
    print(f"  {time.perf_counter() - start:.2f} s", flush=True)
    controller = cls(cfg)
    print(f"{name} (oracle a(t): {'used' if controller.uses_oracle else 'not used'}) ...", flush=True)
    start = time.perf_counter()
    user = flexarm.Simulator(cfg, controller=controller).run()
    print(f"  {time.perf_counter() - start:.2f} s", flush=True)

    os.makedirs(os.path.join(args.out, "runs"), exist_ok=True)
    cfg.save(os.path.join(args.out, "config.toml"))
    paper.save(os.path.join(args.out, "runs", "paper.npz"))
    user.save(os.path.join(args.out, "runs", f"{name}.npz"))

    from flexarm import plot

    # The figures label a run by its controller.kind; give the user's run the placeholder kind
    # "boundary" for plotting only, then rename that label to the controller's name.
    shown = copy.copy(user)  # (a shallow copy: a run whose time.record left fields out has no attribute for them)
    shown.config = cfg.replace(**{"controller.kind": "boundary"})
    figures = {"comparison": plot.comparison(paper, shown),
               "tip_deflections": plot.tip_deflection_comparison(paper, shown)}
    for fig in figures.values():
        relabel(fig, {"pure boundary control": name, "pure boundary": name, "RBF": "paper's RBF"})
    p = cfg.plant
    figures["comparison"].suptitle(f"{name} against the paper's RBF law (L1 = {p.L1:g} m, L2 = {p.L2:g} m, "
                                   f"m2 = {p.m2:g} kg, mt = {p.mt:g} kg)")
    paths = plot.save_figures(figures, args.out)

    s_paper, s_user = summarize(paper), summarize(user)
    lines = [f"# {name} against the paper's law", "",
             f"Configuration: {args.config or args.case + ' case'} ({cfg.time.integrator}, dt = {cfg.time.dt:g} s, "
             f"{cfg.time.duration:g} s, N1 = {cfg.N1}, N2 = {cfg.N2}); `config.toml` holds it exactly. "
             f"{name} {'reads' if controller.uses_oracle else 'does not read'} the oracle a(t).", ""]
    lines += summary_table(s_paper, s_user, name)
    lines.append("")
    with open(os.path.join(args.out, "summary.md"), "w", encoding="utf-8") as fh:
        fh.write("\n".join(lines))
    with open(os.path.join(args.out, "summary.json"), "w", encoding="utf-8") as fh:
        json.dump(jsonable({"controller": name, "uses_oracle": controller.uses_oracle,
                            "paper": s_paper, name: s_user}), fh, indent=2, ensure_ascii=False, allow_nan=False)
        fh.write("\n")
    print("\n".join(lines[4:]))
    print("wrote", *paths, os.path.join(args.out, "summary.md"), os.path.join(args.out, "summary.json"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
