"""One Simulator per thread, enforced; lifetimes of Python laws; interpreter exit during a run."""
import gc
import os
import subprocess
import sys
import threading
import time
import weakref

import numpy as np
import pytest

import flexarm
from flexarm.config import paper_config
from flexarm.controllers import PythonRBFController

BUSY = "this Simulator is busy"


def _two_threads_on_one_simulator(make, call, trials):
    """Each trial: two threads call ``call(sim)`` on one new Simulator at the same moment.  Returns the
    outcomes: ("ok", result) or ("busy", message)."""
    outcomes = []
    for _ in range(trials):
        sim = make()
        barrier = threading.Barrier(2)
        got = [None, None]

        def worker(k):
            barrier.wait()
            try:
                got[k] = ("ok", call(sim))
            except RuntimeError as err:
                got[k] = ("busy", str(err))

        threads = [threading.Thread(target=worker, args=(k,)) for k in range(2)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        outcomes.append(got)
    return outcomes


@pytest.mark.parametrize("law", ["builtin", "python"])
def test_two_threads_on_one_simulator_get_a_clear_error_or_the_serial_result(law):
    cfg = paper_config().replace(**{"time.duration": 0.05 if law == "python" else 0.3})
    controller = (lambda: PythonRBFController(cfg)) if law == "python" else (lambda: None)
    serial = flexarm.Simulator(cfg, controller=controller()).run()
    outcomes = _two_threads_on_one_simulator(lambda: flexarm.Simulator(cfg, controller=controller()),
                                             lambda sim: sim.run(), trials=50 if law == "builtin" else 10)
    busy = 0
    for pair in outcomes:
        assert sum(kind == "ok" for kind, _ in pair) >= 1          # one of the two always runs
        for kind, value in pair:
            if kind == "busy":
                busy += 1
                assert BUSY in value and "one Simulator per thread" in value
        # when both ran, they ran one after the other: the first is the whole serial run, the second
        # runs the rest of the configured duration (nothing)
        oks = [value for kind, value in pair if kind == "ok"]
        first = [r for r in oks if r.t.size and r.t[0] == 0.0]
        assert len(first) == 1 and all(r.t.size == 0 for r in oks if r is not first[0])
        np.testing.assert_array_equal(first[0].t, serial.t)
        np.testing.assert_array_equal(first[0].theta, serial.theta)
        np.testing.assert_array_equal(first[0].W, serial.W)
    assert busy >= 1                                               # the guard really was hit


def test_every_call_from_another_thread_while_running_is_refused():
    cfg = paper_config().replace(**{"time.duration": 60.0, "time.record_every": 0.1})
    sim = flexarm.Simulator(cfg)
    started = threading.Event()
    result = {}

    def runner():
        result["res"] = sim.run(progress=lambda f: started.set())   # called from inside the run

    calls = {"step": lambda: sim.step(1), "rhs": lambda: sim.rhs(sim.state), "inputs": lambda: sim.inputs(sim.state),
             "measurements": lambda: sim.measurements(), "hold": lambda: sim.hold((0, 0, 0, 0)),
             "set_state": lambda: sim.set_state(np.zeros(sim.n_state), time=1.0), "run": lambda: sim.run(0.1)}
    refused = {name: 0 for name in calls}
    t = threading.Thread(target=runner)
    t.start()
    assert started.wait(30)
    while t.is_alive() and min(refused.values()) == 0:
        for name, call in calls.items():
            try:
                call()
            except RuntimeError as err:
                assert BUSY in str(err)
                refused[name] += 1
    t.join()
    assert all(n >= 1 for n in refused.values()), refused
    assert result["res"].t[-1] == pytest.approx(60.0)          # the run itself was not disturbed
    np.testing.assert_array_equal(result["res"].theta, flexarm.Simulator(cfg).run().theta)


def test_a_controller_calling_into_its_own_simulator_is_refused():
    from flexarm.controllers import Controller

    class Reentrant(Controller):
        sim = None

        def compute(self, m, x):
            if self.sim is not None:                 # set once built (construction calls compute too)
                self.sim.inputs(self.sim.state)
            return (0.0, 0.0, 0.0, 0.0), 0.0, None

    law = Reentrant()
    law.sim = flexarm.Simulator(paper_config().replace(**{"controller.kind": "none"}), controller=law)
    with pytest.raises(RuntimeError, match=BUSY):
        law.sim.step(1)
    law.sim = None


def _rss_bytes():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


@pytest.mark.skipif(not os.path.exists("/proc/self/statm"), reason="needs /proc")
def test_a_controller_holding_its_simulator_is_collected():
    cfg = paper_config().replace(**{"grid.dx": 0.02})               # a larger simulator: a leak shows
    refs = []

    def cycle():
        law = PythonRBFController(cfg)
        law.sim = flexarm.Simulator(cfg, controller=law)          # law -> sim -> core -> law
        refs.append(weakref.ref(law.sim))

    for _ in range(5):
        cycle()
    gc.collect()
    before = _rss_bytes()
    for _ in range(100):
        cycle()
    gc.collect()
    grown = _rss_bytes() - before
    assert all(r() is None for r in refs)                          # every cycle was collected
    assert grown < 20e6, f"RSS grew by {grown / 1e6:.1f} MB over 100 cycles"


EXIT_SCRIPT = """
import threading, time, flexarm
from flexarm.controllers import PythonRBFController
cfg = flexarm.paper_config().replace(**{{"time.duration": 2000.0, "time.record_every": 0.5}})
law = PythonRBFController(cfg) if {python} else None
sim = flexarm.Simulator(cfg, controller=law)
threading.Thread(target=lambda: sim.run(progress={progress}), daemon=True).start()
time.sleep(0.3)
print("exiting")
"""


@pytest.mark.parametrize("python, progress", [(False, None), (False, "lambda f: None"), (True, None)],
                         ids=["builtin", "progress", "python-law"])
def test_interpreter_exit_during_a_run_in_a_daemon_thread_is_clean(python, progress):
    code = EXIT_SCRIPT.format(python=python, progress=progress)
    for _ in range(3):
        proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
        assert proc.returncode == 0, proc.stderr
        assert "exiting" in proc.stdout and "terminate" not in proc.stderr


def test_interpreter_exit_during_a_batch_in_a_daemon_thread_does_not_wait_for_it():
    code = """
import threading, time, flexarm
cfg = flexarm.paper_config().replace(**{"time.duration": 3e4, "time.record_every": 1.0})
threading.Thread(target=lambda: flexarm.run_batch([cfg, cfg], workers=2), daemon=True).start()
time.sleep(0.5)
print("exiting")
"""
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and "exiting" in proc.stdout, proc.stderr
    assert "terminate" not in proc.stderr and time.perf_counter() - t0 < 20   # the runs take minutes
