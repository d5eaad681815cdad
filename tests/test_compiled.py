"""Compiled laws: a numba function of plain arrays, called by the core through a C pointer."""
import math
import os
import sys
import threading
import time

import numpy as np
import pytest

numba = pytest.importorskip("numba")

import flexarm  # noqa: E402
from flexarm.config import paper_config  # noqa: E402
from flexarm.controllers import MEASUREMENTS, CompiledController, Measurements, PythonRBFController  # noqa: E402

EXAMPLES = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "examples")


@pytest.fixture(scope="module")
def compiled_rbf(import_example):
    return import_example("compiled_rbf")


@pytest.mark.parametrize("integrator, dt", [("trapezoidal", 5e-4), ("explicit", 4e-4)])
def test_the_compiled_paper_law_reproduces_the_builtin_over_a_whole_run(compiled_rbf, integrator, dt):
    cfg = paper_config().replace(**{"time.integrator": integrator, "time.dt": dt, "time.record_every": 10 * dt})
    ref = flexarm.Simulator(cfg).run()
    ctrl = compiled_rbf.make_controller(cfg)
    sim = flexarm.Simulator(cfg, controller=ctrl)
    assert sim.thread_safe and sim.n_state == flexarm.Simulator(cfg).n_state
    res = sim.run()
    assert res.t[-1] == pytest.approx(15.0)
    for name in ("theta", "dtheta", "tip", "tau", "f", "a_hat", "W", "V"):
        np.testing.assert_allclose(getattr(res, name), getattr(ref, name), rtol=0,
                                   atol=1e-10 * max(1.0, float(np.max(np.abs(getattr(ref, name))))), err_msg=name)
    assert res.diagnostics["controller"] == "compiled_rbf" and res.diagnostics["controller_uses_oracle"]


def test_the_compiled_law_equals_its_python_form_and_the_builtin_on_random_states(compiled_rbf, rng):
    cfg = paper_config().replace(**{"plant.tip_moment": "rotary"})
    ctrl = compiled_rbf.make_controller(cfg)
    builtin, sim = flexarm.Simulator(cfg), flexarm.Simulator(cfg, controller=ctrl)
    for _ in range(10):
        y = builtin.state.copy()
        y[builtin.layout["theta"]] = rng.uniform(-1.2, 1.2, 2)
        y[builtin.layout["dtheta"]] = rng.uniform(-1, 1, 2)
        for seg, scale in (("u1", 1e-2), ("u2", 1e-2), ("v1", 0.1), ("v2", 0.1), ("I", 1e-2), ("W", 0.1)):
            sl = builtin.layout[seg]
            y[sl] += rng.normal(0, scale, sl.stop - sl.start)
        a, b = builtin.rhs(y), sim.rhs(y)
        assert np.max(np.abs(a - b)) <= 1e-13 * np.max(np.abs(a))
        # the same law run in Python (CompiledController.compute) gives the same inputs and rates
        (tau1, tau2, f1, f2), a_hat, dW = ctrl.compute(Measurements(sim.measurements(y)), y[sim.layout["W"]])
        got = sim.inputs(y)
        np.testing.assert_allclose([tau1, tau2, f1, f2, a_hat],
                                   [got[k] for k in ("tau1", "tau2", "f1", "f2", "a_hat")], rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(dW, b[sim.layout["W"]], rtol=1e-13, atol=1e-15)


def _constant(m, x, p, u, dx):
    u[0] = p[0]
    u[1] = p[1]
    u[2] = 0.0
    u[3] = 0.0
    u[4] = 0.0


def test_one_compiled_law_serves_many_parameter_sets_without_compiling_again():
    a = CompiledController(_constant, params=[1.0, 2.0])
    b = CompiledController(_constant, params=[3.0, -4.0])
    cfg = paper_config().replace(**{"controller.kind": "none"})
    sa, sb = flexarm.Simulator(cfg, controller=a), flexarm.Simulator(cfg, controller=b)
    assert a._compiled_law()[0] == b._compiled_law()[0]              # the same machine code
    ia, ib = sa.inputs(sa.state), sb.inputs(sb.state)
    assert (ia["tau1"], ia["tau2"], ib["tau1"], ib["tau2"]) == (1.0, 2.0, 3.0, -4.0)


def _raises(m, x, p, u, dx):
    if m[0] > 1e-4:
        raise ValueError("theta1 too large")
    u[0] = 5.0


def _nan_f2(m, x, p, u, dx):
    u[0] = 5.0
    u[3] = np.nan if m[0] > 1e-4 else 0.0


def _nan_rate(m, x, p, u, dx):
    u[0] = 5.0
    dx[0] = np.inf if m[0] > 1e-4 else 0.0


@pytest.mark.parametrize("law, state_size, component, match", [
    (_raises, 0, "controller.return", r"the compiled law '_raises' failed with code 1 \(an exception inside the law"),
    (_nan_f2, 0, "controller.f2", r"returned f2 = nan"),
    (_nan_rate, 1, "controller.dx[0]", r"returned the state rate dx\[0\] = inf"),
])
def test_a_failing_compiled_law_is_named(law, state_size, component, match):
    cfg = paper_config().replace(**{"controller.kind": "none", "time.duration": 0.2})
    sim = flexarm.Simulator(cfg, controller=CompiledController(law, state_size=state_size))
    with pytest.raises(flexarm.NumericalInstabilityError, match=match) as info:
        sim.run()
    assert info.value.component == component and info.value.partial_results.t.size >= 1


@pytest.mark.parametrize("kwargs, error, match", [
    ({"law": 3}, TypeError, r"law must be a Python function law\(m, x, p, u, dx\) \(or a numba.njit one\), got int"),
    ({"state_size": "2"}, TypeError, r"state_size = '2' has the wrong type: expected an int >= 0"),
    ({"state_size": 2 ** 40}, ValueError, r"state_size = 1099511627776 is out of range: expected 0 to 1000"),
    ({"state_size": 2, "initial_state": [1.0]}, ValueError, r"initial_state has 1 entries, expected state_size = 2"),
    ({"params": [[1.0, 2.0]]}, ValueError, r"params has shape \(1, 2\): expected a 1-d sequence"),
    ({"params": [1.0, float("nan")]}, ValueError, r"params = \[1.0, nan\] is out of range: expected finite numbers"),
    ({"params": ["a"]}, TypeError, r"params = \['a'\] has the wrong type"),
])
def test_bad_compiled_controllers_are_refused_clearly(kwargs, error, match):
    args = {"law": _constant, **kwargs}
    with pytest.raises(error, match=match):
        CompiledController(args.pop("law"), **args)


def test_a_law_numba_cannot_compile_is_refused_at_construction():
    def uses_a_dict(m, x, p, u, dx):
        u[0] = {"a": object()}["a"]

    with pytest.raises(TypeError, match=r"the law 'uses_a_dict' could not be compiled by numba"):
        flexarm.Simulator(paper_config(), controller=CompiledController(uses_a_dict))


def _steps_while_this_thread_holds_the_gil(sim, n):
    """Start ``sim.step(n)`` in a thread, then hold the GIL in this one (a huge switch interval and a
    busy loop) for 0.3 s; return how many steps the other thread made meanwhile."""
    switch = sys.getswitchinterval()
    thread = threading.Thread(target=sim.step, args=(n,))
    thread.start()
    while sim.steps == 0:                                   # the run has started (it took the GIL once)
        pass
    sys.setswitchinterval(100.0)
    try:
        before, t0 = sim.steps, time.perf_counter()
        while time.perf_counter() - t0 < 0.3:
            pass                                            # Python bytecode: the GIL stays here
        during = sim.steps - before
    finally:
        sys.setswitchinterval(switch)
    thread.join()
    return during


def test_compiled_laws_run_while_another_thread_holds_the_gil(compiled_rbf):
    cfg = paper_config().replace(**{"time.duration": 15.0})
    compiled = flexarm.Simulator(cfg, controller=compiled_rbf.make_controller(cfg))
    assert _steps_while_this_thread_holds_the_gil(compiled, 25_000) > 1000
    # (a Python law takes the GIL at every call; how often it gets it from a busy thread is up to the
    # interpreter, so only its flag is checked)
    assert compiled.thread_safe and not flexarm.Simulator(cfg, controller=PythonRBFController(cfg)).thread_safe


def test_run_batch_runs_compiled_laws_as_sequential_runs_would(compiled_rbf):
    cfg = paper_config().replace(**{"time.duration": 1.0})
    cfgs = [cfg.replace(**{"plant.mt": mt}) for mt in (1.5, 2.0, 2.5)]
    batch = flexarm.run_batch(cfgs, workers=2, controller=compiled_rbf.make_controller)
    for c, res in zip(cfgs, batch):
        np.testing.assert_array_equal(res.theta, flexarm.Simulator(c).run().theta)
    with pytest.raises(RuntimeError, match=r"run 0: the controller factory 'boom' raised KeyError"):
        def boom(cfg):
            raise KeyError("factory boom")
        flexarm.run_batch(cfgs, controller=boom)


def test_measurement_order_is_the_cores():
    from flexarm import _core

    assert MEASUREMENTS == tuple(_core.MEASUREMENTS) and MEASUREMENTS.index("a") == len(MEASUREMENTS) - 2


def test_a_sweep_runs_a_compiled_law_in_threads(compiled_rbf):
    base = paper_config().replace(**{"time.duration": 0.5})
    table = flexarm.sweep(base, grid={"plant.mt": [1.5, 2.5]}, metrics=["settling_time_theta1", "final_a_hat"],
                          workers=2, controller=compiled_rbf.make_controller)
    same = flexarm.sweep(base, grid={"plant.mt": [1.5, 2.5]}, metrics=["settling_time_theta1", "final_a_hat"],
                         workers=2)
    np.testing.assert_array_equal(table["final_a_hat"], same["final_a_hat"])
    assert not np.any(table["unstable"])
    with pytest.raises(TypeError, match="cannot be combined with client="):
        flexarm.sweep(base, grid={"plant.mt": [1.5]}, client=object(), controller=compiled_rbf.make_controller)


def _writes_out_of_bounds(m, x, p, u, dx):
    for i in range(5, 200):
        u[i] = 1.0


def _writes_its_arguments(m, x, p, u, dx):
    x[0] = 5.0
    p[0] = -1.0
    m[0] = 7.0
    u[0] = 1.0
    dx[0] = 0.0


def _returns_a_value(m, x, p, u, dx):
    return u


def _four_arguments(m, x, p, u):
    u[0] = 1.0


def test_an_index_out_of_bounds_is_an_error_not_a_crash():
    cfg = paper_config().replace(**{"controller.kind": "none", "time.duration": 0.05})
    sim = flexarm.Simulator(cfg, controller=CompiledController(_writes_out_of_bounds))
    with pytest.raises(flexarm.NumericalInstabilityError, match=r"failed with code 1 \(an exception inside the law, "
                                                                r"e.g. an index out of bounds") as info:
        sim.run()
    assert info.value.component == "controller.return"
    with pytest.raises(IndexError):                            # and Python shows which one
        CompiledController(_writes_out_of_bounds).compute(Measurements(np.zeros(len(MEASUREMENTS))), np.zeros(0))


def test_a_law_cannot_write_the_state_or_its_parameters():
    cfg = paper_config().replace(**{"controller.kind": "none", "time.integrator": "explicit", "time.dt": 1e-4,
                                    "time.duration": 0.01, "time.record_every": 1e-4})
    law = CompiledController(_writes_its_arguments, state_size=1, initial_state=[0.25], params=[3.0])
    res = flexarm.Simulator(cfg, controller=law).run()
    np.testing.assert_array_equal(res.W, 0.25)                # x was a copy; dx = 0 keeps it
    np.testing.assert_array_equal(law.params, [3.0])
    assert res.theta[-1, 0] > 0                                # tau1 = 1 acted


@pytest.mark.parametrize("law, match", [
    (_returns_a_value, r"could not be compiled by numba: a law is a function law\(m, x, p, u, dx\) .* returns nothing"),
    (_four_arguments, r"law _four_arguments\(m, x, p, u\) has the wrong signature: expected five positional"),
    (math.sin, r"law must be a Python function"),
    (CompiledController, r"law must be a Python function"),
])
def test_laws_of_the_wrong_form_are_refused_clearly(law, match):
    with pytest.raises(TypeError, match=match):
        c = CompiledController(law)
        flexarm.Simulator(paper_config(), controller=c)


def test_compiled_controllers_are_read_only_and_validate_their_flags():
    c = CompiledController(_constant, params=[1.0, 2.0])
    with pytest.raises(AttributeError):
        c.params = np.ones(8)
    with pytest.raises(AttributeError):
        c.state_size = 3
    with pytest.raises(ValueError, match="read-only"):
        c.params[0] = 5.0
    with pytest.raises(TypeError, match=r"uses_oracle = 'no' has the wrong type"):
        CompiledController(_constant, uses_oracle="no")
    with pytest.raises(TypeError, match=r"name = 5 has the wrong type"):
        CompiledController(_constant, name=5)


def test_a_division_by_zero_is_inf_as_in_numpy_and_is_reported_as_the_output():
    def divides(m, x, p, u, dx):
        u[0] = 1.0 / (m[0] - m[0])

    sim = flexarm.Simulator(paper_config().replace(**{"controller.kind": "none", "time.duration": 0.01}),
                            controller=CompiledController(divides))
    with pytest.raises(flexarm.NumericalInstabilityError, match=r"returned tau1 = (inf|nan)") as info:
        sim.run()
    assert info.value.component == "controller.tau1"
