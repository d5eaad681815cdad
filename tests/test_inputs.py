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


# ------------------------------------------------------------------ sampled-data control and held inputs
def _sampled(**extra):
    changes = {"time.duration": 0.1, "control.period": 1e-3, "control.tau_max": 50.0, "control.f_max": 5.0}
    changes.update(extra)
    return paper_config().replace(**changes)


def test_limits_act_on_held_samples_only():
    """Before the first sample the law is evaluated as it is (the paper's 300 N m step at t = 0), and
    the sparsity probe sees the law unlimited; from the first sample on, the held inputs are limited."""
    sim = flexarm.Simulator(_sampled())
    assert sim.inputs(sim.state)["tau1"] == pytest.approx(300.0)
    sim.step(1)
    assert sim.inputs(sim.state)["tau1"] == 50.0
    free = flexarm.Simulator(_sampled(**{"control.tau_max": float("inf"), "control.f_max": float("inf")}))
    assert sim._core.newton_stats() is not None and free.n_state == sim.n_state


def test_a_released_law_is_sampled_at_once_and_its_state_moves_at_samples_only():
    cfg = _sampled(**{"control.period": 1.5e-3, "control.tau_max": float("inf"), "control.f_max": float("inf")})
    sim = flexarm.Simulator(cfg)                               # 3 steps per period
    sim.hold((1.0, 0.0, 0.0, 0.0))
    sim.step(4)                                                # ends between two sample instants
    W = sim.W.copy()
    sim.release()
    law = flexarm.Simulator(cfg)                               # the law itself at this state
    law.set_state(sim.state, time=sim.time)
    expected = law.inputs(law.state)
    sim.step(1)                                                # the law is sampled at the step's start
    W1 = sim.W.copy()
    assert not np.array_equal(W1, W)                           # its state moved, at the sample
    sim_in = sim.inputs(sim.state)                             # held until the next instant
    assert (sim_in["tau1"], sim_in["f2"]) == (expected["tau1"], expected["f2"])
    np.testing.assert_array_equal(sim.W, W1)


class _FailsOnce(Controller):
    def __init__(self):
        self.calls, self.fail_at = 0, 3

    def compute(self, m, x):
        self.calls += 1
        if self.calls == self.fail_at:
            raise ZeroDivisionError("once")
        return (m.theta1, 0.0, 0.0, 0.0), 0.0, None


def test_a_failed_sample_is_taken_again():
    cfg = _sampled(**{"controller.kind": "none", "control.tau_max": float("inf"),
                      "control.f_max": float("inf")})
    law = _FailsOnce()
    sim = flexarm.Simulator(cfg, controller=law)
    law.calls = 0
    sim.hold((0.5, 0.0, 0.0, 0.0), "add")
    with pytest.raises(ZeroDivisionError):
        sim.step(10)
    before = law.calls
    steps = sim.steps
    sim.step(1)                                                # the same instant, sampled again
    assert law.calls == before + 1 and sim.steps == steps + 1


def test_a_python_law_that_raises_keeps_what_was_recorded():
    class Boom(Controller):
        def compute(self, m, x):
            if m.theta1 > 1e-4:
                raise ZeroDivisionError("the law's own bug")
            return (20.0, 0.0, 0.0, 0.0), 0.0, None

    cfg = paper_config().replace(**{"controller.kind": "none", "time.record_every": 5e-4})
    sim = flexarm.Simulator(cfg, controller=Boom())
    with pytest.raises(ZeroDivisionError, match="the law's own bug") as info:
        sim.run(0.2)
    partial = info.value.partial_results
    assert isinstance(partial, flexarm.Results) and len(partial) >= 2
    assert partial.t[-1] <= sim.time and np.all(np.diff(partial.t) > 0)


def test_a_progress_that_is_not_callable_is_refused_before_running():
    sim = flexarm.Simulator(paper_config())
    with pytest.raises(TypeError, match=r"progress = 5 has the wrong type \(int\)"):
        sim.run(0.1, progress=5)
    assert sim.steps == 0


def test_measurements_do_not_call_the_law():
    class Raises(Controller):
        armed = False

        def compute(self, m, x):
            if self.armed:
                raise AssertionError("called")
            return (0.0, 0.0, 0.0, 0.0), 0.0, None

    law = Raises()
    sim = flexarm.Simulator(paper_config().replace(**{"controller.kind": "none"}), controller=law)
    law.armed = True
    m = sim.measurements()
    assert m.shape == (25,) and m[4] == -0.5                    # e1 = 0 - 0.5


@pytest.mark.parametrize("call", ["rhs", "inputs", "lyapunov", "measurements"])
def test_a_non_finite_time_is_refused(call):
    sim = flexarm.Simulator(paper_config())
    with pytest.raises(ValueError, match=r"t = nan is out of range: expected a finite time"):
        getattr(sim, call)(sim.state, float("nan"))
    with pytest.raises(TypeError, match=r"t = '1' has the wrong type"):
        getattr(sim, call)(sim.state, "1")


def test_hold_checks_its_mode_and_the_kind_of_its_inputs():
    sim = flexarm.Simulator(_config("trapezoidal", "none"))
    with pytest.raises(ValueError, match=r"mode = 'bogus' is not valid"):
        sim.hold(None, "bogus")
    with pytest.raises(ValueError, match=r"mode = None is not valid"):
        sim.hold((0, 0, 0, 0), None)
    with pytest.raises(ValueError, match=r"inputs = \['1', '2', '3', '4'\] is not valid"):
        sim.hold(["1", "2", "3", "4"])


def test_a_law_defined_only_where_the_arm_goes_builds_with_the_implicit_integrator():
    """The sparsity probe calls the law at arbitrary states; a law that raises outside its region is
    taken as depending on everything there, and the run, which stays inside, is correct."""
    class Guarded(Controller):
        def compute(self, m, x):
            if not -0.2 <= m.theta1 <= 0.8:
                raise ValueError("outside the law's domain")
            return (-600.0 * m.e1 - 350.0 * m.de1, -600.0 * m.e2 - 520.0 * m.de2, 0.0, 0.0), 0.0, None

    cfg = paper_config().replace(**{"controller.kind": "pd", "time.duration": 0.5})
    res = flexarm.Simulator(cfg, controller=Guarded()).run()
    np.testing.assert_allclose(res.theta, flexarm.Simulator(cfg).run().theta, rtol=0, atol=1e-9)


def test_a_law_released_exactly_at_an_instant_is_sampled_there():
    """Released at a sample instant, the law reads that instant's measurement at once (neither the
    stale pre-hold sample nor the continuous, unlimited law)."""
    cfg = _sampled()                                           # 2 steps per period, tau_max = 50
    sim = flexarm.Simulator(cfg)
    sim.hold((1.0, 0.0, 0.0, 0.0))
    sim.step(4)                                                # at an instant (measured while replaced)
    y4, t4 = sim.state.copy(), sim.time
    sim.release()
    sim.step(1)                                                # to step 5: between two instants
    law = flexarm.Simulator(cfg)                               # the law itself, unlimited, at step 4
    expected = law.inputs(y4, t4)
    got = sim.inputs(sim.state)
    for name, limit in (("tau1", 50.0), ("tau2", 50.0), ("f1", 5.0), ("f2", 5.0)):
        assert got[name] == max(-limit, min(limit, expected[name])), name


def test_holding_again_stops_the_forced_sample_and_the_noise_sequence_is_the_one_of_a_fresh_run():
    cfg = _sampled(**{"control.noise_angle": 1e-3, "control.seed": 3})
    a, b = flexarm.Simulator(cfg), flexarm.Simulator(cfg)
    for sim, rehold in ((a, True), (b, False)):
        sim.hold((1.0, 0.0, 0.0, 0.0))
        sim.step(3)
        if rehold:
            sim.release()
            sim.hold((1.0, 0.0, 0.0, 0.0))                     # replaced again before any step
        sim.step(20)
    np.testing.assert_array_equal(a.state, b.state)


def test_a_compiled_law_that_leaves_its_rate_alone_has_a_zero_rate():
    pytest.importorskip("numba")
    from flexarm.controllers import CompiledController

    def no_rate(m, x, p, u, dx):
        u[0] = 1.0

    cfg = _config("explicit", "none")
    limits = {flexarm.Simulator(cfg, controller=CompiledController(no_rate, state_size=2)).stability_limit()
              for _ in range(3)}
    assert len(limits) == 1
    sim = flexarm.Simulator(cfg, controller=CompiledController(no_rate, state_size=2))
    np.testing.assert_array_equal(sim.rhs(sim.state)[sim.layout["W"]], 0.0)


def test_set_state_restarts_the_backward_differences():
    cfg = _sampled(**{"control.velocity": "backward", "control.tau_max": float("inf"),
                      "control.f_max": float("inf"), "controller.kind": "pd"})
    sim = flexarm.Simulator(cfg)
    sim.step(10)
    y = sim.state.copy()
    y[0] += 0.1                                                # a jump of 0.1 rad, not a velocity
    sim.set_state(y)
    sim.step(2)                                                # the next instant
    got = sim.inputs(sim.state)["tau1"]
    # with a restarted difference the rate is 0 at that sample: tau1 = -k1 e1 - k2 * 0
    e1 = sim.state[0] - cfg.target.theta1d
    assert abs(got - (-cfg.controller.k1 * e1)) < 0.2 * abs(cfg.controller.k2 * 0.1 / 1e-3)


@pytest.mark.parametrize("impl", ["core", "twin"])
def test_a_time_the_clock_cannot_advance_from_is_refused(impl):
    """set_state(time=...) beyond 1e11 dt: a step of dt would leave the clock where it is (1e15 + 5e-4 ==
    1e15 in floating point); refused, and nothing changes."""
    from flexarm import reference

    cfg = paper_config().replace(**{"time.duration": 0.01})
    sim = flexarm.Simulator(cfg) if impl == "core" else reference.Simulator(cfg)
    y = sim.state.copy() + 1e-6
    for t in (1e15, -1e15, 5.1e7):
        with pytest.raises(ValueError, match=r"time = .* is out of range: expected \|time\| <= 1e11 time\.dt"):
            sim.set_state(y, time=t)
    assert sim.time == 0.0 and not np.array_equal(sim.state, y)   # nothing changed
    sim.set_state(y, time=4.9e7)                                      # the longest run's clock is fine
    sim.step(2)
    assert sim.time == pytest.approx(4.9e7 + 2 * cfg.time.dt, rel=0, abs=1e-8)


def test_set_state_is_a_new_start_for_a_sampled_law_and_for_the_records():
    """A state written with set_state(y, time=0) runs as a new simulator from (y, 0) would: the sampled law
    samples the new state at once (not the stale sample taken before it for one more period: about 200 N m
    off in τ1 here), and the next run records the new start first."""
    cfg = _sampled(**{"control.period": 1.5e-3, "control.tau_max": float("inf"), "control.f_max": float("inf"),
                      "time.record_every": 5e-4, "time.newton_tol": 1e-13})
    fresh = flexarm.Simulator(cfg)
    y0 = fresh.state.copy()
    sim = flexarm.Simulator(cfg)
    sim.step(3)                                                # sampled at step 3, from the moved state
    sim.set_state(y0, time=0.0)
    a, b = sim.run(0.005), fresh.run(0.005)                   # (the paper's gains sampled this slowly diverge later)
    assert len(a) == len(b) == 11
    np.testing.assert_allclose(a.t, b.t, rtol=0, atol=1e-15)
    for name in ("theta", "tip", "tau", "f", "W"):  # (Newton's iterates differ: sim's Jacobian is older)
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=1e-9, atol=1e-12)
    again = sim.run(0.001)                                     # a resumed run does not record its start again
    assert len(again) == 2 and again.t[0] > a.t[-1]


@pytest.mark.parametrize("impl", ["core", "twin"])
def test_step_counts_are_whole_numbers(impl):
    cfg = paper_config()
    sim = flexarm.Simulator(cfg) if impl == "core" else flexarm.reference.Simulator(cfg)
    for bad, error, words in ((1.5, TypeError, "n = 1.5 has the wrong type (float)"),
                              ("3", TypeError, "n = '3' has the wrong type (str)"),
                              (True, TypeError, "(bool)"), (-1, ValueError, "n = -1 is out of range"),
                              (2 ** 70, ValueError, "expected 0 <= n <= 1e11")):
        with pytest.raises(error, match=words.replace("(", r"\(").replace(")", r"\)")):
            sim.step(bad)
    assert sim.steps == 0
    sim.step(np.int64(2))
    assert sim.steps == 2


def test_after_set_state_the_control_instants_count_from_the_new_start():
    """A simulator continued after set_state(y) and a new one set to (y, t) sample at the same instants:
    the period counts from the new start, not from the step count before it."""
    cfg = paper_config().replace(**{"controller.kind": "pd", "controller.k1": 20.0, "controller.k2": 5.0,
                                    "controller.k3": 20.0, "controller.k4": 5.0, "time.duration": 0.05,
                                    "time.record": ["inputs", "theta"], "time.record_every": 1e-3,
                                    "control.period": 4e-3})
    sim = flexarm.Simulator(cfg)
    sim.run(0.006)                                             # 12 steps: 1.5 periods
    y = sim.state.copy()
    y[0] += 0.05
    sim.set_state(y)
    fresh = flexarm.Simulator(cfg)
    fresh.set_state(y, time=0.006)
    a, b = sim.run(0.012), fresh.run(0.012)
    np.testing.assert_allclose(a.tau, b.tau, rtol=1e-12, atol=1e-12)
    changes = np.flatnonzero(np.diff(a.tau[:, 0]) != 0) + 1   # the samples after the first, every 4 records
    assert list(a.t[changes]) == pytest.approx([0.010, 0.014, 0.018])
