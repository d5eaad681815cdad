"""`flexarm.sweep`: grids, Monte Carlo samples, local vs Dask, CSV, bad specs, `flexarm sweep`."""
import itertools
import os
import re
import subprocess
import sys
import warnings

import numpy as np
import pytest

import flexarm
from flexarm import ConfigError
from flexarm.config import paper_config
from flexarm.summary import summarize
from flexarm.sweeps import DEFAULT_METRICS, SpecError, SweepError, SweepTable, known_metrics, load_spec

#: Short runs: 1 s of simulated time, a record every 50 ms.
BASE = paper_config().replace(**{"time.duration": 1.0, "time.record_every": 0.05})
# the grids step at dt = 0.05 s on purpose (unresolved and unstable runs are what the failure handling
# is tested with): the accuracy guard's warning is expected there
pytestmark = pytest.mark.filterwarnings("ignore::flexarm.errors.AccuracyWarning")
GRID = {"plant.mt": [1.5, 2.5], "controller.kind": ["rbf", "boundary"], "controller.k5": [5, 10]}
#: A grid with one run that fails while running (Newton of the trapezoidal rule at dt = 0.05 s).
UNSTABLE_GRID = {"controller.k1": [600.0, 1e7], "time.dt": [0.05]}
SAMPLES = {"plant.mt": ("uniform", 1.5, 2.5), "plant.m2": ("normal", 0.65, 0.02),
           "target.theta2d": [0.8, 1.0, 1.2, 1.0, 0.9]}


# ------------------------------------------------------------------------------------- grid

def test_grid_is_the_cartesian_product_with_the_summaries_of_single_runs():
    table = flexarm.sweep(BASE, grid=GRID, workers=2)
    names = list(GRID)
    assert table.columns == (["run"] + names + ["status", "unstable"] + list(DEFAULT_METRICS)
                             + ["failure_time", "error"])
    assert len(table) == 8 and table["run"].tolist() == list(range(8))
    combos = list(itertools.product(*GRID.values()))
    assert [tuple(table[i][k] for k in names) for i in range(8)] == combos
    assert table["plant.mt"].dtype == float and table["controller.k5"].dtype == float
    assert table["controller.kind"].tolist() == [c[1] for c in combos]
    assert not table["unstable"].any() and set(table["error"]) == {""} and set(table["status"]) == {"ok"}
    for i in (0, 5):
        cfg = BASE.replace(**dict(zip(names, combos[i])))
        expected = summarize(flexarm.Simulator(cfg).run())
        for metric in DEFAULT_METRICS:
            np.testing.assert_array_equal(table[metric][i], expected[metric], err_msg=metric)
    assert table.meta["kind"] == "grid" and table.meta["parameters"] == names


def test_unstable_runs_are_flagged_in_the_table():
    table = flexarm.sweep(BASE, grid=UNSTABLE_GRID, metrics=["peak_tip_deflection_2", "steps"])
    assert table.columns == ["run", "controller.k1", "time.dt", "status", "unstable", "peak_tip_deflection_2",
                             "steps", "failure_time", "error"]
    assert table["unstable"].tolist() == [False, True] and table["status"].tolist() == ["ok", "unstable"]
    assert np.isnan(table["peak_tip_deflection_2"][1]) and np.isfinite(table["peak_tip_deflection_2"][0])
    assert table["steps"][0] == 20 and np.isnan(table["steps"][1])
    assert np.isnan(table["failure_time"][0]) and table["failure_time"][1] >= 0.0
    assert table["error"][0] == "" and "Newton" in table["error"][1]


# ------------------------------------------------------------------------------------- Monte Carlo

def test_monte_carlo_is_reproducible_from_its_seed():
    a = flexarm.sweep(BASE, samples=SAMPLES, seed=7, workers=2)
    b = flexarm.sweep(BASE, samples=SAMPLES, seed=7, workers=1)
    assert a == b and a.meta["seed"] == 7 and len(a) == 5  # n from the explicit list
    assert a["target.theta2d"].tolist() == SAMPLES["target.theta2d"]
    assert np.all((a["plant.mt"] >= 1.5) & (a["plant.mt"] < 2.5))
    rng = np.random.default_rng(7)  # drawn name by name, in the order given
    np.testing.assert_array_equal(a["plant.mt"], rng.uniform(1.5, 2.5, 5))
    np.testing.assert_array_equal(a["plant.m2"], rng.normal(0.65, 0.02, 5))
    other = flexarm.sweep(BASE, samples=SAMPLES, seed=8, metrics=["final_a"])
    assert not np.array_equal(other["plant.mt"], a["plant.mt"])
    drawn = flexarm.sweep(BASE, samples={"plant.mt": ("uniform", 1.5, 2.5)}, n=3, metrics=["final_a"])
    again = flexarm.sweep(BASE, samples={"plant.mt": ("uniform", 1.5, 2.5)}, n=3, metrics=["final_a"],
                          seed=drawn.meta["seed"])
    assert isinstance(drawn.meta["seed"], int) and drawn == again


# ------------------------------------------------------------------------------------- Dask

@pytest.fixture(scope="module")
def dask_client():
    """A two-worker cluster inside this process, on loopback TCP, closed after the module."""
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False, protocol="tcp",
                                  host="127.0.0.1", dashboard_address=None) as cluster:
        with distributed.Client(cluster) as client:
            yield client


def test_dask_gives_the_same_table_as_the_local_run(dask_client):
    grid = dict(GRID, **{"time.dt": [5e-4, 0.05]}, **{"controller.k1": [600.0, 1e7]})
    local = flexarm.sweep(BASE, grid=grid)
    remote = flexarm.sweep(BASE, grid=grid, client=dask_client, chunk_size=5)
    assert remote == local and local["unstable"].sum() > 0
    assert remote.meta["backend"] == "dask" and remote.meta["chunk_size"] == 5
    samples_local = flexarm.sweep(BASE, samples=SAMPLES, seed=3)
    samples_remote = flexarm.sweep(BASE, samples=SAMPLES, seed=3, client=dask_client, workers=2)
    assert samples_local == samples_remote


def test_dask_gives_the_same_table_as_the_local_run_on_the_single_link(dask_client):
    """A sweep over a single-link base on Dask: the plant's own fields and default metrics, the same table."""
    base = flexarm.Config.from_dict({"plant": {"kind": "single_link"}, "controller": {"kind": "adaptive"},
                                     "time": {"duration": 0.3, "record_every": 0.01}})
    grid = {"plant.mt": [0.3, 0.6], "controller.kind": ["classical", "adaptive"]}
    local = flexarm.sweep(base, grid=grid)
    remote = flexarm.sweep(base, grid=grid, client=dask_client, chunk_size=3)
    assert remote == local and len(local) == 4 and "m_hat_tracking_time" in local.columns
    assert np.all(np.isfinite(local["peak_tip_deflection"])) and len(set(local["peak_tip_deflection"])) == 4


def test_dask_progress_and_errors(dask_client):
    seen = []
    flexarm.sweep(BASE, grid={"plant.mt": [1.5, 2.0, 2.5]}, client=dask_client, chunk_size=1,
                  progress=seen.append, metrics=["final_a"])
    assert sorted(seen) == seen and seen[-1] == 1.0 and len(seen) == 3
    with pytest.raises(TypeError, match="expected a dask.distributed.Client"):
        flexarm.sweep(BASE, grid={"plant.mt": [2.0]}, client=object())
    with pytest.raises(SpecError, match="unknown key 'plant.mtt'"):  # before anything is submitted
        flexarm.sweep(BASE, grid={"plant.mtt": [2.0]}, client=dask_client)


def test_stability_limit_metric_locally_and_on_dask(dask_client):
    """The explicit limit is not a by-product of the step check: the sweep computes it when the
    metric is asked for (once per grid), locally and for the Dask tasks alike."""
    explicit = BASE.replace(**{"time.integrator": "explicit", "time.dt": 1.5e-4, "time.duration": 0.03,
                               "time.record_every": 0.003})
    grid = {"grid.dx": [0.06, 0.04]}
    expected = [flexarm.Simulator(explicit.replace(**{"grid.dx": dx})).stability_limit() for dx in grid["grid.dx"]]
    assert expected[0] == pytest.approx(4.293e-4, rel=1e-3)
    local = flexarm.sweep(explicit, grid=grid, metrics=["stability_limit"])
    remote = flexarm.sweep(explicit, grid=grid, metrics=["stability_limit"], client=dask_client, chunk_size=1)
    assert local["stability_limit"].tolist() == expected
    assert local == remote
    trapezoidal = flexarm.sweep(BASE.replace(**{"time.duration": 0.03, "time.record_every": 0.003}),
                                grid=grid, metrics=["stability_limit"])
    assert np.isnan(trapezoidal["stability_limit"]).all()  # no limit computed for trapezoidal runs


# ------------------------------------------------------------------------------------- CSV

def test_csv_round_trip(tmp_path):
    table = flexarm.sweep(BASE, grid=dict(UNSTABLE_GRID, **{"controller.kind": ["rbf", "pd"]}),
                          metrics=["settling_time_theta1", "final_a_hat", "steps", "backend"])
    path = table.to_csv(tmp_path / "sub" / "t.csv")
    back = SweepTable.from_csv(path)
    assert back == table and back.columns == table.columns
    assert back["unstable"].dtype == bool and back["run"].dtype == np.int64
    assert table["unstable"].tolist() == [False, False, True, False]  # pd survives k1 = 1e7
    assert back["backend"].tolist() == ["cpp", "cpp", "", "cpp"]
    assert np.isnan(back["settling_time_theta1"]).all()  # 1 s runs never settle: NaN survives
    assert (tmp_path / "sub" / "t.csv").read_text(encoding="utf-8") == table.to_csv()
    assert table.to_dict()["controller.k1"] == [600.0, 600.0, 1e7, 1e7]
    assert "Newton" in list(table)[2]["error"]
    with pytest.raises(KeyError, match="did you mean 'unstable'"):
        table["unstabel"]


# ------------------------------------------------------------------------------------- bad specs

@pytest.mark.parametrize("kwargs, needles", [
    ({"grid": {"plant.mtt": [1.0]}}, ("grid: unknown key 'plant.mtt'", "did you mean 'plant.mt'")),
    ({"grid": {"mt": [1.0]}}, ("unknown section 'mt'", "'plant.mt'")),
    ({"samples": {"controller.k55": ("uniform", 1, 2)}, "n": 2}, ("samples: unknown key 'controller.k55'",)),
    ({"grid": {}}, ("the grid is empty",)),
    ({"grid": {"plant.mt": []}}, ("grid: plant.mt is an empty list",)),
    ({"grid": {"plant.mt": 2.0}}, ("plant.mt = 2.0 is not a list",)),
    ({"grid": {"plant.mt": [1.0, "heavy"]}}, ("value 2 of 2 for plant.mt", "plant.mt = 'heavy' has the wrong type")),
    ({"grid": {"plant.mt": [1.0, None]}}, ("plant.mt = None has the wrong type",)),
    ({"grid": {"plant.mt": [True]}}, ("wrong type (bool)",)),
    ({"grid": {"plant.mt": [-1.0]}}, ("plant.mt = -1.0 is out of range: expected mt > 0",)),
    ({"grid": {"controller.kind": ["rbf", "RBF"]}}, ("controller.kind = 'RBF' is not a valid choice",)),
    ({"grid": {"controller.W0": [[1.0] * 6]}}, ("controller.W0 is a list-valued field",)),
    ({"grid": {"grid.dx": [0.06, 0.5]}}, ("run 1 (grid.dx = 0.5)", "too coarse")),
    ({}, ("exactly one of grid", "got neither")),
    ({"grid": {"plant.mt": [1.0]}, "samples": {"plant.mt": [1.0]}}, ("got both",)),
    ({"grid": {"plant.mt": [1.0]}, "seed": 1}, ("n and seed are for Monte Carlo samples",)),
    ({"samples": {"plant.mt": ("uniform", 1.0, 2.0)}}, ("n is missing",)),
    ({"samples": {"plant.mt": ("unifrom", 1.0, 2.0)}, "n": 2}, ("unknown distribution 'unifrom'", "'uniform'")),
    ({"samples": {"plant.mt": ("uniform", 2.0, 1.0)}, "n": 2}, ("lo < hi",)),
    ({"samples": {"plant.mt": ("normal", 2.0, 0.0)}, "n": 2}, ("sd > 0",)),
    ({"samples": {"plant.mt": ("uniform", "a", 1.0)}, "n": 2}, ("two finite numbers",)),
    ({"samples": {"plant.mt": ("normal", 0.1, 1.0)}, "n": 20, "seed": 1}, ("for plant.mt", "is out of range")),
    ({"samples": {"controller.kind": ("uniform", 1, 2)}, "n": 2}, ("takes strings", "explicit list")),
    ({"samples": {"plant.mt": [1.0, 2.0], "plant.m2": [0.6]}}, ("different lengths",)),
    ({"samples": {"plant.mt": [1.0, 2.0]}, "n": 3}, ("lists 2 values: expected n = 3",)),
    ({"samples": {"plant.mt": [1.0]}, "n": 0}, ("n = 0 is out of range",)),
    ({"samples": {"plant.mt": [1.0]}, "seed": -1}, ("seed = -1 is not a valid seed",)),
    ({"grid": {"plant.mt": [1.0]}, "metrics": ["settling_time"]}, ("unknown metric 'settling_time'", "did you mean")),
    ({"grid": {"plant.mt": [1.0]}, "metrics": []}, ("metrics is empty",)),
    ({"grid": {"plant.mt": [1.0]}, "chunk_size": 0}, ("chunk_size = 0 is out of range",)),
    ({"samples": {"plant.mt": ("uniform", 1.0, 2.0)}, "n": 10 ** 8}, ("n = 100000000 is out of range", "n <= 1000000")),
    ({"grid": {"plant.mt": list(range(1, 1001)), "plant.m2": [0.5] * 1001}}, ("the grid has 1001000 runs (1000 x 1001)",)),
])
def test_bad_specs_raise_clear_errors(kwargs, needles):
    """With strict=True every bad value raises before any run (without, see the per-point tests)."""
    with pytest.raises(SpecError) as info:
        flexarm.sweep(BASE, **kwargs, strict=True)
    assert isinstance(info.value, ConfigError)
    for needle in needles:
        assert needle in str(info.value), (needle, str(info.value))


def test_other_errors_raise_before_any_run():
    seen = []
    explicit = BASE.replace(**{"time.integrator": "explicit", "time.dt": 4e-4, "time.record_every": 0.04})
    with pytest.raises(ValueError, match=r"run 1 \(time\.dt = 0\.0005\): .*stability limit 0\.0004293 s"):
        flexarm.sweep(explicit, grid={"time.dt": [4e-4, 5e-4]}, progress=seen.append, strict=True)
    assert seen == []
    with pytest.raises(TypeError, match="base_config has the wrong type"):
        flexarm.sweep({"plant": {}}, grid={"plant.mt": [1.0]})
    with pytest.raises(ValueError, match="workers = 0"):
        flexarm.sweep(BASE, grid={"plant.mt": [1.0]}, workers=0)


def test_known_metrics_are_the_summary_keys():
    keys = set(summarize(flexarm.Simulator(BASE).run()))
    assert keys <= set(known_metrics()) and set(DEFAULT_METRICS) <= keys


# ------------------------------------------------------------------------------------- spec file, CLI

SPEC = """\
base = "paper"
metrics = ["settling_time_theta1", "peak_tip_deflection_2", "a_hat_tracking_time"]

[config]
time.duration = 1.0
"time.record_every" = 0.05

[grid]
"plant.mt" = [1.5, 2.5]
controller.k5 = [5.0, 10.0]
"""


def flexarm_cli(*args, cwd=None):
    env = dict(os.environ, SKBUILD_EDITABLE_VERBOSE="0")
    env.pop("FLEXARM_DEBUG", None)
    return subprocess.run([sys.executable, "-m", "flexarm", *map(str, args)], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=120)


def assert_one_line_error(proc, *needles, status=2):
    assert proc.returncode == status, (proc.returncode, proc.stderr)
    assert "Traceback" not in proc.stderr
    # (warnings may come first: the accuracy guard's on a coarse dt, one line each)
    lines = [line for line in proc.stderr.strip().splitlines() if not line.startswith("flexarm: warning:")]
    assert len(lines) == 1 and lines[0].startswith("flexarm") and "error:" in lines[0], proc.stderr
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])


def test_load_spec_forms(tmp_path):
    (tmp_path / "base.toml").write_text("[plant]\nmt = 3.0\n", encoding="utf-8")
    (tmp_path / "s.toml").write_text('base = "base.toml"\nn = 4\nseed = 2\n[config.time]\nduration = 0.5\n'
                                     '[samples.plant]\nm2 = ["uniform", 0.6, 0.7]\n', encoding="utf-8")
    kwargs = load_spec(tmp_path / "s.toml")
    assert kwargs["base_config"] == paper_config().replace(**{"plant.mt": 3.0, "time.duration": 0.5})
    assert kwargs["samples"] == {"plant": {"m2": ["uniform", 0.6, 0.7]}}
    assert (kwargs["n"], kwargs["seed"]) == (4, 2)
    assert "metrics" not in kwargs and "grid" not in kwargs


def test_cli_sweep_writes_the_same_table_as_the_api(tmp_path, dask_client):
    spec = tmp_path / "mt.toml"
    spec.write_text(SPEC, encoding="utf-8")
    expected = flexarm.sweep(**load_spec(spec))
    proc = flexarm_cli("sweep", spec, "--out", tmp_path / "mt", "--workers", 2)
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr and "grid over plant.mt, controller.k5" in proc.stdout
    assert "4 runs (4 ok)" in proc.stdout and "peak_tip_deflection_2" in proc.stdout
    back = SweepTable.from_csv(tmp_path / "mt" / "mt.csv")
    assert back == expected and back.meta["spec"] == {"grid": {"plant.mt": [1.5, 2.5], "controller.k5": [5.0, 10.0]}}
    assert back.meta["flexarm"] == flexarm.__version__ and back.meta["status"] == {"ok": 4}
    assert flexarm.Config.from_toml(back.meta["base"]) == load_spec(spec)["base_config"]
    address = dask_client.scheduler.address
    proc = flexarm_cli("sweep", spec, "--scheduler", address, "--quiet", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == "" and f"Dask scheduler {address}" in proc.stdout
    assert SweepTable.from_csv(tmp_path / "flexarm-output" / "mt" / "mt.csv") == expected


@pytest.mark.parametrize("text, needles", [
    ('[grid]\n"plant.mtt" = [1.0]\n', ("bad.toml: grid: unknown key 'plant.mtt'", "did you mean 'plant.mt'")),
    ("[grid]\n", ("bad.toml: the grid is empty",)),
    ('[grid]\n"plant.mt" = ["heavy"]\n', ("bad.toml: none of the 1 runs gave a result", "run 0 (invalid)",
                                          "plant.mt = 'heavy' has the wrong type")),
    ('seeds = 1\n[samples]\n"plant.mt" = [1.0]\n', ("bad.toml: unknown key 'seeds'", "did you mean 'seed'")),
    ('[samples]\n"plant.mt" = [1.0]\n[grid]\n"plant.mt" = [1.0]\n', ("bad.toml", "got both")),
    ('[config]\ntime.integrator = "explicit"\n[grid]\n"time.dt" = [5e-4]\n', ("bad.toml: none of the 1 runs",
                                                                             "run 0 (refused)", "stability limit")),
    ('base = "missing.toml"\n[grid]\n"plant.mt" = [1.0]\n', ("bad.toml: base = 'missing.toml'",)),
    ('[grid\n', ("bad.toml: invalid TOML",)),
])
def test_cli_sweep_bad_specs_give_one_line(tmp_path, text, needles):
    spec = tmp_path / "bad.toml"
    spec.write_text(text, encoding="utf-8")
    assert_one_line_error(flexarm_cli("sweep", spec, "--out", tmp_path / "t", "--quiet"), *needles)
    if "none of the" in needles[0]:  # the rows that say why are kept
        assert SweepTable.from_csv(tmp_path / "t" / "bad.csv")["status"][0] in ("invalid", "refused")
    else:                            # a bad specification: nothing was made
        assert not (tmp_path / "t").exists()


def test_cli_sweep_input_errors(tmp_path):
    assert_one_line_error(flexarm_cli("sweep", tmp_path / "none.toml"), "no such file", "none.toml")
    spec = tmp_path / "ok.toml"
    spec.write_text(SPEC, encoding="utf-8")
    assert_one_line_error(flexarm_cli("sweep", spec, "--workers", "0"), "--workers", "--help")
    import importlib.util

    if importlib.util.find_spec("distributed") is not None:
        assert_one_line_error(flexarm_cli("sweep", spec, "--scheduler", "bogus://x"), "--scheduler bogus://x",
                              "unknown address scheme")
    else:  # without dask the option says what it needs
        assert_one_line_error(flexarm_cli("sweep", spec, "--scheduler", "bogus://x"), "--scheduler needs dask")
    assert flexarm_cli("sweep", "--help").stdout.startswith("usage: flexarm sweep")


# ------------------------------------------------------------------------------------- points that fail

#: One point of each kind: an invalid value, an invalid combination (link 1 too short for its grid),
#: a run the simulator refuses (an explicit step above the stability limit), a run that blows up.
BAD_POINTS = {"plant.mt": [2.0, -1.0, 2.0, 2.0, 2.0], "grid.dx": [0.06, 0.06, 0.5, 0.06, 0.06],
              "time.integrator": ["trapezoidal", "trapezoidal", "trapezoidal", "explicit", "trapezoidal"],
              "time.dt": [5e-4, 5e-4, 5e-4, 1e-3, 0.05], "controller.k1": [600.0, 600.0, 600.0, 600.0, 1e7]}


class _Raises(flexarm.controllers.Controller):
    """A law that raises after a while in the run with a heavy payload."""

    def __init__(self, heavy):
        self.heavy, self.calls = heavy, 0

    def compute(self, m, x):
        self.calls += 1
        if self.heavy and self.calls > 100:
            raise ZeroDivisionError("the law divided by zero")
        return (0.0, 0.0, 0.0, 0.0), 0.0, None


def test_every_point_that_fails_is_a_row_and_the_others_are_kept():
    table = flexarm.sweep(BASE, samples=BAD_POINTS, metrics=["peak_tip_deflection_2"])
    assert table["status"].tolist() == ["ok", "invalid", "invalid", "refused", "unstable"]
    err = table["error"].tolist()
    assert err[0] == "" and "plant.mt = -1.0 is out of range: expected mt > 0" in err[1]
    assert "ConfigError" in err[2] and "grid.dx" in err[2]
    assert err[3].startswith("ValueError") and "stability limit" in err[3]
    assert "Newton" in err[4] and table["unstable"].tolist() == [False] * 4 + [True]
    peak = table["peak_tip_deflection_2"]
    assert np.isfinite(peak[0]) and np.isnan(peak[1:]).all()
    # the good run is what it would be alone
    alone = summarize(flexarm.Simulator(BASE).run())["peak_tip_deflection_2"]
    assert peak[0] == alone
    assert table.meta["status"] == {"ok": 1, "invalid": 2, "refused": 1, "unstable": 1}
    # a law that raises in one run: that run fails, the other is kept
    laws = flexarm.sweep(BASE, grid={"plant.mt": [1.5, 2.5]}, metrics=["final_error_theta1"],
                         controller=lambda cfg: _Raises(cfg.plant.mt > 2))
    assert laws["status"].tolist() == ["ok", "failed"]
    assert laws["error"][1] == "ZeroDivisionError: the law divided by zero"


def test_strict_raises_before_the_runs_or_with_the_whole_table():
    seen = []
    with pytest.raises(SpecError, match=r"draw|value 2 of 5 for plant.mt"):
        flexarm.sweep(BASE, samples=BAD_POINTS, strict=True, progress=seen.append)
    assert seen == []
    with pytest.raises(SweepError, match=r"1 of 2 runs gave no result \(1 unstable\); first: run 1") as info:
        flexarm.sweep(BASE, grid=UNSTABLE_GRID, strict=True)
    assert info.value.table["status"].tolist() == ["ok", "unstable"]
    with pytest.raises(TypeError, match="strict"):
        flexarm.sweep(BASE, grid=UNSTABLE_GRID, strict="yes")


def test_points_that_fail_are_the_same_rows_on_dask(dask_client):
    """On Dask, one point per task: the same rows as locally."""
    local = flexarm.sweep(BASE, samples=BAD_POINTS, metrics=["peak_tip_deflection_2"])
    remote = flexarm.sweep(BASE, samples=BAD_POINTS, metrics=["peak_tip_deflection_2"], client=dask_client,
                           chunk_size=1)
    assert remote == local


# ------------------------------------------------------------------------------------- resumable sweeps

RESUME_GRID = {"plant.mt": [1.5, 2.0, 2.5], "controller.k5": [5.0, 10.0], "time.dt": [5e-4, 0.05]}


def test_a_store_resumes_what_is_missing_and_gives_the_same_table(tmp_path):
    whole = flexarm.sweep(BASE, grid=RESUME_GRID)
    store = tmp_path / "s"
    first = flexarm.sweep(BASE, grid=RESUME_GRID, store=store)
    assert first == whole and first.meta["resumed"] == 0 and first.meta["computed"] == 12
    rows = (store / "rows.csv").read_text(encoding="utf-8").splitlines(keepends=True)
    assert len(rows) == 13
    # as a kill leaves it: 5 runs written, the sixth cut in the middle of its line
    (store / "rows.csv").write_text("".join(rows[:6]) + rows[6][:17], encoding="utf-8")
    again = flexarm.sweep(BASE, grid=RESUME_GRID, store=store)
    assert again == whole and again.meta["resumed"] == 5 and again.meta["computed"] == 7
    done = flexarm.sweep(BASE, grid=RESUME_GRID, store=store)
    assert done == whole and done.meta["computed"] == 0
    # another sweep in the same store is refused, naming it
    with pytest.raises(SpecError, match="holds another sweep"):
        flexarm.sweep(BASE, grid=dict(RESUME_GRID, **{"plant.mt": [1.5, 2.0]}), store=store)
    with pytest.raises(SpecError, match="holds another sweep"):
        flexarm.sweep(BASE, grid=RESUME_GRID, store=store, metrics=["final_a"])
    (tmp_path / "file").write_text("x")
    with pytest.raises(SpecError, match="is a file"):
        flexarm.sweep(BASE, grid=RESUME_GRID, store=tmp_path / "file")


def test_a_resumed_monte_carlo_keeps_its_drawn_seed(tmp_path):
    samples = {"plant.mt": ("uniform", 1.5, 2.5)}
    first = flexarm.sweep(BASE, samples=samples, n=4, metrics=["final_a"], store=tmp_path / "mc")
    again = flexarm.sweep(BASE, samples=samples, n=4, metrics=["final_a"], store=tmp_path / "mc")
    assert again == first and again.meta["seed"] == first.meta["seed"] and again.meta["computed"] == 0


def test_a_lost_dask_chunk_fails_its_rows_only(dask_client, monkeypatch):
    """A task that raises (as when its worker died too often): its runs are "failed" rows, naming
    the error; the other chunks' rows are kept."""
    from flexarm import sweeps

    real = sweeps.run_chunk

    def flaky(base, names, rows, *args, **kwargs):
        if any(row[0] == 2.0 for row in rows):
            raise OSError("worker lost")
        return real(base, names, rows, *args, **kwargs)

    monkeypatch.setattr(sweeps, "run_chunk", flaky)
    table = flexarm.sweep(BASE, grid={"plant.mt": [1.5, 2.0, 2.5]}, metrics=["final_a"], client=dask_client,
                          chunk_size=1)
    assert table["status"].tolist() == ["ok", "failed", "ok"]
    assert table["error"][1] == "OSError: worker lost" and np.isfinite(table["final_a"][[0, 2]]).all()


# the sweep of 1,000 points with three bad ones: one invalid value, one unstable run, one whose inputs
# overflow (k1 = 1e300: the law returns an infinite torque)
_THOUSAND = """
import numpy as np
from flexarm.config import paper_config
base = paper_config().replace(**{"time.duration": 0.1, "time.record_every": 0.05})
rng = np.random.default_rng(0)
mt = rng.uniform(1.5, 2.5, 1000).tolist()
k1, dt = [600.0] * 1000, [5e-4] * 1000
mt[100] = -1.0
k1[500], dt[500] = 1e7, 0.05
k1[900] = 1e300
kwargs = dict(base_config=base, samples={"plant.mt": mt, "controller.k1": k1, "time.dt": dt},
              metrics=["final_a", "peak_tip_deflection_2"])
"""


def _thousand():
    namespace = {}
    exec(_THOUSAND, namespace)
    return namespace["kwargs"]


def test_a_thousand_points_with_three_bad_ones_locally_on_dask_and_after_a_kill(tmp_path):
    import signal
    import time

    distributed = pytest.importorskip("dask.distributed")
    kwargs = _thousand()
    local = flexarm.sweep(**kwargs)
    status = local["status"]
    assert (status == "ok").sum() == 997 and np.isfinite(local["final_a"][status == "ok"]).all()
    assert [status[i] for i in (100, 500, 900)] == ["invalid", "unstable", "unstable"]
    assert "out of range" in local["error"][100] and "Newton" in local["error"][500]
    assert "tau2 = -inf" in local["error"][900] or "tau1 = -inf" in local["error"][900]
    with warnings.catch_warnings():  # a second scheduler in this process: its HTTP port moves (a warning)
        warnings.simplefilter("ignore")
        cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                           dashboard_address=None)
    with cluster, distributed.Client(cluster) as client:
        assert flexarm.sweep(**kwargs, client=client) == local
    # SIGKILL of the driver about halfway, then the same sweep again
    store = tmp_path / "thousand"
    script = _THOUSAND + "import sys, flexarm\nflexarm.sweep(**kwargs, workers=1, store=sys.argv[1])\n"
    proc = subprocess.Popen([sys.executable, "-c", script, str(store)])
    rows = store / "rows.csv"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if rows.exists() and rows.stat().st_size > 0 and rows.read_text(encoding="utf-8").count("\n") > 500:
            break
        time.sleep(0.002)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    kept = rows.read_text(encoding="utf-8").count("\n") - 1
    assert 400 < kept < 1000, kept
    resumed = flexarm.sweep(**kwargs, store=store)
    assert resumed.meta["resumed"] == kept and resumed.meta["computed"] == 1000 - kept
    assert resumed == local


def test_cli_sweep_resumes_keeps_failed_rows_and_is_strict_only_when_asked(tmp_path):
    spec = tmp_path / "bad.toml"
    spec.write_text('[config]\ntime.duration = 0.2\n"time.record_every" = 0.05\n'
                    '[grid]\n"controller.k1" = [600.0, 1e7]\n"time.dt" = [0.05]\n', encoding="utf-8")
    out = tmp_path / "out"
    proc = flexarm_cli("sweep", spec, "--out", out, "--quiet")
    assert proc.returncode == 0, proc.stderr
    assert "2 runs (1 ok, 1 unstable)" in proc.stdout
    table = SweepTable.from_csv(out / "bad.csv")
    assert table["status"].tolist() == ["ok", "unstable"] and table.meta["status"] == {"ok": 1, "unstable": 1}
    assert (out / "bad.meta.json").exists() and (out / "manifest.json").exists()
    proc = flexarm_cli("sweep", spec, "--out", out, "--quiet")          # again: nothing to compute
    assert proc.returncode == 0 and "2 found in" in proc.stdout and "0 computed" in proc.stdout
    proc = flexarm_cli("sweep", spec, "--out", out, "--quiet", "--strict")
    assert_one_line_error(proc, "1 of 2 runs gave no result", "run 1", "--strict", "bad.csv", status=1)
    assert SweepTable.from_csv(out / "bad.csv") == table
    # another spec into the same directory: refused until --restart
    spec.write_text(spec.read_text(encoding="utf-8").replace("600.0, 1e7", "600.0"), encoding="utf-8")
    assert_one_line_error(flexarm_cli("sweep", spec, "--out", out), "holds another sweep", "another directory")
    proc = flexarm_cli("sweep", spec, "--out", out, "--quiet", "--restart")
    assert proc.returncode == 0 and "1 run (1 ok)" in proc.stdout
    assert_one_line_error(flexarm_cli("sweep", spec, "--out", tmp_path / "t.csv"), "--out", "expected a directory")


# ------------------------------------------------------------------------------------- store edge cases

def test_failed_rows_are_computed_again_on_resume(tmp_path):
    """A law that raised once: its row is "failed" in the store, and the rerun computes it again
    (a failure is what happened to a run, not a property of its point); unstable rows are kept."""
    flaky = {"on": True}

    class Flaky(_Raises):  # what makes it fail is private state, not a part of the law's identity
        def __init__(self, heavy):
            super().__init__(heavy)
            self._flaky = flaky

        def compute(self, m, x):
            self.heavy = self.heavy and self._flaky["on"]
            return super().compute(m, x)

    def factory(cfg):
        return Flaky(cfg.plant.mt > 2)

    grid = {"plant.mt": [1.5, 2.5], "time.dt": [5e-4]}
    first = flexarm.sweep(BASE, grid=grid, metrics=["final_a"], controller=factory, store=tmp_path / "s")
    assert first["status"].tolist() == ["ok", "failed"]
    flaky["on"] = False
    again = flexarm.sweep(BASE, grid=grid, metrics=["final_a"], controller=factory, store=tmp_path / "s")
    assert again["status"].tolist() == ["ok", "ok"] and again.meta["resumed"] == 1 and again.meta["computed"] == 1
    assert again == flexarm.sweep(BASE, grid=grid, metrics=["final_a"], controller=factory)


def test_a_factory_that_fails_fails_its_own_point(tmp_path):
    def factory(cfg):
        if cfg.plant.mt == 2.0:
            raise ValueError("no law for 2 kg")
        return "not a law" if cfg.plant.mt == 2.5 else _Raises(False)

    table = flexarm.sweep(BASE, grid={"plant.mt": [-1.0, 1.5, 2.0, 2.5]}, metrics=["final_a"], controller=factory)
    assert table["status"].tolist() == ["invalid", "ok", "failed", "failed"]
    assert "run 2 (plant.mt = 2.0)" in table["error"][2] and "no law for 2 kg" in table["error"][2]
    assert "run 3 (plant.mt = 2.5)" in table["error"][3] and "returned str" in table["error"][3]
    with pytest.raises(RuntimeError, match=r"run 1 \(plant.mt = 2.0\)"):
        flexarm.sweep(BASE, grid={"plant.mt": [1.5, 2.0]}, controller=factory, strict=True)


def test_a_progress_callback_that_raises_stops_the_sweep_and_stores_no_false_failure(tmp_path):
    def broken(fraction):
        raise ValueError("progress bug")

    with pytest.raises(ValueError, match="progress bug"):
        flexarm.sweep(BASE, grid={"plant.mt": [1.5, 2.0, 2.5]}, progress=broken, store=tmp_path / "s")
    again = flexarm.sweep(BASE, grid={"plant.mt": [1.5, 2.0, 2.5]}, store=tmp_path / "s")
    assert set(again["status"]) == {"ok"} and again == flexarm.sweep(BASE, grid={"plant.mt": [1.5, 2.0, 2.5]})


def test_a_store_in_use_is_refused_and_a_half_made_store_resumes(tmp_path):
    import fcntl

    store = tmp_path / "s"
    store.mkdir()
    with open(store / ".lock", "a+") as fh:     # another sweep holds the store
        fh.write("pid 1 on elsewhere\n")
        fh.flush()
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        with pytest.raises(SpecError, match=r"in use by another sweep \(pid 1 on elsewhere\)"):
            flexarm.sweep(BASE, grid={"plant.mt": [1.5]}, store=store)
    # a kill right after the manifest was written: no rows.csv yet
    first = flexarm.sweep(BASE, grid={"plant.mt": [1.5, 2.0]}, store=store)
    (store / "rows.csv").unlink()
    again = flexarm.sweep(BASE, grid={"plant.mt": [1.5, 2.0]}, store=store)
    assert again == first and again.meta["computed"] == 2
    # a header-only rows.csv without a manifest (an older kill) is a new store
    (store / "manifest.json").unlink()
    (store / "rows.csv").write_text((store / "rows.csv").read_text().splitlines(keepends=True)[0])
    assert flexarm.sweep(BASE, grid={"plant.mt": [1.5, 2.0]}, store=store) == first


@pytest.mark.parametrize("line, match", [("9999", "run '9999' is not a run of 0 ... 1"), ("²", "run '²'")])
def test_a_store_with_a_foreign_run_index_is_damaged(tmp_path, line, match):
    """A line with a run index outside the sweep is reported and dropped (the runs it might have been
    are all there, intact); the table is the sweep's own."""
    store = tmp_path / "s"
    first = flexarm.sweep(BASE, grid={"plant.mt": [1.5, 2.0]}, metrics=["final_a"], store=store)
    rows = (store / "rows.csv").read_text(encoding="utf-8").splitlines(keepends=True)
    rows.append(line + rows[1][rows[1].index(","):])
    (store / "rows.csv").write_text("".join(rows) + "\n", encoding="utf-8")   # and a blank line: harmless
    with pytest.warns(flexarm.sweeps.SweepStoreWarning, match=re.escape(match)):
        again = flexarm.sweep(BASE, grid={"plant.mt": [1.5, 2.0]}, metrics=["final_a"], store=store)
    assert again == first and again.meta["computed"] == 0 and again.meta["damaged"] == 1


def test_values_that_defeat_the_table_are_rows_or_clear_errors(tmp_path):
    # integers beyond int64 are invalid rows, not a crash of the table
    table = flexarm.sweep(BASE, grid={"plant.mt": [-10 ** 30, 2.0]}, metrics=["final_a"])
    assert table["status"].tolist() == ["invalid", "ok"]
    # a string "2.0" and the number 2.0 are different sweeps for a store
    flexarm.sweep(BASE, grid={"plant.mt": ["2.0"]}, metrics=["final_a"], store=tmp_path / "h")
    with pytest.raises(SpecError, match="holds another sweep"):
        flexarm.sweep(BASE, grid={"plant.mt": [2.0]}, metrics=["final_a"], store=tmp_path / "h")
    # a very long value round-trips through the store and the CSV
    long = flexarm.sweep(BASE, grid={"controller.kind": ["r" * 200000, "rbf"]}, metrics=["final_a"],
                         store=tmp_path / "big")
    assert long["status"].tolist() == ["invalid", "ok"]
    assert SweepTable.from_csv(long.to_csv(tmp_path / "big.csv")) == long
    # an integer field is a sweep parameter (not for a distribution)
    seeds = flexarm.sweep(BASE.replace(**{"control.period": 5e-4, "control.noise_angle": 1e-3}),
                          grid={"control.seed": [0, 1]}, metrics=["final_error_theta1"])
    assert seeds["control.seed"].dtype == np.int64 and seeds["final_error_theta1"][0] != seeds["final_error_theta1"][1]
    with pytest.raises(SpecError, match="takes integers"):
        flexarm.sweep(BASE, samples={"control.seed": ("uniform", 0, 5)}, n=2)
    for spec in (("uniform", -1e308, 1e308), ("uniform", 1, 10 ** 400)):
        with pytest.raises(SpecError, match="finite"):
            flexarm.sweep(BASE, samples={"plant.mt": spec}, n=2)
    with pytest.raises(SpecError, match="plant.mt is given twice"):
        flexarm.sweep(BASE, grid={"plant.mt": [2.0], "plant": {"mt": [3.0]}})
    with pytest.raises(SpecError, match="store = ''"):
        flexarm.sweep(BASE, grid={"plant.mt": [2.0]}, store="")


def test_a_table_without_meta_leaves_no_stale_sidecar(tmp_path):
    table = flexarm.sweep(BASE, grid={"plant.mt": [2.0]}, metrics=["final_a"])
    table.to_csv(tmp_path / "t.csv")
    assert (tmp_path / "t.meta.json").exists()
    SweepTable({"x": [1.0]}).to_csv(tmp_path / "t.csv")
    assert not (tmp_path / "t.meta.json").exists() and SweepTable.from_csv(tmp_path / "t.csv").meta == {}
