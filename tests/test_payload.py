"""A payload that changes (plant.mt_schedule, docs/model.md §3): a(t) jumps, the state does not, each
change falls on a step boundary, core and twin agree, and how each law re-tracks a(t)."""
import math

import numpy as np
import pytest

import flexarm
from flexarm import reference
from flexarm.config import comparison_config, paper_config
from flexarm.summary import stays_within_after

SCHEDULE = [[5.0, 1.0], [10.0, 3.0]]   # 2 kg -> 1 kg at 5 s -> 3 kg at 10 s (a pick-and-place)


def _run(base, **changes):
    cfg = base.replace(**dict({"plant.mt_schedule": SCHEDULE, "time.duration": 15.0, "time.record_every": 0.005},
                              **changes))
    return flexarm.Simulator(cfg).run()


def _retrack(res, band=0.02):
    """Time after each change from which |a - â| stays within band a until the next one (NaN: never)."""
    ok = np.abs(res.a - res.a_hat) <= band * np.abs(res.a)
    ends = [t for t, _ in SCHEDULE[1:]] + [res.t[-1] + 1.0]
    out = []
    for (tc, _), end in zip(SCHEDULE, ends):
        sel = (res.t >= tc) & (res.t < end)
        out.append(stays_within_after(res.t[sel], ok[sel]) - tc)
    return out


def test_a_jumps_at_each_change_and_the_state_does_not():
    """The record at a change time already carries the new payload (a jumps by Δmt sin²θ2); the state
    at that time is the one a run without the change reaches (bit for bit): no impulse acts, the mass
    is exchanged at the tip's own velocity, and the step before the change carries the old mass."""
    res = _run(paper_config())
    plain = flexarm.Simulator(paper_config().replace(**{"time.duration": 5.0, "time.record_every": 0.005})).run()
    i = int(round(5.0 / 0.005))
    s2 = math.sin(res.theta[i, 1]) ** 2
    assert res.a[i] - res.a[i - 1] == pytest.approx((1.0 - 2.0) * s2, rel=1e-3)
    for name in ("theta", "dtheta", "u1", "u2", "tip_velocity"):
        np.testing.assert_array_equal(getattr(res, name)[:i + 1], getattr(plain, name), err_msg=name)
    j = int(round(10.0 / 0.005))
    assert res.a[j] - res.a[j - 1] == pytest.approx((3.0 - 1.0) * math.sin(res.theta[j, 1]) ** 2, rel=1e-3)


@pytest.mark.parametrize("base", [paper_config, comparison_config], ids=["nominal", "comparison"])
def test_the_rbf_estimate_re_enters_the_band_after_each_change(base):
    """Measured: 0.075 s after both changes, both cases (the network follows the oracle a(t) through its
    23 ms filter). The oracle-free laws do not: with the arm at rest the tip-1 balance carries no
    information about the payload (ż1E = 0), so the identifier keeps the old masses (24 % off at 15 s;
    11 % with id_forget = 1/s and changes during the motion), and the adaptive and fixed estimates stay
    where they were (docs/model.md §4)."""
    rbf = _retrack(_run(base()))
    assert all(0.0 <= t < 0.2 for t in rbf), rbf
    identifier = _run(base(), **{"controller.kind": "identifier"})
    assert all(math.isnan(t) for t in _retrack(identifier))
    assert abs(identifier.a[-1] - identifier.a_hat[-1]) > 0.1 * identifier.a[-1]


@pytest.mark.parametrize("integrator, dt", [("trapezoidal", 5e-4), ("explicit", 2.5e-4)])
def test_core_and_twin_agree_through_the_changes(integrator, dt):
    """Measured: explicit to 1e-15, trapezoidal to 1e-10 (the twin refreshes its Jacobian at a change,
    the core keeps its simplified-Newton one)."""
    cfg = paper_config().replace(**{"plant.mt_schedule": [[0.5, 1.0], [1.0, 3.0]], "time.duration": 1.5,
                                    "time.record_every": 0.005, "time.integrator": integrator, "time.dt": dt})
    a, b = flexarm.Simulator(cfg).run(), reference.Simulator(cfg).run()
    tol = 1e-13 if integrator == "explicit" else 1e-8
    for name in ("theta", "tip", "a", "V"):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=0, atol=tol * max(1.0, np.max(np.abs(getattr(b, name)))),
                                   err_msg=name)


def test_the_explicit_limit_covers_every_payload():
    cfg = paper_config().replace(**{"time.integrator": "explicit", "time.dt": 4e-4, "time.record_every": 4e-3,
                                    "plant.mt_schedule": [[1.0, 0.01]]})
    limit = flexarm.Simulator(cfg, check_stability=False).stability_limit()
    each = [flexarm.Simulator(cfg.replace(**{"plant.mt": mt, "plant.mt_schedule": []}),
                              check_stability=False).stability_limit() for mt in (2.0, 0.01)]
    assert limit == pytest.approx(min(each), rel=1e-12) and each[1] < each[0]


@pytest.mark.parametrize("schedule, match", [
    ([[5.0001234, 1.0]], r"plant.mt_schedule\[0\]\[0\] = 5.0001234 is not a multiple of time.dt = 0.0005 s"),
    ([[5.0, 1.0], [4.0, 2.0]], r"plant.mt_schedule\[1\]\[0\] = 4.0 is out of order"),
    ([[5.0, -1.0]], r"plant.mt_schedule\[0\]\[1\] = -1.0 is out of range"),
    ([[5.0]], r"plant.mt_schedule\[0\] = \[5.0\] is not a \[t, value\] pair"),
    ([[0.0, 1.0]], r"plant.mt_schedule\[0\]\[0\] = 0.0 is out of range"),
    ("often", r"plant.mt_schedule = 'often' has the wrong type"),
])
def test_bad_schedules_are_refused_naming_the_entry(schedule, match):
    with pytest.raises(flexarm.ConfigError, match=match):
        paper_config().replace(**{"plant.mt_schedule": schedule})


def test_a_schedule_round_trips_through_toml():
    cfg = paper_config().replace(**{"plant.mt_schedule": SCHEDULE})
    assert flexarm.Config.from_toml(cfg.to_toml()) == cfg
    assert cfg.plant.mt_schedule == ((5.0, 1.0), (10.0, 3.0))


def test_a_change_time_beyond_any_run_is_refused_with_its_range():
    """t = 1e308 s overflowed the step count (a bare OverflowError): refused naming the entry."""
    with pytest.raises(flexarm.ConfigError, match=r"plant.mt_schedule\[0\]\[0\] = 1e\+308 is out of range"):
        paper_config().replace(**{"plant.mt_schedule": [[1e308, 1.0]]})
    from flexarm import _core

    with pytest.raises(ValueError, match=r"plant.mt_schedule\[0\]\[0\] = 1e\+308 is out of range"):
        _core.validate_config({"plant": {"mt_schedule": [[1e308, 1.0]]}})


def test_the_balances_from_records_follow_the_payload_schedule():
    """lyapunov_rate and energy read the payload in effect at each record (ȧ uses mt(t))."""
    from flexarm import analysis

    cfg = paper_config().replace(**{"time.duration": 0.5, "time.dt": 1e-4, "time.record_every": 1e-4})
    plain = analysis.lyapunov_rate(flexarm.Simulator(cfg).run())
    changed = analysis.lyapunov_rate(flexarm.Simulator(cfg.replace(**{"plant.mt_schedule": [[0.2, 1.0]]})).run())
    late = [np.abs(r.residual[r.t_mid > 0.25]).max() for r in (plain, changed)]
    assert late[1] < 10 * late[0], late


@pytest.mark.parametrize("plant", ["two_link", "single_link"])
def test_the_energy_balance_counts_what_a_payload_change_brings(plant):
    """A payload change is taken on at the tip's own velocity: the state does not jump, the kinetic energy
    does, by ½ Δm v² of the payload (the two-link arm: v² = ż2E² + sin²θ2 ż1E², as mt enters the tip-2
    mass and a). energy() and lyapunov_rate() count it (``payload_changes``), and their balances fall as
    dt² through a change from 2 (0.5) kg to 1 kg at 0.2 s with the arm moving; without it they miss by
    the jump at every dt (measured, from the change on, at dt = 2e-4, 1e-4, 5e-5 s: the arm under rbf
    2.8e-7, 6.9e-8, 1.7e-8 J against a jump of -0.0282 J; the single link under the classical law 9.9e-8,
    2.7e-8, 6.3e-9 J against +0.294 J)."""
    from flexarm import analysis

    balances, misses, mismatches = [], [], []
    for dt in (2e-4, 1e-4, 5e-5):
        if plant == "two_link":
            cfg = paper_config()   # rbf: V's rate (70) is its closed loop's
        else:
            cfg = flexarm.Config.from_dict({"plant": {"kind": "single_link"}, "controller": {"kind": "classical"},
                                            "target": {"profile": "step", "theta_d": 1.0}})
        cfg = cfg.replace(**{"time.duration": 0.4, "time.dt": dt, "time.record_every": dt,
                             "plant.mt_schedule": [[0.2, 1.0]]})
        res = flexarm.Simulator(cfg).run()
        eb, lr = analysis.energy(res), analysis.lyapunov_rate(res)
        late = res.t >= 0.2
        balances.append(float(np.max(np.abs(eb.balance - eb.balance[~late][-1])[late])))   # from the change on
        mismatches.append(float(np.max(np.abs(lr.mismatch - lr.mismatch[~late][-1])[late])))
        misses.append(float(np.max(np.abs(eb.balance + eb.payload_changes))))
        jump = eb.payload_changes[late][0]
        assert (jump < 0) == (plant == "two_link")   # 2 kg -> 1 kg on the arm, 0.5 kg -> 1 kg on the link
        assert np.all(eb.payload_changes[~late] == 0.0) and np.all(eb.payload_changes[late] == jump)
    for errors in (balances, mismatches):
        orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
        assert np.all(orders > 1.8), (errors, orders)
    assert min(misses) > 100 * balances[-1], (balances, misses)


def test_a_clock_set_between_grid_times_splits_the_step_at_a_payload_change():
    """With the clock a quarter step off the grid the change at 0.01 s falls inside a step: the core splits
    the step there (the run at dt = 5e-4 s agrees with dt = 1e-5 s, both split, to 3e-5), the twin, which
    steps on its grid only, refuses it."""
    from flexarm import reference

    def rates(dt):
        cfg = paper_config().replace(**{"controller.kind": "pd", "time.dt": dt, "time.duration": 0.03,
                                        "time.record_every": 0.03, "plant.mt_schedule": [[0.01, 0.5]]})
        sim = flexarm.Simulator(cfg)
        sim.set_state(sim.state, time=-1.25e-4)
        sim.step(int(round(0.03 / dt)))
        return np.array(sim.dtheta)

    coarse, fine = rates(5e-4), rates(1e-5)
    assert np.max(np.abs(coarse - fine)) < 3e-5 * np.max(np.abs(fine))
    cfg = paper_config().replace(**{"controller.kind": "pd", "time.duration": 0.03, "plant.mt_schedule": [[0.01, 0.5]]})
    twin = reference.Simulator(cfg)
    twin.set_state(twin.state, time=-1.25e-4)
    with pytest.raises(ValueError, match=r"payload change at t = 0.01 s falls inside the step"):
        twin.step(60)
