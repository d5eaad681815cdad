"""The accuracy guard (flexarm.accuracy): a fixed time.dt that leaves one of the closed loop's lowest
modes clearly unresolved gets an AccuracyWarning at the simulator's first run or step, with the same
numbers as `flexarm check`'s table: the modes of flexarm.analysis.modes and the schemes' exact frequency
errors, (2/dt) atan(ω dt/2) (trapezoidal, slower) and (2/dt) asin(ω dt/2) (explicit, faster) against ω."""
from __future__ import annotations

import re
import warnings

import numpy as np
import pytest

import flexarm
from flexarm import accuracy
from flexarm.analysis import modes
from flexarm.config_sections import ERROR_CONTROLLED


def built(cfg, **kwargs):
    """The AccuracyWarnings of building a Simulator of cfg and taking a step (the once-per-configuration
    memory cleared)."""
    accuracy._checked.clear()
    accuracy._warned.clear()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        flexarm.Simulator(cfg, **kwargs).step(1)
    return [w for w in caught if issubclass(w.category, flexarm.AccuracyWarning)]


def exact(integrator, wdt):
    return (2 * np.arctan(wdt / 2) if integrator == "trapezoidal" else 2 * np.arcsin(wdt / 2)) / wdt - 1


@pytest.mark.parametrize("integrator, dt", [("trapezoidal", 0.005), ("trapezoidal", 0.02), ("explicit", 4e-4)])
def test_a_coarse_fixed_step_warns_with_the_modes_numbers(integrator, dt):
    cfg = flexarm.paper_config().replace(**{"time.integrator": integrator, "time.dt": dt, "time.record_every": 0.04})
    if integrator == "explicit":  # the explicit scheme is stable only on a coarse grid at this dt
        cfg = cfg.replace(**{"grid.dx": 0.12})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", flexarm.AccuracyWarning)  # modes() builds a simulator of cfg too
        omega = modes(cfg).omega[:accuracy.MODES]
    errors = exact(integrator, omega * dt)
    caught = built(cfg)
    if np.abs(errors).max() <= accuracy.RUN_WARNING:  # `flexarm run` warns from 1 %, a Simulator from 10 %
        assert not caught
        return
    assert len(caught) == 1
    text = str(caught[0].message)
    worst = int(np.argmax(np.abs(errors)))
    assert f"time.dt = {dt:g} s resolves mode {worst + 1} ({omega[worst]:.4g} rad/s)" in text
    assert f"is {100 * abs(errors[worst]):.3g} % {'low' if errors[worst] < 0 else 'high'}" in text
    dt_ok = float(re.search(r"time.dt <= ([0-9.e-]+) s", text).group(1))
    assert abs(exact(integrator, omega[worst] * dt_ok)) <= accuracy.ACCURACY_WARNING  # the suggestion is a bound
    assert abs(exact(integrator, omega[worst] * dt_ok)) > 0.8 * accuracy.ACCURACY_WARNING  # and not a loose one
    assert caught[0].filename == __file__  # points at the line that ran the simulator


def test_the_trapezoidal_coarse_step_does_warn():
    """dt = 0.02 s: the fourth mode (176 rad/s) 40 % too slow; dt = 0.005 s: 5.8 %, which `flexarm run`
    reports (above 1 %) and a Simulator does not (below 10 %)."""
    caught = built(flexarm.paper_config().replace(**{"time.dt": 0.02, "time.record_every": 0.02}))
    assert len(caught) == 1 and "resolves mode 4" in str(caught[0].message)
    assert not built(flexarm.paper_config().replace(**{"time.dt": 0.005, "time.record_every": 0.005}))


def test_no_warning_where_the_step_resolves_the_modes_or_the_error_is_controlled():
    assert not built(flexarm.paper_config())  # the paper's dt = 5e-4 s: 0.06 % on the fourth mode
    coarse = {"time.dt": 0.005, "time.record_every": 0.005}
    for integrator in ERROR_CONTROLLED:
        assert not built(flexarm.paper_config().replace(**{**coarse, "time.integrator": integrator}))
    single = flexarm.paper_config().replace(**{"plant.kind": "single_link"})
    assert not built(single)
    assert built(single.replace(**{"time.dt": 0.05, "time.record_every": 0.05}))


def test_a_law_of_ones_own_is_not_linearised_at_construction():
    from flexarm.controllers import PythonRBFController

    cfg = flexarm.paper_config().replace(**{"time.dt": 0.02, "time.record_every": 0.02})
    assert not built(cfg, controller=PythonRBFController(cfg))


def test_what_does_not_run_the_law_s_loop_does_not_warn():
    """linearize and modes take no step; inputs held in "replace" mode are not the law's loop; a law
    that fails at the target state leaves the report to the run."""
    from flexarm.analysis import linearize

    cfg = flexarm.paper_config().replace(**{"time.dt": 0.02, "time.record_every": 0.02, "grid.dx": 0.1})
    accuracy._checked.clear()
    accuracy._warned.clear()
    with warnings.catch_warnings():
        warnings.simplefilter("error", flexarm.AccuracyWarning)
        linearize(cfg)
        modes(cfg)
        sim = flexarm.Simulator(cfg)
        sim.hold([0.0, 0.0, 0.0, 0.0], "replace")
        sim.step(1)
        bad = flexarm.paper_config().replace(**{"grid.dx": 0.1, "controller.kind": "linear", "linear.measurements": ["e1"],
                                                "linear.D": [[1e300], [0.0], [0.0], [0.0]], "linear.m_op": [-1e10]})
        with pytest.raises(flexarm.NumericalInstabilityError):
            flexarm.Simulator(bad).run()


def test_a_payload_schedule_is_judged_at_each_payload():
    """A payload dropped to 0.1 kg at 0.6 s raises the fourth mode to 347 rad/s, which dt = 6 ms leaves
    23 % slow for the rest of the run: the guard linearises at each payload of the schedule."""
    cfg = flexarm.paper_config().replace(**{"time.dt": 0.006, "time.record_every": 0.006})
    assert not built(cfg)
    caught = built(cfg.replace(**{"plant.mt_schedule": [[0.6, 0.1]]}))
    assert len(caught) == 1 and "resolves mode 4 (346.8 rad/s)" in str(caught[0].message)


def test_once_per_configuration_and_escalatable():
    cfg = flexarm.paper_config().replace(**{"time.dt": 0.02, "time.record_every": 0.02})
    assert built(cfg)
    assert accuracy._checked[(cfg, accuracy.RUN_WARNING)]  # remembered: no second linearisation
    with warnings.catch_warnings(record=True) as again:   # warned once per configuration and process
        warnings.simplefilter("always")
        flexarm.Simulator(cfg).step(1)
    assert not [w for w in again if issubclass(w.category, flexarm.AccuracyWarning)]
    accuracy._warned.clear()
    with warnings.catch_warnings():
        warnings.simplefilter("error", flexarm.AccuracyWarning)
        with pytest.raises(flexarm.AccuracyWarning, match="time.dt = 0.02 s"):
            flexarm.Simulator(cfg).run()


def test_the_verdict_is_the_configuration_s_not_a_simulator_s_state():
    """The guard linearises a fresh simulator of the configuration: a run from a changed state (the
    weights at 50) neither raises nor hides its verdict, whichever simulator runs first."""
    cfg = flexarm.paper_config().replace(**{"grid.dx": 0.1, "time.dt": 0.004, "time.record_every": 0.004,
                                            "time.duration": 0.02})
    accuracy._checked.clear()
    accuracy._warned.clear()
    sim = flexarm.Simulator(cfg)
    y = sim.state.copy()
    y[sim.layout["W"]] = 50.0
    sim.set_state(y)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sim.step(1)
    assert not [w for w in caught if issubclass(w.category, flexarm.AccuracyWarning)]
    assert accuracy.verdict(cfg, accuracy.RUN_WARNING) == ""


def test_a_batch_warns_in_the_caller_s_thread_at_the_caller_s_line():
    cfg = flexarm.paper_config().replace(**{"grid.dx": 0.1, "time.dt": 0.02, "time.record_every": 0.02,
                                            "time.duration": 0.1})
    accuracy._checked.clear()
    accuracy._warned.clear()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        flexarm.run_batch([cfg, cfg], workers=2, record="summary")
    mine = [w for w in caught if issubclass(w.category, flexarm.AccuracyWarning)]
    assert len(mine) == 1 and mine[0].filename == __file__


def test_every_payload_of_a_schedule_is_judged_with_the_quintic_too():
    """A light payload (1 g) from 0.06 s raises mode 4 to 337 rad/s: `flexarm check`'s and `run`'s verdict
    (1 %) and the Simulator's (10 %) judge it, also when the change comes before a quintic's ramp ends."""
    base = flexarm.paper_config().replace(**{"grid.dx": 0.1, "time.dt": 0.004, "time.record_every": 0.004,
                                             "time.duration": 0.08})
    light = base.replace(**{"plant.mt_schedule": [[0.06, 0.001]]})
    assert "mode 4 (169.1 rad/s)" in accuracy.verdict(base)
    assert "mode 4 (337.2 rad/s)" in accuracy.verdict(light) and "mode 4 (337.2 rad/s)" in accuracy.verdict(
        light, accuracy.RUN_WARNING)
    quintic = base.replace(**{"target.profile": "quintic", "target.ramp_time": 1.0, "time.duration": 1.5,
                              "plant.mt_schedule": [[0.2, 0.001], [0.4, 2.0]]})
    assert "337.2 rad/s" in accuracy.verdict(quintic, accuracy.RUN_WARNING)


def test_the_suggested_step_bounds_the_fastest_unresolved_mode():
    """Modes 3 and 4 both beyond the explicit scheme's reach (no bounded error): the suggestion is for
    the faster one, so that it resolves both."""
    text = accuracy.warning_text("explicit", 0.02, [2.45, 5.07, 107.1, 175.8], accuracy.RUN_WARNING)
    assert "mode 4 (175.8 rad/s)" in text and "unbounded" in text
    dt_ok = float(re.search(r"time.dt <= ([0-9.e-]+) s", text).group(1))
    assert abs(exact("explicit", 175.8 * dt_ok)) <= accuracy.ACCURACY_WARNING


def test_a_loop_that_cannot_be_linearised_gives_no_eigenvalues():
    """A law whose output overflows at the target: the core's eigenvalues are NaN (no exception), and the
    guard says nothing; the run itself reports the law."""
    bad = flexarm.paper_config().replace(**{"grid.dx": 0.1, "controller.kind": "linear", "linear.measurements": ["e1"],
                                            "linear.D": [[1e300], [0.0], [0.0], [0.0]], "linear.m_op": [-1e10]})
    sim = flexarm.Simulator(bad)
    assert np.all(np.isnan(sim._core.eigenvalues(sim.state, 0.0)))
    assert accuracy.verdict(bad) == ""


@pytest.mark.parametrize("integrator", ["trapezoidal", "explicit"])
def test_the_suggested_step_is_a_bound_at_every_frequency(integrator):
    """The suggestion solves |ε| = 1 % exactly and rounds down: at the suggested step the mode is within
    1 % and not far within it (the small-step form alone would be 2.8 % past it for the explicit scheme)."""
    for omega in np.geomspace(1.0, 1e5, 97):
        dt_ok = accuracy._down(accuracy.resolving_step(integrator, omega))
        err = abs(exact(integrator, omega * dt_ok))
        assert err <= accuracy.ACCURACY_WARNING and err > 0.75 * accuracy.ACCURACY_WARNING, (omega, dt_ok, err)
        text = accuracy.warning_text(integrator, 10 * dt_ok, [omega] * 4, 0.0)
        assert f"time.dt <= {dt_ok:.2g} s" in text
