"""Section 5 of He, Zhang & Jiang (2020) in one call: the runs, the figures, the claims table.

:func:`reproduce` (the ``flexarm reproduce`` command) runs

* ``nominal`` -- the nominal case, eq. (80)-(85), with the ``rbf`` controller (Figs. 3-8);
* ``nominal_start`` -- the same over its first 20 ms, recorded at every step (zoom of Figs. 7-8);
* ``comparison_rbf``, ``comparison_boundary``, ``comparison_adaptive``, ``comparison_identifier`` --
  the case of Tables 1-2 with the ``rbf`` law, the fixed estimate (``boundary``), the adaptive
  baseline standing in for the paper's Ref. [6] (``adaptive``) and the oracle-free identifier
  (Fig. 9 draws all four);
* ``nominal_identifier``, ``nominal_alpha0``, ``comparison_alpha0`` -- the identifier in the nominal
  case, and ``rbf`` without the oracle term of (41), for rows N2 and N4;
* ``nominal_explicit`` and ``nominal_fine_grid`` -- checks of the stated Δt and Δx: the paper's
  explicit scheme at Δt = 2.5e-4 s (below its stability limit) and the grid refined to Δx = 0.03 m;
* ``nominal_explicit_paper_dt`` and ``comparison_explicit_paper_dt`` -- the explicit scheme at the
  paper's Δt = 5e-4 s, above its stability limit, with the limit check switched off (they fail; the
  time, step and state component of the failure are recorded);

and writes into the output directory::

    summary.md, summary.json       every run's metrics, the claims table, the file list
    figures/fig3_...png ... fig9_...png, figures/dashboard.png
    runs/<name>.toml               the exact configuration of every run (`flexarm run` re-runs it)
    runs/<name>.npz                the recorded Results of every completed run

:func:`claims` builds the claims table from the Results alone (plus the record of the failed explicit
runs), so it can be recomputed from the saved files.  Each verdict follows a fixed criterion stated
in :data:`CRITERIA`; nothing is tuned to match the paper.

The runs and the criteria are :mod:`flexarm.studies.paper_runs`, the claims :mod:`flexarm.studies.claims`;
this module writes the report (their names are re-exported here).
"""
from __future__ import annotations

import json
import math
import os
import time
from typing import Any, Callable, Dict, List, Mapping, Optional


from ..results import Results
from ..analysis.summary import jsonable, summarize


# the runs and the claims: their names are this module's too (flexarm.reproduce, as before the split)
from .claims import (CLAIMS, ClaimCheck, claims, format_claims, tracking_time, _Runs,  # noqa: F401
                     _baseline_needs_6s, _cell, _claim, _g, _gain_condition, _gain_condition_rate,
                     _joint_errors_converge, _max_rel_error, _network_is_a_scalar_filter, _oracle_dependence,
                     _oracle_free_estimation, _paper_grid, _paper_time_step, _rbf_coincides_from_3_2s, _rbf_faster,
                     _rel_change, _s, _sci, _tracking_in_about_1s, _untestable_statements, _vibration_suppressed,
                     _within_factor)
from .paper_runs import (CRITERIA, EXPLICIT_DT, FAILING_RUNS, FINE_DX, PAPER, RUNS, RunSpec,  # noqa: F401
                         START_DURATION, VERDICTS, run_specs)

__all__ = ["RUNS", "FAILING_RUNS", "CRITERIA", "VERDICTS", "CLAIMS", "ClaimCheck", "RunSpec", "run_specs",
           "tracking_time", "claims", "format_claims", "format_summary_md", "reproduce"]

_METRICS = [
    ("settling_time_theta1", "2 % settling time θ1", "s", 4),
    ("settling_time_theta2", "2 % settling time θ2", "s", 4),
    ("final_error_theta1", "final error e1", "rad", 3),
    ("final_error_theta2", "final error e2", "rad", 3),
    ("peak_tip_deflection_1", "peak |u1(L1)|", "m", 4),
    ("peak_tip_deflection_time_1", "… at", "s", 4),
    ("peak_tip_deflection_2", "peak |u2(L2)|", "m", 4),
    ("peak_tip_deflection_time_2", "… at", "s", 4),
    ("final_tip_deflection_1", "u1(L1) at the end", "m", 3),
    ("final_tip_deflection_2", "u2(L2) at the end", "m", 3),
    ("residual_tip_deflection_1", "max |u1(L1)|, last 1 s", "m", 3),
    ("residual_tip_deflection_2", "max |u2(L2)|, last 1 s", "m", 3),
    ("peak_tau1", "peak |τ1|", "N m", 4),
    ("peak_tau1_after_0.01s", "peak |τ1| after 10 ms", "N m", 4),
    ("peak_tau2", "peak |τ2|", "N m", 4),
    ("peak_tau2_after_0.01s", "peak |τ2| after 10 ms", "N m", 4),
    ("peak_f1", "peak |f1|", "N", 4),
    ("peak_f1_after_0.01s", "peak |f1| after 10 ms", "N", 4),
    ("peak_f2", "peak |f2|", "N", 4),
    ("peak_f2_after_0.01s", "peak |f2| after 10 ms", "N", 4),
    ("a_hat_tracking_time", "|a − â| ≤ 2 % a from", "s", 4),
    ("final_a", "a at the end", "kg", 4),
    ("final_a_hat", "â at the end", "kg", 4),
    ("V_initial", "Lyapunov V(0)", "J", 4),
    ("V_final", "V at the end", "J", 3),
    ("stability_limit", "explicit stability limit", "s", 4),
    ("integrator", "integrator", "", 0),
    ("dt", "Δt", "s", 4),
    ("wall_time", "wall time", "s", 2),
]


def _value(v: Any, digits: int) -> str:
    if v is None:
        return "–"
    if isinstance(v, str):
        return v
    if isinstance(v, float) and math.isnan(v):
        return "never"
    return f"{v:.{digits}g}"


def format_summary_md(report: Mapping[str, Any]) -> str:
    """summary.md from the report of :func:`reproduce` (NaN, or ``None`` once through JSON, reads
    "never" in a time and "–" otherwise)."""
    runs = report["runs"]
    names = [n for n in runs if n != "nominal_start"]
    lines = [f"# flexarm reproduce: {PAPER}", "",
             f"flexarm {report['flexarm_version']}; {len(runs) + len(report['failed_runs'])} runs in "
             f"{report['wall_time']:.1f} s. Regenerate with `flexarm reproduce`; re-run one case with "
             "`flexarm run runs/<name>.toml --plots`.", "",
             "## Claims of Section 5", "", format_claims(report["claims"]), "",
             "Criteria: " + "; ".join(CRITERIA.values()) + ".", "",
             "## Runs", ""]
    for n in list(runs) + list(report["failed_runs"]):
        entry = runs.get(n) or report["failed_runs"][n]
        lines.append(f"- `{n}`: {entry['description']} (`{entry['config_file']}`)")
    lines += ["", "| metric | unit | " + " | ".join(f"`{n}`" for n in names) + " |",
              "|---|---|" + "---|" * len(names)]
    for key, label, unit, digits in _METRICS:
        vals = [runs[n]["summary"].get(key) for n in names]
        lines.append(f"| {_cell(label)} | {unit} | " + " | ".join(_value(v, digits) for v in vals) + " |")
    lines += ["", "Times are on the 5 ms record grid; \"never\" means not within the run.", "",
              "## The explicit scheme at the paper's Δt = 5e-4 s", ""]
    for n, f in report["failed_runs"].items():
        state = f"fails: {f['message']}" if f.get("failed") else "completed"
        lines.append(f"- `{n}`: {state}")
    lines += ["", "## Files", ""] + [f"- `{p}`" for p in report["files"]] + [""]
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------
# the command


def _run(spec: RunSpec, progress: Optional[Callable[[float], None]]) -> Any:
    from ..simulator import Simulator

    sim = Simulator(spec.config)
    res = sim.run(progress=progress)
    if res.diagnostics.get("stability_limit") is None:
        res.diagnostics["stability_limit"] = sim.stability_limit()
    return res


def _run_failing(spec: RunSpec) -> Dict[str, Any]:
    from ..errors import NumericalInstabilityError
    from ..simulator import Simulator

    try:
        Simulator(spec.config, check_stability=False).run()
    except NumericalInstabilityError as err:
        return {"failed": True, "time": float(err.time), "step": int(err.step),
                "component": str(err.component), "value": float(err.value), "message": str(err)}
    return {"failed": False, "time": None, "step": None, "component": None, "value": None,
            "message": "completed without failure"}


def reproduce(out: str = "flexarm-output",
              log: Optional[Callable[[str], None]] = None,
              bar: Optional[Callable[[str], Callable[[float], None]]] = None,
              figures: bool = True) -> Dict[str, Any]:
    """Run every case of :func:`run_specs`, write the files listed in the module docstring into
    ``out`` and return the content of summary.json.

    ``log(line)`` receives one line per step (default: the ``flexarm`` logger, at level INFO);
    ``bar(label)`` returns a progress callback for a run.
    """
    from .._version import __version__
    from ..progress import logger

    start = time.perf_counter()
    log = log or logger.info
    runs_dir = os.path.join(out, "runs")
    fig_dir = os.path.join(out, "figures")
    os.makedirs(runs_dir, exist_ok=True)
    specs = run_specs()
    results: Dict[str, Results] = {}
    entries: Dict[str, Any] = {}
    failed: Dict[str, Any] = {}
    files: List[str] = []
    for k, spec in enumerate(specs, 1):
        label = f"[{k}/{len(specs)}] {spec.name}"
        cfg_file = os.path.join("runs", f"{spec.name}.toml")
        spec.config.save(os.path.join(out, cfg_file))
        files.append(cfg_file)
        t0 = time.perf_counter()
        if spec.expect_failure:
            record = _run_failing(spec)
            record.update(description=spec.description, config_file=cfg_file)
            failed[spec.name] = record
            state = (f"fails as expected at step {record['step']} (t = {record['time'] * 1e3:.1f} ms)"
                     if record["failed"] else "completed")
            log(f"{label}: {spec.description}: {state}")
            continue
        res = _run(spec, bar(label) if bar else None)
        res_file = os.path.join("runs", f"{spec.name}.npz")
        res.save(os.path.join(out, res_file))
        files.append(res_file)
        results[spec.name] = res
        entries[spec.name] = {"description": spec.description, "config_file": cfg_file,
                              "results_file": res_file, "summary": summarize(res)}
        log(f"{label}: {spec.description}: {time.perf_counter() - t0:.2f} s")
    table = claims(results, failed)
    if figures:
        t0 = time.perf_counter()
        from ..viz import plot

        figs = plot.paper_figures(results["nominal"], zoom=results["nominal_start"])
        figs.update(plot.comparison_figures(results["comparison_rbf"], results["comparison_boundary"],
                                            results["comparison_adaptive"], results["comparison_identifier"]))
        paths = plot.save_figures(figs, fig_dir)
        files += [os.path.relpath(p, out) for p in paths]
        log(f"figures: {len(paths)} PNG files in {time.perf_counter() - t0:.1f} s")
    files += ["summary.json", "summary.md"]
    raw = {"paper": PAPER, "flexarm_version": __version__,
           "wall_time": time.perf_counter() - start, "runs": entries, "failed_runs": failed,
           "claims": table, "criteria": CRITERIA, "files": files}
    report = jsonable(raw)
    with open(os.path.join(out, "summary.json"), "w", encoding="utf-8") as fh:
        json.dump(report, fh, indent=2, ensure_ascii=False, allow_nan=False)
        fh.write("\n")
    with open(os.path.join(out, "summary.md"), "w", encoding="utf-8") as fh:
        fh.write(format_summary_md(raw))
    return report
