"""``flexarm check CONFIG.toml``: validate; grid, explicit limit, gain condition (72), modes, the accuracy of
time.dt on them, expected steps.  A configuration `flexarm run` would refuse (an explicit time.dt above the
stability limit) is reported invalid, exit status 2, as the run's refusal is."""
from __future__ import annotations

import json
import math
import warnings
from typing import Optional

from ..accuracy import frequency_errors, verdict
from ..config_sections import DOP853_STABILITY, ERROR_CONTROLLED
from ..studies.batch import one_line as _one_line  # the one form of a message on one line
from .common import _load_config

#: Largest state for which `flexarm check` computes the modes (a dense eigenproblem, O(n³)).
MODES_MAX_STATE = 2000
#: Share of time.duration that `flexarm check` integrates to estimate an adaptive run's steps, and
#: the most wall time it spends on it (s).
PILOT_SHARE = 0.1
PILOT_SECONDS = 5.0


def _dop853_bound(cfg, found) -> Optional[dict]:
    """dop853's stable step on the closed loop at rest, DOP853_STABILITY / |lambda|max, about its average
    step where stability holds it (None for another integrator, or without the modes)."""
    if cfg.time.integrator != "dop853" or found is None or not len(found.eigenvalues):
        return None
    lam = float(max(abs(complex(v)) for v in found.eigenvalues))
    return {"lambda": lam, "step": DOP853_STABILITY / lam} if lam > 0 else None


def _expected_steps(cfg) -> dict:
    """The steps a run of cfg takes: duration/dt for the fixed-step schemes; for the adaptive one,
    counted over a pilot run of the first PILOT_SHARE of the duration and extrapolated."""
    import math
    import time as _time

    from ..simulator import Simulator

    grid = int(math.ceil(cfg.time.duration / cfg.time.dt - 1e-9))
    if cfg.time.integrator not in ERROR_CONTROLLED:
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


def _accuracy(cfg, found) -> list:
    """How time.dt resolves the lowest modes found (flexarm.accuracy); [] without them."""
    return [] if found is None else frequency_errors(cfg.time.integrator, cfg.time.dt, found.omega)


def accuracy_warning(cfg, found) -> str:
    """The accuracy guard's warning (flexarm.accuracy.verdict: every payload of a schedule), or '' (also
    where no modes were found)."""
    return "" if found is None else verdict(cfg)


def _cmd_check(args) -> int:
    from ..errors import AccuracyWarning

    with warnings.catch_warnings():  # the command reports the accuracy in its own table
        warnings.simplefilter("ignore", AccuracyWarning)
        return _check(args)


def _check(args) -> int:
    from ..config import GainConditionWarning, describe, ignored_fields
    from ..plants import get_plant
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

        rows, row_bytes, work = cfg.memory_estimate()
        gain = None
        plant = get_plant(cfg.kind)
        condition = plant.gain_condition
        if condition is not None and cfg.controller.kind in condition.laws:
            k5, bound, satisfied = condition.value(cfg)
            gain = {"k5": k5, "bound": bound, "satisfied": satisfied}
        grid = {name: n for name, n in cfg.cells.items()}
        grid.update({f"h{name[1:]}": cfg.grid.spacing(length) for name, length in zip(plant.cell_names,
                                                                                      plant.lengths(cfg))})
        grid["dx"] = cfg.grid.dx
        problems = [] if stable or cfg.time.integrator != "explicit" else [
            f"time.dt = {cfg.time.dt:g} s is above the explicit scheme's stability limit {limit:.4g} s: "
            "flexarm run refuses it"]
        report = {
            "config": args.config, "valid": not problems, "problems": problems, "plant": cfg.kind,
            "controller": cfg.controller.kind,
            "integrator": cfg.time.integrator,
            "grid": grid,
            "n_state": cfg.n_state,
            "records": {"rows": rows, "bytes": rows * row_bytes},
            "workspace_bytes": work,
            "explicit_stability_limit": limit, "dt": cfg.time.dt, "dt_stable_explicit": stable,
            "expected_steps": _expected_steps(cfg),
            "gain_condition": gain,
            "modes": None,
            "accuracy": _accuracy(cfg, found),
            "ignored": ignored_fields(cfg),
            "dop853_step_bound": _dop853_bound(cfg, found),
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
        return 0 if not problems else 2
    invalid = cfg.time.integrator == "explicit" and not stable
    print(f"{args.config}: {'INVALID for flexarm run (below)' if invalid else 'valid'}")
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
    status = 2 if invalid else 0
    if found is None:
        print(f"modes: not computed ({cfg.n_state} states; the dense eigen-analysis is done up to "
              f"{MODES_MAX_STATE}: flexarm.analysis.modes computes them on request)")
        return status
    import numpy as np

    print("modes of the closed loop at rest at the target (linearised):")
    print(found.table())
    accuracy = _accuracy(cfg, found)
    if accuracy:
        scheme = ("(2/dt) atan(ω dt/2)/ω − 1, trapezoidal: negative, slower" if cfg.time.integrator == "trapezoidal"
                  else "(2/dt) asin(ω dt/2)/ω − 1, explicit: positive, faster")
        print(f"accuracy of time.dt = {cfg.time.dt:g} s on these modes (relative frequency error {scheme}):")
        for a in accuracy:
            print(f"  mode {a['mode']}: {a['steps_per_period']:.4g} steps per period, frequency error "
                  f"{a['frequency_error']:.2g}")
        warning = accuracy_warning(cfg, found)
        if warning:
            print(f"warning: {warning}")
    elif cfg.time.integrator in ERROR_CONTROLLED:
        blocks = "".join(f", time.{f} = {{{', '.join(f'{k} = {v:g}' for k, v in getattr(cfg.time, f).items())}}}"
                         for f in ("rtol_blocks", "atol_blocks") if getattr(cfg.time, f))
        print(f"accuracy: set by time.rtol = {cfg.time.rtol:g}, time.atol = {cfg.time.atol:g}{blocks} "
              f"({cfg.time.integrator}: error-controlled steps)")
        stable_step = _dop853_bound(cfg, found)
        if stable_step is not None:
            print(f"dop853: its stability holds its steps near {DOP853_STABILITY:g} / |λ|max = "
                  f"{stable_step['step']:.4g} s on average (the fastest mode, |λ| = {stable_step['lambda']:.5g} "
                  f"1/s; single steps may exceed it, and the error control brings them back): about "
                  f"{math.ceil(cfg.time.duration / stable_step['step'])} steps")
    if found.unstable:
        k = int(np.argmax(found.growth)) if found.growth.size else -1
        where = (f"the mode at {found.omega[k]:.6g} rad/s ({found.hz[k]:.5g} Hz) grows at "
                 f"Re λ = {found.growth[k]:.3g} 1/s" if k >= 0 and found.growth[k] > found.tolerance
                 else f"an eigenvalue has Re λ = {float(np.max(found.eigenvalues.real)):.3g} 1/s")
        print(f"warning: the linearised closed loop is unstable at the target: {where}")
    return status
