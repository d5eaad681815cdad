"""``flexarm sweep SPEC.toml``: a sweep from its specification file, resumable, locally or on Dask."""
from __future__ import annotations

import json
import os
import sys

from ..studies.batch import one_line as _one_line  # the one form of a message on one line
from .common import InputError, _law_factory, _Progress, _read_toml_file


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

    from ..studies.sweeps import SweepError, sweep

    kwargs = _load_spec(args.spec)
    if args.controller is not None:
        if args.scheduler:
            raise InputError("--controller runs the sweep on this machine's threads: it cannot be combined with "
                             "--scheduler")
        kwargs["controller"] = _law_factory(args.controller)
    stem = os.path.splitext(os.path.basename(args.spec))[0]
    out = args.out or os.path.join("flexarm-output", stem)
    if os.path.splitext(out)[1].lower() == ".csv" or (os.path.exists(out) and not os.path.isdir(out)):
        raise InputError(f"--out {out}: expected a directory (it receives {stem}.csv, its "
                         f"{stem}.meta.json and the store that lets a rerun resume)")
    client = _dask_client(args.scheduler) if args.scheduler else None
    bar = _Progress(os.path.basename(args.spec), args.quiet)
    failure = None
    try:
        # --restart discards the store under its lock (a store a live sweep holds is refused, untouched)
        table = sweep(**kwargs, client=client, workers=args.workers, progress=bar, store=out,
                      strict=args.strict, restart=bool(args.restart))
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
    try:
        path = table.to_csv(os.path.join(out, f"{stem}.csv"))
    except OSError as err:  # e.g. a finished store read from read-only media: the table cannot be written there
        raise InputError(f"--out {out}: cannot write {stem}.csv there ({err.strerror or err}): use another "
                         "--out, or copy the store to a writable directory") from None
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
