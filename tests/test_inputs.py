"""Inputs as data: Simulator.hold, and Python laws whose outputs change between calls.

The implicit integrator caches F(y_n) between steps.  Whatever changes the inputs between two calls
(a new hold, a Python law's own attributes) must be seen by the next step: each next step is
compared with a fresh solve from the same state and time.
"""
import numpy as np
import pytest

import flexarm
from flexarm.config import paper_config
from flexarm.controllers import Controller

INPUTS = [(3.0, -2.0, 1.5, -0.5), (-8.0, 4.0, -3.0, 2.0), (0.0, 0.0, 0.0, 0.0), (12.0, 6.0, 0.5, 1.0)]


def _config(integrator, kind, **extra):
    dt = 5e-4 if integrator == "trapezoidal" else 1e-4
    changes = {"time.integrator": integrator, "time.dt": dt, "time.duration": 0.1, "time.record_every": dt,
               "time.newton_tol": 1e-14, "controller.kind": kind}
    changes.update(extra)
    return paper_config().replace(**changes)


def _relative(a, b, y):
    return float(np.max(np.abs(a - b)) / (1.0 + np.max(np.abs(y))))


def _fresh_step(cfg, y, t, inputs, mode, controller=None):
    fresh = flexarm.Simulator(cfg, controller=controller)
    fresh.set_state(y, time=t)
    if inputs is not None:
        fresh.hold(inputs, mode)
    fresh.step(1)
    return fresh.state.copy()


@pytest.mark.parametrize("integrator", ["trapezoidal", "explicit"])
@pytest.mark.parametrize("kind, mode", [("none", "replace"), ("rbf", "add"), ("rbf", "replace")])
def test_after_every_change_of_held_inputs_the_next_step_is_a_fresh_solve(integrator, kind, mode):
    cfg = _config(integrator, kind)
    sim = flexarm.Simulator(cfg)
    sim.hold(INPUTS[0], mode)
    sim.step(10)
    worst = 0.0
    for u in INPUTS[1:]:
        y, t = sim.state.copy(), sim.time
        sim.hold(u, mode)
        assert sim.held == (u, mode)
        sim.step(1)
        expected = _fresh_step(cfg, y, t, u, mode)
        assert np.max(np.abs(expected - y)) > 1e-6          # the step really moves the state
        worst = max(worst, _relative(sim.state, expected, y))
        sim.step(3)                                          # and carries on with the same hold
    assert worst <= 1e-12


class _Settable(Controller):
    """A Python law whose held output is changed from outside between calls (as an RL loop does)."""

    def __init__(self):
        self.u = INPUTS[0]

    def compute(self, m, x):
        return self.u, 0.0, None


@pytest.mark.parametrize("integrator", ["trapezoidal", "explicit"])
def test_a_python_law_changed_between_calls_is_seen_by_the_next_step(integrator):
    cfg = _config(integrator, "none")
    law = _Settable()
    sim = flexarm.Simulator(cfg, controller=law)
    sim.step(10)
    worst = 0.0
    for u in INPUTS[1:]:
        y, t = sim.state.copy(), sim.time
        law.u = u
        sim.step(1)
        other = _Settable()
        other.u = u
        expected = _fresh_step(cfg, y, t, None, None, controller=other)
        worst = max(worst, _relative(sim.state, expected, y))
    assert worst <= 1e-12


def test_a_hold_without_a_law_is_open_loop_control_and_release_restores_the_law():
    cfg = _config("trapezoidal", "rbf")
    sim = flexarm.Simulator(cfg)
    sim.hold((1.0, 2.0, 3.0, 4.0))
    got = sim.inputs(sim.state)
    assert (got["tau1"], got["tau2"], got["f1"], got["f2"]) == (1.0, 2.0, 3.0, 4.0)
    W0 = sim.W.copy()
    sim.step(20)
    np.testing.assert_array_equal(sim.W, W0)                 # replaced: the law's state is frozen
    sim.release()
    assert sim.held is None
    free = flexarm.Simulator(cfg)
    free.set_state(sim.state, time=sim.time)
    assert sim.inputs(sim.state) == free.inputs(free.state)
    sim.hold((1.0, 0.0, 0.0, 0.0), "add")
    added, base = sim.inputs(sim.state), free.inputs(free.state)
    assert added["tau1"] == base["tau1"] + 1.0 and added["f2"] == base["f2"]


def test_a_constant_torque_on_a_free_arm_spins_joint_one_as_the_rigid_body_predicts():
    """Open loop (kind "none") with a held torque on joint 1 only and no gravity: as long as the links
    are almost rigid, the whole arm (about joint 1) turns at the angular acceleration of its inertia.
    Checked at t = 0, where the links are straight and at rest: θ1'' = τ1 / Jm1 exactly (9)."""
    cfg = _config("trapezoidal", "none")
    sim = flexarm.Simulator(cfg)
    sim.hold((2.0, 0.0, 0.0, 0.0))
    f = sim.rhs(sim.state)
    assert f[sim.layout["dtheta"]][0] == pytest.approx(2.0 / cfg.plant.Jm1, rel=1e-14)


@pytest.mark.parametrize("inputs, match", [
    ((1.0, 2.0, 3.0), r"expected 4 numbers \(tau1, tau2 in N m, f1, f2 in N\)"),
    ((1.0, float("nan"), 0.0, 0.0), r"held input tau2 = nan is out of range: expected a finite number"),
    ((1.0, 0.0, float("inf"), 0.0), r"held input f1 = inf is out of range"),
    ("abcd", r"inputs = 'abcd' is not valid"),
])
def test_bad_held_inputs_are_refused(inputs, match):
    sim = flexarm.Simulator(_config("trapezoidal", "none"))
    with pytest.raises((ValueError, TypeError), match=match):
        sim.hold(inputs)
    assert sim.held is None


def test_a_bad_hold_mode_is_refused():
    sim = flexarm.Simulator(_config("trapezoidal", "none"))
    with pytest.raises(ValueError, match=r"mode = 'sum' is not valid: expected 'replace' or 'add'"):
        sim.hold((0, 0, 0, 0), "sum")


def test_held_inputs_are_saturated_under_sampled_control():
    cfg = _config("trapezoidal", "rbf", **{"control.period": 1e-3, "control.tau_max": 5.0, "control.f_max": 1.0})
    sim = flexarm.Simulator(cfg)
    sim.hold((100.0, -100.0, 50.0, -50.0))
    sim.step(4)
    got = sim.inputs(sim.state)
    assert (got["tau1"], got["tau2"], got["f1"], got["f2"]) == (5.0, -5.0, 1.0, -1.0)
