"""The commands that run: ``flexarm reproduce``, ``nominal``, ``run`` and ``config``."""
from __future__ import annotations

import json
import os
import sys
import warnings

from ..config_sections import ERROR_CONTROLLED
from .common import (InputError, _check_out, _load_config, _log, _outputs, _Progress, _refuse_overwrite, _simulate,
                     _write_outputs)


def _cmd_reproduce(args) -> int:
    import matplotlib

    matplotlib.use("Agg")
    from ..studies.reproduce import reproduce

    _check_out(args.out)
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
    from ..analysis.summary import format_summary, summarize
    from ..config import paper_config

    cfg = paper_config()
    if args.integrator == "explicit":
        cfg = cfg.replace(**{"time.integrator": "explicit", "time.dt": 4e-4})
    elif args.integrator in ERROR_CONTROLLED:
        cfg = cfg.replace(**{"time.integrator": args.integrator})
    _check_out(args.out)
    _refuse_overwrite(_outputs(args.out, "nominal", not args.no_plots), args.force)
    res = _simulate(cfg, "nominal case (eq. 80-85)", args.quiet, out=args.out, stem="nominal")
    print("Paper nominal case, eq. (80)-(85): rbf controller, "
          f"{cfg.time.integrator} integrator, dt = {cfg.time.dt:g} s, {_cells(cfg)}")
    print(format_summary(summarize(res), res.config.kind))
    _write_outputs(res, args.out, "nominal", not args.no_plots, args.quiet)
    return 0


def _cmd_run(args) -> int:
    from ..errors import AccuracyWarning

    with warnings.catch_warnings():  # the command says it in its own words (below)
        warnings.simplefilter("ignore", AccuracyWarning)
        return _run(args)


def _run(args) -> int:
    from ..analysis.summary import format_summary, summarize

    from ..config import ignored_fields
    from ..accuracy import RUN_MAX_STATE, verdict

    cfg = _load_config(args.config)
    own_law = args.controller is not None  # a law of your own: controller.kind's fields and modes do not apply
    for name, why in ignored_fields(cfg).items():  # on stderr: the summary on stdout stays as it was
        if not (own_law and name.startswith("controller.")):
            print(f"{args.config}: note: {name} is ignored ({why})", file=sys.stderr)
    if not own_law and cfg.n_state <= RUN_MAX_STATE and cfg.time.integrator not in ERROR_CONTROLLED:
        warning = verdict(cfg)  # every payload of a schedule, as flexarm check
        if warning:
            print(f"{args.config}: warning: {warning}", file=sys.stderr)
    stem = os.path.splitext(os.path.basename(args.config))[0]
    written_config = os.path.join(args.out, f"{stem}.toml")
    if os.path.exists(written_config) and os.path.samefile(written_config, args.config):
        raise InputError(f"--out {args.out} would write the run's configuration over {args.config} itself: "
                         "use --out another directory")
    _check_out(args.out)
    _refuse_overwrite(_outputs(args.out, stem, args.plots), args.force)
    res = _simulate(cfg, os.path.basename(args.config), args.quiet, source=args.config, out=args.out,
                    stem=stem, controller=args.controller)
    if args.json:
        from ..analysis.summary import jsonable

        written = _write_outputs(res, args.out, stem, args.plots, True)
        print(json.dumps(jsonable({"config": args.config, "summary": summarize(res), "files": written}),
                         indent=2, ensure_ascii=False, allow_nan=False))
        return 0
    law = res.diagnostics.get("controller") or cfg.controller.kind
    print(f"{args.config}: {law} controller, {cfg.time.integrator} integrator, "
          f"dt = {cfg.time.dt:g} s, {_cells(cfg)}")
    print(format_summary(summarize(res), res.config.kind))
    _write_outputs(res, args.out, stem, args.plots, args.quiet)
    return 0


def _cells(cfg) -> str:
    """The grid's cells in words: ``N1 = 10, N2 = 13`` for the default plant, ``plant 'single_link', N = 13``
    for another."""
    from ..plants import DEFAULT_PLANT

    cells = ", ".join(f"{name} = {n}" for name, n in cfg.cells.items())
    return cells if cfg.kind == DEFAULT_PLANT else f"plant {cfg.kind!r}, {cells}"


def _cmd_config(args) -> int:
    from .. import _core
    from ..config import PLANT_KINDS, Config
    from ..plants import DEFAULT_PLANT

    plant = getattr(args, "plant", DEFAULT_PLANT)
    if plant not in PLANT_KINDS:
        raise InputError(f"--plant {plant!r} is not valid: expected one of {', '.join(PLANT_KINDS)}")
    if args.paper and plant != DEFAULT_PLANT:
        raise InputError(f"--paper is the nominal case of plant.kind = {DEFAULT_PLANT!r}: not with --plant {plant}")
    cases = _core.PLANTS[plant]["cases"]
    if args.comparison and "comparison" not in cases:
        having = [kind for kind, entry in _core.PLANTS.items() if "comparison" in entry["cases"]]
        raise InputError(f"--comparison is a case of plant.kind = {' or '.join(map(repr, having))}: not with "
                         f"--plant {plant}")
    if args.schema:
        from ..config import json_schema

        print(json.dumps(json_schema(plant), indent=2, ensure_ascii=False))
        return 0
    # the plant's named case (its registry entry's, in the core), or its defaults
    cfg = Config.from_dict(cases["comparison"] if args.comparison else {"plant": {"kind": plant}})
    sys.stdout.write(cfg.to_toml())
    return 0

