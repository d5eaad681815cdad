"""`flexarm.run_batch`: identical to sequential runs, in order, summaries, flagged failures, errors."""
import subprocess
import sys
import threading

import numpy as np
import pytest

import flexarm
from flexarm import GainConditionWarning, NumericalInstabilityError, run_batch
from flexarm.config import paper_config
from flexarm.summary import jsonable, summarize

#: Short runs: 1 s of simulated time, a record every 50 ms.
BASE = paper_config().replace(**{"time.duration": 1.0, "time.record_every": 0.05})
#: The trapezoidal rule's Newton iteration cannot converge with these gains at this step (fails
#: in the first step, inside run()).
WILD = BASE.replace(**{"controller.k1": 1e7, "controller.k3": 1e7, "time.dt": 0.05})
#: The explicit scheme below its stability limit (4.29e-4 s on the nominal grid).
EXPLICIT = BASE.replace(**{"time.integrator": "explicit", "time.dt": 4e-4, "time.record_every": 0.04})


def configs():
    return [BASE.replace(**{"plant.mt": mt}) for mt in (1.5, 2.5)] + [EXPLICIT, BASE]


def without_wall_time(d):
    """``d`` without the wall time, NaN as None (so that NaN compares equal to NaN)."""
    return jsonable({k: v for k, v in d.items() if k != "wall_time"})


def assert_same_results(a, b):
    assert a.config == b.config
    for name, array in a.arrays().items():
        np.testing.assert_array_equal(array, getattr(b, name), err_msg=name)
    assert without_wall_time(a.diagnostics) == without_wall_time(b.diagnostics)


@pytest.fixture(scope="module")
def sequential():
    return [flexarm.Simulator(cfg).run() for cfg in configs()]


def test_equals_sequential_runs_in_input_order(sequential):
    batch = run_batch(configs(), workers=2)
    assert len(batch) == len(sequential)
    for seq, par in zip(sequential, batch):
        assert_same_results(seq, par)
    assert batch[2].diagnostics["integrator"] == "explicit"  # its dt was checked, its limit not computed
    assert batch[2].diagnostics["stability_limit"] is None
    # and with more workers than runs, or a single one
    for seq, par in zip(sequential[:2], run_batch(configs()[:2], workers=8)):
        assert_same_results(seq, par)
    assert_same_results(sequential[3], run_batch([BASE], workers=1)[0])


def test_summary_mode_keeps_only_the_summary(sequential):
    rows = run_batch(configs(), workers=2, record="summary")
    for seq, row in zip(sequential, rows):
        assert isinstance(row, dict) and row.pop("unstable") is False
        assert without_wall_time(row) == without_wall_time(summarize(seq))


@pytest.mark.filterwarnings("ignore::flexarm.errors.AccuracyWarning")  # WILD steps at dt = 0.05 s on purpose
def test_a_failed_run_is_flagged_not_raised(sequential):
    rows = run_batch([BASE, WILD, BASE], workers=2, record="summary")
    assert rows[0]["unstable"] is False and rows[2]["unstable"] is False
    failed = rows[1]
    assert failed["unstable"] is True
    assert "Newton" in failed["error"] and failed["failure_component"] == "newton"
    assert "settling_time_theta1" not in failed
    with pytest.raises(NumericalInstabilityError) as info:  # what the batch catches
        flexarm.Simulator(WILD).run()
    err = info.value
    assert (failed["error"], failed["failure_time"], failed["failure_step"]) == (str(err), err.time, err.step)
    full = run_batch([WILD, BASE], workers=2)
    partial = full[0]
    assert isinstance(partial, flexarm.Results)
    np.testing.assert_array_equal(partial.theta, err.partial_results.theta)
    assert partial.diagnostics["unstable"] is True and partial.diagnostics["error"] == str(err)
    assert "unstable" not in full[1].diagnostics
    assert_same_results(sequential[3], full[1])


def test_progress_bar_on_stderr(capsys):
    run_batch([BASE] * 3, workers=2, progress=True)
    err = capsys.readouterr().err
    assert "100%" in err and "3/3 runs" in err and err.endswith("\n")
    assert err.count("\n") == 1  # one line, redrawn in place
    run_batch([BASE], progress=False)
    assert capsys.readouterr().err == ""


def test_progress_callable_is_monotonic_and_uses_the_threads():
    seen, threads = [], set()

    def progress(fraction):
        seen.append(fraction)
        threads.add(threading.get_ident())

    run_batch([BASE.replace(**{"time.duration": 2.0})] * 4, workers=2, progress=progress)
    assert seen[-1] == 1.0 and all(b > a for a, b in zip(seen, seen[1:]))
    assert threading.get_ident() not in threads and len(threads) == 2  # called from both workers


def test_invalid_configurations_raise_before_any_run_starts():
    calls = []
    too_large = BASE.replace(**{"time.integrator": "explicit", "time.dt": 5e-4})
    with pytest.raises(ValueError, match=r"configs\[2\]: time\.dt = 0\.0005 s is above the explicit "
                                         r"scheme's stability limit 0\.0004293 s"):
        run_batch([BASE, EXPLICIT, too_large], progress=calls.append)
    assert calls == []


@pytest.mark.parametrize("kwargs, error, message", [
    ({"workers": 0}, ValueError, r"workers = 0 is out of range: expected workers >= 1"),
    ({"workers": -2}, ValueError, r"workers >= 1"),
    ({"workers": 1.5}, TypeError, r"workers = 1\.5 has the wrong type \(float\)"),
    ({"workers": True}, TypeError, r"wrong type \(bool\)"),
    ({"record": "ful"}, ValueError, r"record = 'ful' is not a valid choice: expected one of 'full', 'summary'"),
    ({"progress": "yes"}, TypeError, r"progress = 'yes' has the wrong type"),
])
def test_bad_arguments(kwargs, error, message):
    with pytest.raises(error, match=message):
        run_batch([BASE], **kwargs)


@pytest.mark.parametrize("configs_, message", [
    (BASE, r"single flexarm\.Config: expected a sequence of them \(hint: run_batch\(\[cfg\]\)\)"),
    ([BASE, {"plant": {"mt": 2.0}}], r"configs\[1\] has the wrong type \(dict\): expected a flexarm\.Config "
                                    r"\(hint: flexarm\.Config\.from_dict\(d\)\)"),
    ([BASE, None], r"configs\[1\] has the wrong type \(NoneType\)"),
    ("paper", r"configs has the wrong type \(str\)"),
    (42, r"configs has the wrong type \(int\)"),
])
def test_configs_must_be_configs(configs_, message):
    with pytest.raises(TypeError, match=message):
        run_batch(configs_)


def test_empty_batch_and_generators():
    assert run_batch([]) == []
    rows = run_batch((BASE.replace(**{"plant.mt": mt}) for mt in (1.5, 2.5)), record="summary")
    assert [r["unstable"] for r in rows] == [False, False]


def test_another_exception_stops_the_batch():
    # under the suite's filterwarnings = error, the gain-condition warning of Simulator(cfg) is an
    # exception raised in the worker: it reaches the caller, as in a sequential loop
    weak = BASE.replace(**{"controller.k5": 1.0})
    with pytest.raises(GainConditionWarning, match="controller.k5 = 1.0"):
        run_batch([BASE, weak, BASE], workers=2)

    def failing(fraction):
        raise RuntimeError("stop here")

    with pytest.raises(RuntimeError, match="stop here"):
        run_batch([BASE.replace(**{"time.duration": 3.0})] * 3, workers=2, progress=failing)


def test_import_flexarm_loads_neither_the_core_nor_dask():
    code = ("import sys, flexarm; assert callable(flexarm.run_batch) and callable(flexarm.sweep); "
            "bad = [m for m in ('flexarm._core', 'dask', 'distributed') if m in sys.modules]; "
            "assert not bad, bad")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr


def test_ctrl_c_stops_the_batch_and_leaves_it_usable(sigint_handled):
    import _thread

    run_batch([BASE])  # the compiled core is loaded
    seen = []
    timer = threading.Timer(0.3, _thread.interrupt_main)
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            run_batch([paper_config()] * 200, workers=2, record="summary", progress=seen.append)
    finally:
        timer.cancel()
    assert seen and seen[-1] < 1.0  # stopped part-way (200 runs of 15 s take far longer than 0.3 s)
    assert run_batch([BASE], record="summary")[0]["unstable"] is False
