"""The commands that draw: ``flexarm plot`` and ``flexarm animate``."""
from __future__ import annotations

import os
import sys
import time

from .common import InputError, _load_results, _Progress, _refuse_overwrite, _zoom_run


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
    if not figures:
        kept = sorted(set.intersection(*[set(r.recorded) for r in runs]))
        raise InputError(f"flexarm plot {args.kind}: no figure can be drawn from these results, which hold only "
                         f"{', '.join(kept)} (their runs' time.record left the rest out)")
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
    try:
        path = animate(res, out, exaggerate=args.exaggerate, fps=args.fps, duration=args.duration,
                       progress=lambda i, n: bar(i / n))
    except ValueError as err:  # a bad argument, or results without the fields an animation draws
        raise InputError(f"{args.results}: {err}") from None
    if not args.quiet:
        print(f"wrote {path} ({os.path.getsize(path) / 1e6:.1f} MB) in {time.perf_counter() - t0:.1f} s",
              file=sys.stderr)
    return 0
