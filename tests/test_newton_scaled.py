"""time.newton = "scaled": the trapezoidal rule's Newton iteration stopped at a share of each component's
own local error estimate (docs/model.md §6).

The checks: what the looser stop changes is a small share of the discretisation error (the change of
halving dt), on the nominal arm and with stiff gains (1e5), where a loose constant tolerance would not
be; it saves Newton iterations; the NumPy twin takes the same decisions; the history restarts where F
changes from outside (a payload change, sampled control); the field's values.
"""
from __future__ import annotations

import numpy as np
import pytest

import flexarm
from flexarm.config import paper_config
from flexarm.reference import Simulator as TwinSimulator


def run(cfg, dt, newton):
    sim = flexarm.Simulator(cfg.replace(**{"time.dt": dt, "time.newton": newton}))
    res = sim.run()
    return np.hstack([res.theta, res.tip]), sim.newton_stats()


def base(**fields):
    return paper_config().replace(**{"time.duration": 3.0, "time.record_every": 0.01, **fields})


@pytest.mark.parametrize("gains", [None, 1e5], ids=["nominal", "stiff"])
def test_the_scaled_stop_changes_a_small_share_of_the_discretisation_error(gains):
    """Measured (3 s): nominal, change 6.5e-9 against 7.4e-6 for halving dt (0.09 %), 20 % fewer
    iterations; stiff gains (k2 = k4 = k5 = k6 = 1e5), 9.4e-11 against 5.6e-9 (1.7 %), 28 % fewer."""
    stiff = {} if gains is None else {f"controller.k{i}": gains for i in (2, 4, 5, 6)}
    cfg = base(**stiff)
    fixed, st_fixed = run(cfg, 5e-4, "fixed")
    scaled, st_scaled = run(cfg, 5e-4, "scaled")
    halved, _ = run(cfg, 2.5e-4, "fixed")
    change, discretisation = np.abs(scaled - fixed).max(), np.abs(halved - fixed).max()
    assert change <= 0.05 * discretisation, (change, discretisation)
    assert st_scaled["newton_iterations"] <= 0.9 * st_fixed["newton_iterations"]


def test_a_loose_constant_tolerance_is_what_the_scaled_stop_avoids():
    """With stiff gains a constant newton_tol loose enough to save iterations (1e-5: 44 % fewer) moves
    the result by 1.2e-8, twice the discretisation error (5.6e-9); the scaled stop by 9.4e-11."""
    cfg = base(**{f"controller.k{i}": 1e5 for i in (2, 4, 5, 6)})
    fixed, _ = run(cfg, 5e-4, "fixed")
    halved, _ = run(cfg, 2.5e-4, "fixed")
    loose, _ = run(cfg.replace(**{"time.newton_tol": 1e-5}), 5e-4, "fixed")
    scaled, _ = run(cfg, 5e-4, "scaled")
    discretisation = np.abs(halved - fixed).max()
    assert np.abs(loose - fixed).max() > discretisation
    assert np.abs(scaled - fixed).max() < 0.05 * discretisation


@pytest.mark.parametrize("fields", [{}, {"plant.mt_schedule": [[0.3, 0.3]]},
                                    {"disturbance.f2_kind": "step", "disturbance.f2_amplitude": 0.5,
                                     "disturbance.f2_time": 0.2}], ids=["plain", "payload", "jump"])
def test_the_twin_takes_the_same_decisions(fields):
    cfg = base(**{"time.newton": "scaled", "time.duration": 1.5, **fields})
    core = flexarm.Simulator(cfg)
    twin = TwinSimulator(cfg)
    a, b = core.run(), twin.run()
    for name, tol in (("theta", 1e-8), ("tip", 1e-8), ("tau", 1e-6), ("f", 1e-6)):  # (the inputs read 3rd derivatives)
        ref = np.asarray(getattr(b, name))
        assert np.max(np.abs(np.asarray(getattr(a, name)) - ref)) <= tol * max(1.0, np.max(np.abs(ref))), name
    # (the core factorises A, the twin inverts it: a stop decision at the margin may fall differently,
    # which moves the result by a share of the local error, far below the whole runs' parity of 1e-7);
    # the twin does stop early as the core does: its iterations fall with them, to within a few
    fixed = TwinSimulator(cfg.replace(**{"time.newton": "fixed"})).run().diagnostics["newton_iterations"]
    core_it, twin_it = a.diagnostics["newton_iterations"], b.diagnostics["newton_iterations"]
    assert abs(core_it - twin_it) <= 0.01 * core_it + 5 and twin_it < fixed, (core_it, twin_it, fixed)


def test_the_history_restarts_where_f_changes_from_outside():
    """F changed from outside (a new held sample, a payload change) starts the F history afresh: the
    fixed test holds for the next two steps.  Sampled at every step, the scaled stop never applies and
    the run is the fixed one bit for bit; with a payload change it stays within a small share of the
    error."""
    cfg = base(**{"control.period": 5e-4, "time.duration": 0.5})
    (fixed, st_f), (scaled, st_s) = run(cfg, 5e-4, "fixed"), run(cfg, 5e-4, "scaled")
    assert np.array_equal(fixed, scaled) and st_f["newton_iterations"] == st_s["newton_iterations"]
    cfg = base(**{"plant.mt_schedule": [[1.5, 0.2]]})
    fixed, _ = run(cfg, 5e-4, "fixed")
    scaled, _ = run(cfg, 5e-4, "scaled")
    halved, _ = run(cfg, 2.5e-4, "fixed")
    assert np.abs(scaled - fixed).max() <= 0.05 * np.abs(halved - fixed).max()


def test_the_twin_s_share_is_the_core_s():
    from flexarm import _core
    from flexarm.plants.two_link.model import SCALED_NEWTON

    assert SCALED_NEWTON == _core.SCALED_NEWTON == 0.1


def test_the_field_is_checked():
    with pytest.raises(flexarm.ConfigError, match="time.newton") as err:
        paper_config().replace(**{"time.newton": "loose"})
    assert "fixed" in str(err.value) and "scaled" in str(err.value) and "loose" in str(err.value)
    assert paper_config().time.newton == "fixed"  # the paper case's numbers stay those of the fixed test


def test_a_run_in_pieces_or_with_progress_is_the_same_run():
    """A progress poll or a new call drops F's cache but changes nothing: the F history continues, so
    the run is the same bit for bit however it is driven (it was not, while a dropped cache restarted
    the history at wall-clock times)."""
    cfg = base(**{"time.newton": "scaled", "time.duration": 2.0})
    whole = flexarm.Simulator(cfg).run()
    pieces = flexarm.Simulator(cfg)
    for _ in range(8):
        part = pieces.run(0.25)
    polled = flexarm.Simulator(cfg).run(progress=lambda fraction: None)
    assert np.array_equal(polled.tip, whole.tip) and np.array_equal(polled.theta, whole.theta)
    assert np.array_equal(part.tip[-1], whole.tip[-1]) and np.array_equal(part.theta[-1], whole.theta[-1])


def test_another_integrator_reports_the_field_as_ignored():
    from flexarm.config import ignored_fields

    for integrator in ("explicit", "adaptive", "radau"):
        cfg = paper_config().replace(**{"time.integrator": integrator, "time.newton": "scaled"})
        assert "trapezoidal rule's Newton stop" in ignored_fields(cfg)["time.newton"]
    assert "time.newton" not in ignored_fields(paper_config().replace(**{"time.newton": "scaled"}))
