"""The accuracy guard (flexarm.accuracy): a fixed time.dt that resolves the closed loop's lowest modes
poorly gets an AccuracyWarning from Simulator(...), with the same numbers as `flexarm check`'s table
(the modes of flexarm.analysis.modes and the schemes' frequency errors (ω dt)²/12 and (ω dt)²/24)."""
from __future__ import annotations

import re
import warnings

import numpy as np
import pytest

import flexarm
from flexarm import accuracy
from flexarm.analysis import modes


def built(cfg, **kwargs):
    """The AccuracyWarnings of building a Simulator of cfg (the once-per-configuration memory cleared)."""
    accuracy._checked.clear()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        flexarm.Simulator(cfg, **kwargs)
    return [w for w in caught if issubclass(w.category, flexarm.AccuracyWarning)]


@pytest.mark.parametrize("integrator, dt, factor", [("trapezoidal", 0.005, 12.0), ("trapezoidal", 0.02, 12.0),
                                                    ("explicit", 4e-4, 24.0)])
def test_a_coarse_fixed_step_warns_with_the_modes_numbers(integrator, dt, factor):
    cfg = flexarm.paper_config().replace(**{"time.integrator": integrator, "time.dt": dt, "time.record_every": 0.04})
    if integrator == "explicit":  # the explicit scheme is stable only on a coarse grid at this dt
        cfg = cfg.replace(**{"grid.dx": 0.12})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", flexarm.AccuracyWarning)  # modes() builds a simulator of cfg too
        omega = modes(cfg).omega[:accuracy.MODES]
    errors = (omega * dt) ** 2 / factor
    caught = built(cfg)
    if errors.max() <= accuracy.CONSTRUCTION_WARNING:  # `flexarm run` warns from 1 %, Simulator from 10 %
        assert not caught
        return
    assert len(caught) == 1
    text = str(caught[0].message)
    worst = int(np.argmax(errors))
    assert f"time.dt = {dt:g} s resolves mode {worst + 1} ({omega[worst]:.4g} rad/s)" in text
    assert f"about {100 * errors[worst]:.3g} %" in text
    dt_ok = float(re.search(r"time.dt <= ([0-9.e-]+) s", text).group(1))
    assert (omega.max() * dt_ok) ** 2 / factor == pytest.approx(accuracy.ACCURACY_WARNING, rel=0.1)
    assert caught[0].filename == __file__  # points at the line that built the simulator


def test_the_trapezoidal_coarse_step_does_warn():
    """dt = 0.02 s: the fourth mode (176 rad/s) with a frequency error of about 100 %; dt = 0.005 s: 6.4 %,
    which `flexarm run` reports (above 1 %) and Simulator does not (below 10 %)."""
    caught = built(flexarm.paper_config().replace(**{"time.dt": 0.02, "time.record_every": 0.02}))
    assert len(caught) == 1 and "resolves mode 4" in str(caught[0].message)
    assert not built(flexarm.paper_config().replace(**{"time.dt": 0.005, "time.record_every": 0.005}))


def test_no_warning_where_the_step_resolves_the_modes_or_the_error_is_controlled():
    assert not built(flexarm.paper_config())  # the paper's dt = 5e-4 s: 0.06 % on the fourth mode
    coarse = {"time.dt": 0.005, "time.record_every": 0.005}
    for integrator in ("adaptive", "radau"):
        assert not built(flexarm.paper_config().replace(**{**coarse, "time.integrator": integrator}))
    single = flexarm.paper_config().replace(**{"plant.kind": "single_link"})
    assert not built(single)
    assert built(single.replace(**{"time.dt": 0.05, "time.record_every": 0.05}))


def test_a_law_of_ones_own_is_not_linearised_at_construction():
    from flexarm.controllers import PythonRBFController

    cfg = flexarm.paper_config().replace(**{"time.dt": 0.02, "time.record_every": 0.02})
    assert not built(cfg, controller=PythonRBFController(cfg))


def test_once_per_configuration_and_escalatable():
    cfg = flexarm.paper_config().replace(**{"time.dt": 0.02, "time.record_every": 0.02})
    built(cfg)
    assert accuracy._checked[cfg]  # remembered: the next simulator of cfg does not linearise again
    with warnings.catch_warnings():
        warnings.simplefilter("error", flexarm.AccuracyWarning)
        with pytest.raises(flexarm.AccuracyWarning, match="time.dt = 0.02 s"):
            flexarm.Simulator(cfg)
