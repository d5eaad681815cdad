"""Controllers written in Python, driven from the C++ loop."""
import numpy as np
import pytest

import flexarm
from flexarm.config import paper_config
from flexarm.controllers import MEASUREMENTS, Controller, Measurements, PythonRBFController, boundary_law
from flexarm import _core


def random_states(sim, rng, count=10):
    for _ in range(count):
        y = sim.state.copy()
        y[sim.layout["theta"]] = rng.uniform(-1.2, 1.2, 2)
        y[sim.layout["dtheta"]] = rng.uniform(-1, 1, 2)
        for name, scale in (("u1", 1e-2), ("u2", 1e-2), ("v1", 0.1), ("v2", 0.1), ("I", 1e-2)):
            sl = sim.layout[name]
            y[sl] = rng.normal(0, scale, sl.stop - sl.start)
        sl = sim.layout["W"]
        y[sl] += rng.normal(0, 0.1, sl.stop - sl.start)
        yield y


def test_measurement_names_agree_with_the_core():
    assert tuple(_core.MEASUREMENTS) == MEASUREMENTS
    m = Measurements(np.arange(len(MEASUREMENTS), dtype=float))
    assert m.theta2 == 1.0 and m.a_dot == len(MEASUREMENTS) - 1
    with pytest.raises(AttributeError, match="no measurement 'theta3'"):
        m.theta3


@pytest.mark.parametrize("tip", ["free", "rotary"])
def test_python_rbf_law_equals_the_builtin_on_random_states(rng, tip):
    cfg = paper_config().replace(**{"plant.tip_moment": tip})
    builtin = flexarm.Simulator(cfg)
    python = flexarm.Simulator(cfg, controller=PythonRBFController(cfg))
    assert python.n_state == builtin.n_state
    np.testing.assert_array_equal(python.state, builtin.state)
    for y in random_states(builtin, rng):
        a, b = builtin.rhs(y), python.rhs(y)
        assert np.max(np.abs(a - b)) <= 1e-13 * np.max(np.abs(a))
        ia, ib = builtin.inputs(y), python.inputs(y)
        for key in ("tau1", "tau2", "f1", "f2", "a_hat"):
            assert ib[key] == pytest.approx(ia[key], rel=1e-13, abs=1e-13)


@pytest.mark.parametrize("integrator, dt", [("trapezoidal", 5e-4), ("explicit", 4e-4)])
def test_python_rbf_law_reproduces_the_builtin_run(integrator, dt):
    cfg = paper_config().replace(**{"time.integrator": integrator, "time.dt": dt, "time.duration": 1.0,
                                    "time.record_every": 10 * dt})
    ra = flexarm.Simulator(cfg).run()
    rb = flexarm.Simulator(cfg, controller=PythonRBFController(cfg)).run()
    for name in ("theta", "tip", "f", "a_hat", "W", "V"):
        np.testing.assert_allclose(getattr(rb, name), getattr(ra, name), rtol=1e-10, atol=1e-12, err_msg=name)
    assert rb.diagnostics["controller"] == "PythonRBFController"


class JointPD(Controller):
    """τ = -k e - k ė on both joints, no tip forces: the built-in "pd" written in Python."""

    def __init__(self, cfg):
        self.g = cfg.controller

    def compute(self, m, x):
        g = self.g
        return (-g.k1 * m.e1 - g.k2 * m.de1, -g.k3 * m.e2 - g.k4 * m.de2, 0.0, 0.0), 0.0, None


def test_stateless_python_controller_equals_builtin_pd(rng):
    cfg = paper_config().replace(**{"controller.kind": "pd", "time.duration": 0.5})
    builtin = flexarm.Simulator(cfg)
    python = flexarm.Simulator(cfg, controller=JointPD(cfg))
    for y in random_states(builtin, rng, 3):
        np.testing.assert_allclose(python.rhs(y), builtin.rhs(y), rtol=1e-14, atol=1e-12)
    np.testing.assert_allclose(python.run().theta, builtin.run().theta, rtol=0, atol=1e-13)


def test_boundary_law_matches_the_builtin_fixed_estimate(rng):
    cfg = paper_config().replace(**{"controller.kind": "boundary"})
    sim = flexarm.Simulator(cfg)
    g, p = cfg.controller, cfg.plant
    for y in random_states(flexarm.Simulator(paper_config()), rng, 5):
        y = y[: sim.n_state]
        ref = sim.inputs(y)
        values = np.array([_measure(sim, y, name) for name in MEASUREMENTS])
        m = Measurements(values)
        a_hat = p.rho2 * p.L2 * np.sin(m.theta2) ** 2 + g.m2_hat + g.mt_hat * np.sin(m.theta2) ** 2
        got = boundary_law(cfg, m, a_hat)
        np.testing.assert_allclose(got, [ref["tau1"], ref["tau2"], ref["f1"], ref["f2"]], rtol=1e-12, atol=1e-12)


def _measure(sim, y, name):
    lay, d = sim.layout, sim.inputs(y)
    th, dth = y[lay["theta"]], y[lay["dtheta"]]
    cfg = sim.config
    direct = {"theta1": th[0], "theta2": th[1], "dtheta1": dth[0], "dtheta2": dth[1],
              "e1": th[0] - cfg.target.theta1d, "e2": th[1] - cfg.target.theta2d, "de1": dth[0], "de2": dth[1],
              "u1E": y[lay["u1"]][-1], "u2E": y[lay["u2"]][-1], "I1": y[lay["I"]][0], "I2": y[lay["I"]][1]}
    return direct[name] if name in direct else d[name]


class Broken(Controller):
    state_size = 2

    def __init__(self, mode):
        self.mode = mode

    def initial_state(self):
        return [0.0] * (3 if self.mode == "init" else 2)

    def compute(self, m, x):
        if self.mode == "raise":
            raise RuntimeError("controller failed on purpose")
        return (0.0, 0.0, 0.0, 0.0), 0.0, np.zeros(5)


def test_python_controller_errors_are_clear():
    cfg = paper_config().replace(**{"time.duration": 0.1})
    with pytest.raises(ValueError, match="initial_state\\(\\) returned 3 values, expected state_size = 2"):
        flexarm.Simulator(cfg, controller=Broken("init"))
    with pytest.raises(ValueError, match="state rate has 5 entries, expected 2"):
        flexarm.Simulator(cfg, controller=Broken("size")).run()
    with pytest.raises(RuntimeError, match="controller failed on purpose"):  # its own error, unchanged
        flexarm.Simulator(cfg, controller=Broken("raise")).run()
    with pytest.raises(TypeError, match="flexarm.controllers.Controller"):
        flexarm.Simulator(cfg, controller=object())


@pytest.mark.parametrize("where", ["input", "estimate", "rate"])
def test_a_law_returning_float32_is_told_so_not_the_solver(where):
    """float32 outputs round to 7 digits, which the Newton iteration's finite differences cannot use:
    the law is named, not the solver."""
    cfg = paper_config().replace(**{"time.duration": 0.05})

    class F32(Controller):
        state_size = 1 if where == "rate" else 0

        def initial_state(self):
            return [0.0] * self.state_size

        def compute(self, m, x):
            u = boundary_law(cfg, m, 2.0)
            if where == "input":
                u = tuple(np.array(u, dtype=np.float32))
            est = np.float32(2.0) if where == "estimate" else 2.0
            dx = np.zeros(1, dtype=np.float32) if where == "rate" else None
            return u, est, dx

    name = {"input": "tau1", "estimate": "a_hat", "rate": "dx"}[where]
    with pytest.raises(TypeError, match=rf"F32\.compute returned {name} as float32: expected float64"):
        flexarm.Simulator(cfg, controller=F32()).run()
