"""`flexarm reproduce`, run once through a subprocess: the files, the figures, summary numbers that
equal those recomputed from the saved Results, and a verdict for every claim."""
import json
import math
import os
import subprocess
import sys
import time

import numpy as np
import pytest

from flexarm import Results
from flexarm.config import Config
from flexarm.reproduce import (CLAIMS, CRITERIA, FAILING_RUNS, RUNS, VERDICTS, claims, format_claims,
                               run_specs)
from flexarm.summary import jsonable, summarize

PNG = b"\x89PNG\r\n\x1a\n"
FIGURES = ("fig3_joint_angles", "fig4_uncertain_function", "fig5_deflection_link1",
           "fig6_deflection_link2", "fig7_joint_torques", "fig8_tip_forces", "dashboard",
           "fig9_comparison", "fig9_tip_deflections")


@pytest.fixture(scope="module")
def output(tmp_path_factory):
    """Run `python -m flexarm reproduce --out DIR` once; return (DIR, process, seconds, report)."""
    out = tmp_path_factory.mktemp("reproduce") / "flexarm-output"
    env = dict(os.environ, MPLBACKEND="Agg", SKBUILD_EDITABLE_VERBOSE="0")
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "flexarm", "reproduce", "--out", str(out)],
                          env=env, capture_output=True, text=True, timeout=300)
    elapsed = time.perf_counter() - start
    assert proc.returncode == 0, proc.stderr
    report = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    return out, proc, elapsed, report


def test_shows_progress_for_every_run(output):
    _, proc, _, _ = output
    assert "Traceback" not in proc.stderr
    for k, spec in enumerate(run_specs(), 1):
        assert f"[{k}/{len(run_specs())}] {spec.name}" in proc.stderr
    assert "figures:" in proc.stderr
    assert "Claims of Section 5" in proc.stdout and "wrote" in proc.stdout


def test_every_listed_file_exists_and_nothing_else(output):
    out, _, _, report = output
    listed = set(report["files"])
    on_disk = {os.path.relpath(os.path.join(root, f), out).replace(os.sep, "/")
               for root, _, files in os.walk(out) for f in files}
    assert on_disk == listed
    for name in RUNS:
        assert f"runs/{name}.npz" in listed and f"runs/{name}.toml" in listed
    for name in FAILING_RUNS:
        assert f"runs/{name}.toml" in listed and f"runs/{name}.npz" not in listed
    assert {"summary.md", "summary.json"} <= listed


def test_every_figure_is_a_non_empty_png(output):
    out, _, _, _ = output
    for stem in FIGURES:
        data = (out / "figures" / f"{stem}.png").read_bytes()
        assert data.startswith(PNG) and len(data) > 20_000, stem


def test_configs_are_exact_and_match_the_results(output):
    out, _, _, report = output
    specs = {s.name: s for s in run_specs()}
    for name, spec in specs.items():
        cfg = Config.load(out / "runs" / f"{name}.toml")
        assert cfg == spec.config
        if name in RUNS:
            assert Results.load(out / "runs" / f"{name}.npz").config == cfg
    assert specs["comparison_boundary"].config.controller.kind == "boundary"
    assert specs["nominal"].config.controller.kind == "rbf"


def test_summary_numbers_equal_those_recomputed_from_saved_results(output):
    out, _, _, report = output
    assert set(report["runs"]) == set(RUNS)
    for name, entry in report["runs"].items():
        res = Results.load(out / entry["results_file"])
        assert entry["summary"] == jsonable(summarize(res)), name
        summary = entry["summary"]
        for key in ("settling_time_theta1", "settling_time_theta2", "peak_tip_deflection_1",
                    "peak_tip_deflection_time_2", "final_tip_deflection_1", "residual_tip_deflection_2",
                    "peak_tau1", "peak_tau2_after_0.01s", "peak_f1", "peak_f2_after_0.01s",
                    "a_hat_tracking_time", "stability_limit"):
            assert key in summary, (name, key)
    nominal = report["runs"]["nominal"]["summary"]
    assert nominal["stability_limit"] == pytest.approx(4.293e-4, rel=1e-3)
    assert report["runs"]["comparison_rbf"]["summary"]["stability_limit"] == pytest.approx(1.442e-4, rel=1e-3)
    assert report["runs"]["comparison_boundary"]["summary"]["a_hat_tracking_time"] is None  # never


def test_claims_recomputed_from_saved_results(output):
    out, _, _, report = output
    loaded = {name: Results.load(out / "runs" / f"{name}.npz") for name in RUNS}
    assert jsonable(claims(loaded, report["failed_runs"])) == report["claims"]


@pytest.fixture(scope="module")
def loaded(output):
    out, _, _, report = output
    return {name: Results.load(out / "runs" / f"{name}.npz") for name in RUNS}, report


def _verdicts(runs, report, ids):
    rows = [r for check in CLAIMS if check.ids == ids for r in claims_of(check, runs, report)]
    return {r["id"]: r["verdict"] for r in rows}


def claims_of(check, runs, report):
    from flexarm.reproduce import _Runs
    return check.check(_Runs(runs=runs, failures=report["failed_runs"],
                             s={n: summarize(r) for n, r in runs.items()}))


def test_each_check_gives_its_rows_of_the_table_on_its_own(loaded):
    runs, report = loaded
    by_id = {c["id"]: c for c in report["claims"]}
    for check in CLAIMS:
        rows = jsonable(claims_of(check, runs, report))
        assert [r["id"] for r in rows] == list(check.ids)
        assert rows == [by_id[i] for i in check.ids]


def _with_estimate(res, a_hat):
    import dataclasses
    return dataclasses.replace(res, a_hat=np.asarray(a_hat, dtype=float))


def test_claim_5_is_judged_against_the_adaptive_baseline(loaded):
    """Not testable as measured (the baseline never converges); reproduced if the baseline's estimate
    did enter the band at 6 s."""
    runs, report = loaded
    assert _verdicts(runs, report, ("5",)) == {"5": "not testable"}
    ca = runs["comparison_adaptive"]
    late = _with_estimate(ca, np.where(ca.t >= 6.0, ca.a, 1.1 * ca.a))
    assert _verdicts({**runs, "comparison_adaptive": late}, report, ("5",)) == {"5": "reproduced"}


def test_rows_n2_and_n3_flip_with_what_they_measure(loaded):
    import dataclasses
    runs, report = loaded
    assert _verdicts(runs, report, ("N2",)) == {"N2": "not reproduced"}
    fixed = {**runs, **{f"{c}_alpha0": _with_estimate(runs[f"{c}_alpha0"], runs[f"{c}_alpha0"].a)
                        for c in ("nominal", "comparison")}}
    assert _verdicts(fixed, report, ("N2",)) == {"N2": "reproduced"}
    assert _verdicts(runs, report, ("N3",)) == {"N3": "reproduced"}
    nom = runs["nominal"]
    fast = dataclasses.replace(nom, dtheta=nom.dtheta * 5.0)       # |θ̇2| 5.7 rad/s: bound 13 > k5
    assert _verdicts({**runs, "nominal": fast}, report, ("N3",)) == {"N3": "not reproduced"}


def test_claim_6a_needs_the_rbf_inside_the_band_before_5_s(loaded):
    runs, report = loaded
    assert _verdicts(runs, report, ("6a", "6b"))["6a"] == "reproduced"
    cr = runs["comparison_rbf"]
    slow = _with_estimate(cr, np.where(cr.t >= 7.0, cr.a, 1.1 * cr.a))
    assert _verdicts({**runs, "comparison_rbf": slow}, report, ("6a", "6b"))["6a"] == "not reproduced"


def test_every_claim_has_a_verdict_and_a_reason(output):
    _, _, _, report = output
    ids = [c["id"] for c in report["claims"]]
    assert ids == ["1", "2", "3", "4a", "4b", "5", "6a", "6b", "7", "8", "9", "10", "11", "N1", "N2", "N3", "N4"]
    assert ids == [i for check in CLAIMS for i in check.ids]
    assert all(set(check.criteria) <= set(CRITERIA) for check in CLAIMS)
    for c in report["claims"]:
        assert c["verdict"] in VERDICTS
        assert c["paper"] and c["flexarm"] and c["why"]
        assert any(ch.isdigit() for ch in c["flexarm"]), c  # a measured number beside every claim
    verdicts = {c["id"]: c["verdict"] for c in report["claims"]}
    # the paper's dt is above the explicit scheme's stability limit: that claim cannot hold
    assert verdicts["8"] == "not reproduced"
    assert set(report["criteria"]) == set(CRITERIA)


def test_failing_explicit_runs_are_recorded(output):
    _, _, _, report = output
    assert set(report["failed_runs"]) == set(FAILING_RUNS)
    for name, record in report["failed_runs"].items():
        assert record["failed"] is True, name
        assert record["step"] > 0 and record["time"] > 0 and record["component"]
        assert math.isfinite(record["time"])


def test_summary_md_holds_the_claims_table_and_every_run(output):
    out, _, _, report = output
    text = (out / "summary.md").read_text(encoding="utf-8")
    assert format_claims(report["claims"]) in text
    for name in list(RUNS) + list(FAILING_RUNS):
        assert f"`{name}`" in text
    assert "| 2 % settling time θ1 | s |" in text
