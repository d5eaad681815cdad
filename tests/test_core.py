"""The compiled core through its binding: contract, errors, stability limit, recording."""
import _thread
import gc
import threading
import time

import numpy as np
import pytest

import flexarm
from flexarm import _core
from flexarm.config import paper_config, comparison_config
from flexarm.controllers import Controller


def test_core_field_list_matches_python_schema():
    """One field list: the C++ config and the Python schema name the same fields, in the same order (that of
    every file either writes), with the same defaults; for every plant."""
    for kind in _core.PLANTS:
        ours = flexarm.Config.from_dict({"plant": {"kind": kind}}).to_dict()
        theirs = _core.validate_config({"plant": {"kind": kind}})
        assert [(s, list(f)) for s, f in theirs.items()] == [(s, list(f)) for s, f in ours.items()], kind
    core = _core.default_config()
    py = paper_config().to_dict()
    assert core.keys() == py.keys()
    for section in py:
        assert core[section].keys() == py[section].keys(), section
        for key, value in py[section].items():
            if isinstance(value, (str, dict)) or (isinstance(value, list) and value and isinstance(value[0], str)):
                assert core[section][key] == value, (section, key)
            else:
                np.testing.assert_array_equal(np.asarray(core[section][key], float), np.asarray(value, float))
    assert _core.comparison_config() == _core.validate_config(comparison_config().to_dict())
    assert _core.PLANTS["two_link"]["cases"] == {"comparison": _core.comparison_config()}
    assert _core.PLANTS["single_link"]["cases"] == {}


def test_core_validates_on_its_own():
    with pytest.raises(ValueError, match=r"plant\.L1 = -1"):
        _core.Simulator({"plant": {"L1": -1.0}})
    with pytest.raises(ValueError, match=r"unknown configuration key 'plant\.EI3'"):
        _core.Simulator({"plant": {"EI3": 1.0}})
    # an unknown key or section names the plant and lists what it has
    with pytest.raises(ValueError, match=r"'plant\.L1' for plant\.kind = 'single_link': expected one of kind, L, EI"):
        _core.validate_config({"plant": {"kind": "single_link", "L1": 1.0}})
    with pytest.raises(ValueError, match=r"'controller\.kp' for plant\.kind = 'two_link': expected one of kind, k1"):
        _core.validate_config({"controller": {"kp": 1.0}})
    with pytest.raises(ValueError, match=r"section 'plnt': expected one of plant, target, controller, grid"):
        _core.validate_config({"plnt": {}})
    with pytest.raises(ValueError, match=r"time\.record_every"):
        _core.Simulator({"time": {"record_every": 7.5e-4}})
    with pytest.raises(ValueError, match=r"controller\.centers"):
        _core.Simulator({"controller": {"centers": [[1.0, 2.0]] * 6}})


def test_state_views_share_memory_and_keep_owner_alive():
    sim = flexarm.Simulator(paper_config())
    state = sim.state
    assert np.shares_memory(state, sim.theta) and np.shares_memory(state, sim.u2) and np.shares_memory(state, sim.W)
    np.testing.assert_array_equal(sim.W, paper_config().controller.W0)
    sim.theta[1] = 0.25
    assert state[1] == 0.25
    assert sim.inputs(sim.state)["a"] == pytest.approx(0.2 * 0.8 * np.sin(0.25) ** 2 + 0.65 + 2 * np.sin(0.25) ** 2)
    orphan = flexarm.Simulator(paper_config()).state
    gc.collect()
    assert orphan.shape == (58,) and orphan[-1] == 0.05  # owner kept alive by the view
    sim.step(3)
    assert state[0] != 0.0  # the same memory is advanced in place


def test_layout_and_sizes():
    sim = flexarm.Simulator(paper_config())
    assert sim.n_state == 2 * (2 + 10 + 13) + 2 + 6
    rot = flexarm.Simulator(paper_config().replace(**{"plant.tip_moment": "rotary", "controller.kind": "pd"}))
    assert rot.n_state == 2 * (2 + 10 + 13 + 2) + 2
    assert rot.W.size == 0 and "psi" in rot.layout


@pytest.mark.parametrize("factory, expected", [(paper_config, 4.29e-4), (comparison_config, 1.44e-4)])
def test_explicit_stability_limits_of_both_paper_cases(factory, expected):
    """docs/model.md §6: nominal ≈ 4.29e-4 s (beam-limited), comparison ≈ 1.44e-4 s (k4-limited)."""
    limit = flexarm.Simulator(factory()).stability_limit()
    assert limit == pytest.approx(expected, rel=5e-3)


def test_comparison_limit_is_the_joint2_rate():
    cfg = comparison_config()
    p, c = cfg.plant, cfg.controller
    rate = c.k4 * (p.Jt1 + p.Jm2) / (p.Jt1 * p.Jm2)
    assert flexarm.Simulator(cfg).stability_limit() == pytest.approx(2.0 / rate, rel=2e-3)


def test_explicit_limit_scales_with_h_squared():
    coarse = flexarm.Simulator(paper_config().replace(**{"grid.dx": 0.08, "plant.L2": 0.8})).stability_limit()
    fine = flexarm.Simulator(paper_config().replace(**{"grid.dx": 0.04})).stability_limit()
    cfg_c, cfg_f = paper_config().replace(**{"grid.dx": 0.08}), paper_config().replace(**{"grid.dx": 0.04})
    hc, hf = min(cfg_c.h1, cfg_c.h2), min(cfg_f.h1, cfg_f.h2)
    assert fine / coarse == pytest.approx((hf / hc) ** 2, rel=0.1)


def test_explicit_limit_on_a_fine_grid_is_not_fooled_by_round_off():
    """On fine grids M(dt) is far from normal and its many unit-modulus eigenvalues carry round-off;
    the limit must still follow the h^2 law of the beam (4.29e-4 s at h2 = 0.0615 m)."""
    cfg = paper_config().replace(**{"grid.dx": 0.012})
    limit = flexarm.Simulator(cfg).stability_limit()
    assert limit == pytest.approx(4.293e-4 * (cfg.h2 / paper_config().h2) ** 2, rel=0.05)


def _rotary_pd():  # an unstable linearisation (growth rate 2.44 1/s): the growth-relative test
    return paper_config().replace(**{"plant.tip_moment": "rotary", "controller.kind": "pd"})


@pytest.mark.parametrize("factory", [paper_config, comparison_config, _rotary_pd])
def test_the_step_check_at_construction_agrees_with_the_limit(factory):
    """Construction tests time.dt itself (one eigenvalue problem); the bisected limit separates the
    steps it accepts from those it refuses, and is computed only to word the refusal."""
    cfg = factory()
    limit = flexarm.Simulator(cfg).stability_limit()

    def explicit(dt):
        return cfg.replace(**{"time.integrator": "explicit", "time.dt": dt, "time.record_every": dt})

    assert flexarm.Simulator(explicit(0.999 * limit)).stability_limit() == pytest.approx(limit, rel=1e-12)
    with pytest.raises(ValueError, match=rf"above the explicit scheme's stability limit {limit:.4g} s"):
        flexarm.Simulator(explicit(1.001 * limit))


def test_the_step_test_is_done_once_per_configuration():
    """A configuration found stable is not tested again: its key is every field but the time section's
    other than dt and the integrator. A new dt, a new gain or a law given from outside are tested."""
    cfg = paper_config().replace(**{"time.integrator": "explicit", "time.dt": 3.9e-4, "time.record_every": 3.9e-3,
                                    "controller.k6": 8.123})  # a configuration no other test builds

    def hits():
        return _core.step_test_cache()["hits"]

    before = hits()
    flexarm.Simulator(cfg)
    assert hits() == before  # tested
    flexarm.Simulator(cfg.replace(**{"time.duration": 2.0, "time.record_every": 7.8e-3}))
    assert hits() == before + 1  # the run's length and records do not matter
    flexarm.Simulator(cfg.replace(**{"controller.k6": 8.124}))
    assert hits() == before + 1  # a new gain is tested
    with pytest.raises(ValueError, match="above the explicit scheme's stability limit"):
        flexarm.Simulator(cfg.replace(**{"time.dt": 4.4e-4, "time.record_every": 4.4e-3}))  # a new dt too
    with pytest.raises(ValueError, match="above the explicit scheme's stability limit"):
        flexarm.Simulator(cfg.replace(**{"time.dt": 4.4e-4, "time.record_every": 4.4e-3}))  # refusals are not kept
    assert hits() == before + 1
    flexarm.Simulator(cfg, controller=flexarm.controllers.PythonRBFController(cfg))
    assert hits() == before + 1  # a law from outside is not in the key: always tested


def test_paper_dt_refused_by_explicit_scheme_with_the_limit_in_the_message():
    cfg = paper_config().replace(**{"time.integrator": "explicit"})  # dt = 5e-4, the paper's
    with pytest.raises(ValueError, match=r"time\.dt = 0\.0005 s is above the explicit scheme's stability limit 0\.000429"):
        flexarm.Simulator(cfg)


def test_explicit_just_below_the_limit_runs_and_just_above_blows_up():
    limit = flexarm.Simulator(paper_config()).stability_limit()
    below = paper_config().replace(**{"time.integrator": "explicit", "time.dt": 0.98 * limit,
                                      "time.duration": 400 * limit, "time.record_every": 0.98 * limit})
    res = flexarm.Simulator(below).run()
    assert np.all(np.isfinite(res.u2)) and np.abs(res.tip).max() < 0.5
    above = below.replace(**{"time.dt": 1.05 * limit, "time.record_every": 1.05 * limit})
    sim = flexarm.Simulator(above, check_stability=False)
    with pytest.raises(flexarm.NumericalInstabilityError) as info:
        sim.run(2.0)
    err = info.value
    assert 0 < err.time < 2.0 and err.step > 0
    assert err.component.startswith(("u", "du", "theta", "dtheta")), err.component
    assert "at t = " in str(err) and err.component in str(err)
    partial = err.partial_results
    assert isinstance(partial, flexarm.Results) and 0 < len(partial) <= err.step + 1
    assert np.all(np.isfinite(partial.theta))


def test_run_records_on_the_stride_and_continues():
    cfg = paper_config().replace(**{"time.duration": 0.1, "time.record_every": 0.01})
    sim = flexarm.Simulator(cfg)
    first = sim.run()
    np.testing.assert_allclose(first.t, np.arange(11) * 0.01, atol=1e-12)
    second = sim.run(0.05)
    np.testing.assert_allclose(second.t, 0.1 + np.arange(1, 6) * 0.01, atol=1e-12)
    assert sim.steps == 300 and sim.time == pytest.approx(0.15)
    assert first.u1.shape == (11, 11) and first.u2.shape == (11, 14) and first.W.shape == (11, 6)
    np.testing.assert_array_equal(first.u1[:, 0], 0.0)
    np.testing.assert_array_equal(first.tip[:, 1], first.u2[:, -1])
    assert first.V[0] == pytest.approx(0.5 * 600 * 0.5 ** 2 + 0.5 * 600 * 1.0 ** 2)  # 375 J


def test_gil_is_released_during_run():
    sim = flexarm.Simulator(paper_config().replace(**{"time.duration": 10.0}))
    done = threading.Event()
    counter = 0

    def work():
        sim.run()
        done.set()

    thread = threading.Thread(target=work)
    thread.start()
    while not done.is_set():
        counter += 1
    thread.join()
    assert counter > 10000, counter  # the main thread kept running Python while the core ran


def test_ctrl_c_interrupts_a_long_run_and_leaves_the_simulator_usable(sigint_handled):
    sim = flexarm.Simulator(paper_config().replace(**{"time.duration": 600.0}))
    timer = threading.Timer(0.3, _thread.interrupt_main)
    timer.start()
    with pytest.raises(KeyboardInterrupt):
        sim.run()
    timer.join()
    assert 0 < sim.time < 600.0
    steps = sim.steps
    sim.step(10)
    assert sim.steps == steps + 10 and np.all(np.isfinite(sim.state))


def test_a_progress_callback_that_writes_the_state_is_seen_by_the_next_step():
    """The hooks run Python between steps; what they write is the state the next step starts from, even
    on a record step (whose evaluation of F the explicit step otherwise reuses): the run equals the
    same kicks replayed between step() calls."""
    dt, n = 2e-4, 1_000_000  # the first poll comes after 0.05 s of wall time: < 50 ns per step is out of reach
    cfg = paper_config().replace(**{"time.integrator": "explicit", "time.dt": dt, "time.record_every": 64 * dt,
                                    "time.duration": n * dt})
    sim = flexarm.Simulator(cfg)
    rate = sim.layout["dtheta"].start + 1
    kicks = []

    def progress(fraction):
        if 0 < fraction < 1 and len(kicks) < 5:
            kicks.append(round(fraction * n))  # the steps done: polls fall on every 64th step
            sim.state[rate] += 0.05
            time.sleep(0.06)  # past poll_seconds: the next poll kicks again

    sim.run(progress=progress)
    assert len(kicks) == 5 and all(k % 64 == 0 for k in kicks)
    replay = flexarm.Simulator(cfg)
    for k in kicks:
        replay.step(k - replay.steps)
        replay.state[rate] += 0.05
    replay.step(n - replay.steps)
    np.testing.assert_allclose(sim.state, replay.state, rtol=1e-12, atol=1e-14)


def test_progress_callback_and_its_errors():
    seen = []
    flexarm.Simulator(paper_config().replace(**{"time.duration": 2.0})).run(progress=seen.append)
    assert seen and seen[-1] == 1.0 and all(0 <= f <= 1 for f in seen)

    def bad(_):
        raise RuntimeError("stop here")

    with pytest.raises(RuntimeError, match="stop here"):
        flexarm.Simulator(paper_config().replace(**{"time.duration": 30.0})).run(progress=bad)


def test_state_size_checked():
    sim = flexarm.Simulator(paper_config())
    with pytest.raises(ValueError, match="58 entries"):
        sim.rhs(np.zeros(5))


class _Held(Controller):
    """Constant inputs and no controller state: the border has no zero columns at its end."""

    def compute(self, m, x):
        return (5.0, -3.0, 1.0, -2.0), 0.0, None


@pytest.mark.parametrize("overrides, controller", [
    ({}, None),                                                       # rbf: 8 controller states
    ({"controller.kind": "boundary"}, None),
    ({"plant.tip_moment": "rotary", "controller.kind": "pd"}, None),
    ({"controller.kind": "none", "grid.dx": 0.03}, None),
    ({}, _Held()),
    ({"time.integrator": "radau", "time.rtol": 1e-6, "time.atol": 1e-8}, None),  # the complex bordered LU too
])
def test_structured_solver_matches_the_general_sparse_lu(overrides, controller):
    """The bordered banded LU (band, border, Schur complement, zero border columns skipped) solves the
    same Newton systems as Eigen's SparseLU and a dense LU: whole runs agree to round-off."""
    cfg = paper_config().replace(**{"time.duration": 0.3, "time.record_every": 0.01, **overrides})
    a = flexarm.Simulator(cfg, controller=controller, solver="bordered").run()
    for other in ("sparselu", "dense"):
        b = flexarm.Simulator(cfg, controller=controller, solver=other).run()
        for name in ("theta", "tip", "u2", "tau", "f"):
            x, y = getattr(a, name), getattr(b, name)
            assert np.all(np.isfinite(x))
            np.testing.assert_allclose(x, y, rtol=0, atol=1e-9 * (1 + np.abs(y).max()), err_msg=f"{other}: {name}")
        assert a.diagnostics["newton_iterations"] == pytest.approx(b.diagnostics["newton_iterations"], rel=0.02)


@pytest.mark.parametrize("overrides", [
    {"controller.kind": "classical"},                                 # free tip
    {"plant.Jt": 0.01, "plant.kv": 2e-3, "controller.kind": "adaptive"},  # rotary tip, damping, a law state
    {"plant.Jt": 0.01, "controller.kind": "classical", "time.integrator": "radau", "time.rtol": 1e-6,
     "time.atol": 1e-8},                                              # the complex bordered LU
])
def test_structured_solver_matches_the_general_sparse_lu_on_the_single_link(overrides):
    """The single link's band order (hub, then the link's nodes, then its border) solves the same Newton
    systems with the bordered banded LU as with SparseLU and a dense LU: whole runs agree to round-off."""
    cfg = flexarm.Config.from_dict({"plant": {"kind": "single_link"}, "target": {"theta_d": 1.0}}).replace(
        **{"time.duration": 0.3, "time.record_every": 0.01, **overrides})
    a = flexarm.Simulator(cfg, solver="bordered").run()
    for other in ("sparselu", "dense"):
        b = flexarm.Simulator(cfg, solver=other).run()
        for name in ("theta", "tip", "w", "tau", "f"):
            x, y = getattr(a, name), getattr(b, name)
            assert np.all(np.isfinite(x)) and np.abs(y).max() > 0
            np.testing.assert_allclose(x, y, rtol=0, atol=1e-9 * (1 + np.abs(y).max()), err_msg=f"{other}: {name}")
        assert a.diagnostics["newton_iterations"] == pytest.approx(b.diagnostics["newton_iterations"], rel=0.02)


def test_unknown_solver_is_refused_with_the_choices():
    with pytest.raises(ValueError, match=r"solver = 'lapack' is not valid: expected 'bordered', 'sparselu' or 'dense'"):
        flexarm.Simulator(paper_config(), solver="lapack")


class _BadAfter(Controller):
    """Held inputs that turn bad once theta1 passes a threshold (a controller bug)."""

    def __init__(self, bad_value):
        self.bad_value = bad_value

    def compute(self, m, x):
        bad = m.theta1 > 1e-5
        return ((self.bad_value if bad else 5.0), -3.0, 1.0, -2.0), 0.0, None


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")])
def test_a_non_finite_controller_output_is_named_at_the_step_start(bad):
    """A law returning NaN or inf is its own failure, not the solver's: the error names the output."""
    sim = flexarm.Simulator(paper_config(), controller=_BadAfter(bad))
    with pytest.raises(flexarm.NumericalInstabilityError, match=r"returned tau1 = (nan|inf|-inf)") as info:
        sim.run(0.05)
    assert info.value.component == "controller.tau1"
    assert info.value.step >= 1 and info.value.time == pytest.approx(info.value.step * 5e-4)
    assert info.value.partial_results is not None and info.value.partial_results.t[-1] <= info.value.time


def test_an_overflowing_right_hand_side_is_a_newton_failure_at_the_step_start():
    """std::max drops a NaN: a finite torque so large that the accelerations overflow makes the Newton
    corrections non-finite; the iteration must see that and report it at the step's start, after the
    fresh-Jacobian retry, as the NumPy twin's max would."""
    sim = flexarm.Simulator(paper_config(), controller=_BadAfter(1e308))
    with pytest.raises(flexarm.NumericalInstabilityError, match="Newton iteration") as info:
        sim.run(0.05)
    assert info.value.component == "newton"
    assert info.value.step >= 1 and info.value.time == pytest.approx(info.value.step * 5e-4)
