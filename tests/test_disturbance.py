"""Disturbances ([disturbance], docs/model.md §3): on the joint torques, the tip forces and along the
links; statics against the beam formulas with their order, resonance, core against twin, and no law
sees them."""
import math

import numpy as np
import pytest

import flexarm
from flexarm import _core, analysis, reference
from flexarm.config import comparison_config, paper_config

ALL = {"disturbance.tau1_kind": "sine", "disturbance.tau1_amplitude": 0.5, "disturbance.tau1_frequency": 3.0,
       "disturbance.tau1_phase": 0.3, "disturbance.tau2_kind": "step", "disturbance.tau2_amplitude": -0.4,
       "disturbance.tau2_time": 0.2, "disturbance.f1_kind": "constant", "disturbance.f1_amplitude": 0.3,
       "disturbance.f2_kind": "sine", "disturbance.f2_amplitude": 1.0, "disturbance.f2_frequency": 5.0,
       "disturbance.f2_time": 0.1, "disturbance.q1_kind": "constant", "disturbance.q1_amplitude": 0.7,
       "disturbance.q2_kind": "step", "disturbance.q2_amplitude": -1.2, "disturbance.q2_time": 0.05}


def _locked(dx=0.06, **changes):
    """Joints locked, no control, θ2 = 90°: each link a clamped-free beam (docs/model.md §3)."""
    return comparison_config().replace(**dict({
        "controller.kind": "none", "plant.Jm1": 1e12, "plant.Jm2": 1e12, "plant.Jt1": 1e12,
        "target.theta1d": 0.0, "target.theta2d": math.pi / 2, "grid.dx": dx}, **changes))


def _static_tips(cfg):
    """The static tip deflections under the loads: the nodes' accelerations, linear in the deflections
    with the joints locked, set to zero (one linear solve with the core's Jacobian)."""
    sim = flexarm.Simulator(cfg)
    lay = sim.layout
    y = sim.state.copy()
    y[lay["theta"]] = (0.0, math.pi / 2)
    J, f = sim.jacobian(y, 1.0), sim.rhs(y, 1.0)
    q = np.r_[np.arange(lay["u1"].start, lay["u1"].stop), np.arange(lay["u2"].start, lay["u2"].stop)]
    rows = q + lay["dtheta"].start
    u = np.linalg.solve(J[np.ix_(rows, q)], -f[rows])
    n1 = lay["u1"].stop - lay["u1"].start
    return u[n1 - 1], u[-1]


@pytest.mark.parametrize("channel, link, formula", [
    ("f1", 0, lambda p, F: F * p.L1 ** 3 / (3 * p.EI1)),
    ("f2", 1, lambda p, F: F * p.L2 ** 3 / (3 * p.EI2)),
    ("q1", 0, lambda p, q: q * p.L1 ** 4 / (8 * p.EI1)),
    ("q2", 1, lambda p, q: q * p.L2 ** 4 / (8 * p.EI2)),
])
def test_static_deflections_are_the_beam_formulas_at_second_order(channel, link, formula):
    """A constant tip force F: u(L) = F L³/(3EI); a uniform load q: u(L) = q L⁴/(8EI). Measured relative
    errors 5e-3 (tip force) and 1e-2 (load) at dx = 0.06, falling at order 2.000; the other link
    stays straight (at θ2 = 90° neither load reaches it)."""
    amplitude = 0.1
    exact = formula(comparison_config().plant, amplitude)
    errors = []
    for dx in (0.06, 0.03, 0.015):
        tips = _static_tips(_locked(dx, **{f"disturbance.{channel}_kind": "constant",
                                            f"disturbance.{channel}_amplitude": amplitude}))
        errors.append(abs(tips[link] / exact - 1))
        assert abs(tips[1 - link]) < 1e-12 * abs(exact)
    assert errors[0] < 1.1e-2
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(np.abs(orders - 2.0) < 0.01), orders


def test_a_tip_force_at_a_mode_grows_linearly_and_damping_sets_the_envelope():
    """A sine tip force on link 2 at its first mode (43.3 rad/s): without damping the response grows
    linearly in time (measured 3.6e-4, 7.4e-4, 1.5e-3, 2.3e-3 m after 1, 2, 4, 6 s); with modal
    damping ζ the envelope is (1 - exp(-ζωt))/(ζωt) of the undamped one (0.837 and 0.603 at 2 and 6 s),
    i.e. it settles at 1/(2ζ) times the mode's static deflection."""
    base = _locked(**{"plant.m2": 1e-6, "plant.mt": 1e-6})
    m = analysis.modes(base)
    k = next(i for i in range(m.omega.size) if np.max(m.u1[i]) < 1e-6)
    omega = m.omega[k]

    def envelope(kv):
        cfg = base.replace(**{"disturbance.f2_kind": "sine", "disturbance.f2_amplitude": 1e-3,
                              "disturbance.f2_frequency": omega / (2 * math.pi), "time.duration": 6.0,
                              "time.record_every": 5e-4, "plant.kv2": kv})
        sim = flexarm.Simulator(cfg)
        y = sim.state.copy()
        y[1] = math.pi / 2
        sim.set_state(y)
        res = sim.run()
        return np.array([np.max(np.abs(res.tip[(res.t > T - 0.3) & (res.t <= T), 1])) for T in (2.0, 4.0, 6.0)]), cfg

    undamped, _ = envelope(0.0)
    assert undamped[1] / undamped[0] == pytest.approx(2.0, rel=0.03)
    assert undamped[2] / undamped[0] == pytest.approx(3.0, rel=0.03)
    damped, cfg = envelope(2e-4)
    md = analysis.modes(cfg)
    zeta = md.zeta[next(i for i in range(md.omega.size) if np.max(md.u1[i]) < 1e-6)]
    x = zeta * omega * np.array([2.0, 4.0, 6.0])
    np.testing.assert_allclose(damped / undamped, (1 - np.exp(-x)) / x, rtol=0.02)


def test_core_and_twin_agree_on_every_channel():
    for tip in ("free", "rotary"):
        cfg = paper_config().replace(**dict(ALL, **{"plant.tip_moment": tip, "time.duration": 0.5}))
        c, r = flexarm.Simulator(cfg), reference.Simulator(cfg)
        y = c.state + np.random.default_rng(0).normal(0, 1e-2, c.n_state)
        for t in (0.0, 0.13, 0.7):
            np.testing.assert_allclose(c.rhs(y, t), r.rhs(y, t), rtol=0, atol=1e-14 * np.max(np.abs(r.rhs(y, t))))
        for integrator, dt in (("trapezoidal", 5e-4), ("explicit", 2.5e-4)):
            run = cfg.replace(**{"time.integrator": integrator, "time.dt": dt})
            a, b = flexarm.Simulator(run).run(), reference.Simulator(run).run()
            np.testing.assert_allclose(a.tip, b.tip, rtol=0, atol=1e-13)
            # the recorded disturbance power, the core's against the twin's (docs/model.md §7)
            assert np.abs(a.disturbance_power).max() > 0
            np.testing.assert_allclose(a.disturbance_power, b.disturbance_power, rtol=0,
                                       atol=1e-11 * np.abs(b.disturbance_power).max())


def test_the_energy_balance_from_records_closes_with_the_disturbance_power():
    """Every channel at once, with damping, the arm moving without a law: E - E0 - ∫(power + leak -
    D + P_d) dt falls at second order in dt; without P_d it misses by its integral."""
    balances, without = [], []
    for dt in (1e-3, 5e-4):
        cfg = paper_config().replace(**dict(ALL, **{"controller.kind": "none", "time.duration": 0.6, "time.dt": dt,
                                                    "time.record_every": dt, "plant.kv1": 1e-3, "plant.cv2": 0.2}))
        res = flexarm.Simulator(cfg).run()
        eb = analysis.energy(res)
        assert np.array_equal(eb.disturbance, res.disturbance_power) and np.abs(eb.disturbance).max() > 0.01
        balances.append(np.max(np.abs(eb.balance)))
        gained = eb.balance + np.concatenate(([0.0], np.cumsum(0.5 * (res.disturbance_power[1:] +
                                                                      res.disturbance_power[:-1]) * np.diff(res.t))))
        without.append(np.max(np.abs(gained)))
    # measured 1.09e-6, 2.11e-7 (order 2.37; 2.2 from 5e-4 to 2.5e-4): the steps that end at a jump take
    # its left limit, and so does the balance's quadrature (analysis.energy)
    assert 1.8 < np.log2(balances[0] / balances[1]) < 2.6, balances
    assert balances[1] < 1e-2 * without[1], (balances, without)
    # the V identity (70) - D + P_d from the records, under the boundary law, likewise
    cfg = paper_config().replace(**dict(ALL, **{"controller.kind": "boundary", "time.duration": 0.6, "time.dt": 5e-4,
                                                "time.record_every": 5e-4, "plant.kv1": 1e-3, "plant.cv2": 0.2}))
    res = flexarm.Simulator(cfg).run()
    rate = analysis.lyapunov_rate(res)
    late = rate.t_mid > 0.1                                    # after the stiff layer of the step at t = 0
    P = 0.5 * (res.disturbance_power[1:] + res.disturbance_power[:-1])
    assert np.max(np.abs(rate.residual[late])) < 1e-2 * np.max(np.abs(P[late]))


def test_no_law_sees_a_disturbance():
    """The measurements at a state are the same with and without the disturbances, and I2 integrates
    the law's own f2 (the disturbance's impulse on link 2 is carried apart, in the plant's C)."""
    plain = flexarm.Simulator(paper_config())
    disturbed = flexarm.Simulator(paper_config().replace(**ALL))
    y = plain.state + np.random.default_rng(1).normal(0, 1e-2, plain.n_state)
    np.testing.assert_array_equal(plain.measurements(y, 0.4), disturbed.measurements(y, 0.4))
    assert plain.inputs(y, 0.4) == disturbed.inputs(y, 0.4)
    I2 = plain.layout["I"].start + 1
    assert plain.rhs(y, 0.4)[I2] == disturbed.rhs(y, 0.4)[I2] == plain.inputs(y, 0.4)["f2"]
    assert not np.array_equal(plain.rhs(y, 0.4), disturbed.rhs(y, 0.4))


def test_without_disturbances_the_model_is_unchanged_bit_for_bit():
    base = paper_config()
    zero = base.replace(**{"disturbance.f2_kind": "sine", "disturbance.f2_amplitude": 0.0})
    a, b = flexarm.Simulator(base), flexarm.Simulator(zero)
    y = a.state + np.random.default_rng(2).normal(0, 1e-2, a.n_state)
    np.testing.assert_array_equal(a.rhs(y, 0.3), b.rhs(y, 0.3))


@pytest.mark.parametrize("name, value, match", [
    ("disturbance.f2_kind", "white", r"disturbance.f2_kind = 'white' is not a valid choice"),
    ("disturbance.q1_amplitude", float("inf"), r"disturbance.q1_amplitude = inf is not finite"),
    ("disturbance.tau1_frequency", -1.0, r"disturbance.tau1_frequency = -1.0 is out of range"),
    ("disturbance.f1_time", -0.5, r"disturbance.f1_time = -0.5 is out of range"),
])
def test_bad_disturbances_are_refused_naming_the_field(name, value, match):
    with pytest.raises(flexarm.ConfigError, match=match):
        paper_config().replace(**{name: value})
    section, key = name.split(".")
    with pytest.raises(ValueError):
        _core.validate_config({section: {key: value}})


def test_a_sine_faster_than_the_time_step_can_carry_is_refused():
    """Above the step's Nyquist frequency 1/(2 dt) = 1000 Hz a sine is aliased (and 1e308 Hz gave NaN
    loads, reported as the law's fault): refused at validation, in Python and in the core."""
    changes = {"disturbance.q1_kind": "sine", "disturbance.q1_amplitude": 1.0, "disturbance.q1_frequency": 1e308}
    with pytest.raises(flexarm.ConfigError, match=r"disturbance.q1_frequency = 1e\+308 is out of range: expected "
                                                  r"q1_frequency <= 1/\(2 time.dt\) = 1000 Hz"):
        paper_config().replace(**changes)
    with pytest.raises(ValueError, match=r"disturbance.q1_frequency = 1e\+308 is out of range"):
        _core.validate_config({"disturbance": {"q1_kind": "sine", "q1_amplitude": 1.0, "q1_frequency": 1e308}})
    paper_config().replace(**dict(changes, **{"disturbance.q1_frequency": 1000.0}))   # at the limit: accepted


# ------------------------------------------------------------------------------- noise and series
NOISE = {"disturbance.f2_kind": "noise", "disturbance.f2_amplitude": 0.4, "disturbance.f2_frequency": 25.0,
         "disturbance.f2_seed": 11, "disturbance.f2_time": 0.05}
SERIES = {"disturbance.q2_kind": "series", "disturbance.q2_amplitude": 2.0,
          "disturbance.q2_series": [[0.02, 0.0], [0.1, 1.0], [0.25, -0.5], [0.4, 0.3]]}


def _course(**changes):
    cfg = paper_config().replace(**changes)
    (course,) = reference.build_model(cfg).disturbance.values()
    return course


def test_noise_is_band_limited_of_the_given_deviation_and_reproducible():
    """A random-phase multisine: over its common period 32/B its RMS is the amplitude exactly, its
    spectrum is the 32 lines at B k/32 and nothing above B; the same seed gives the same course, another
    seed another; the integral is its antiderivative."""
    course = _course(**NOISE)
    T = 32 / 25.0                                              # the common period 32/B
    t = 0.05 + np.arange(4096) * (T / 4096)
    v = np.array([course.value(x) for x in t])
    assert np.sqrt(np.mean(v ** 2)) == pytest.approx(0.4, rel=1e-12)
    spectrum = np.abs(np.fft.rfft(v)) / len(v)
    lines = np.flatnonzero(spectrum > 1e-9 * spectrum.max())
    assert np.array_equal(lines, np.arange(1, 33))               # bins k = 1..32: frequencies B k/32
    assert course.value(0.049) == 0.0 and course.integral(0.05) == 0.0
    again, other = _course(**NOISE), _course(**dict(NOISE, **{"disturbance.f2_seed": 12}))
    assert again.value(0.3) == course.value(0.3) and other.value(0.3) != course.value(0.3)
    h = 1e-6
    for x in (0.1, 0.37, 0.9):
        assert (course.integral(x + h) - course.integral(x - h)) / (2 * h) == pytest.approx(course.value(x), abs=1e-7)


def test_a_series_is_interpolated_linearly_and_zero_outside_its_span():
    course = _course(**SERIES)
    assert course.value(0.01) == 0.0 and course.value(0.41) == 0.0
    assert course.value(0.1) == pytest.approx(2.0) and course.value(0.175) == pytest.approx(2.0 * 0.25)
    # the integral: the trapezoids of the series, times the amplitude
    assert course.integral(0.4) == pytest.approx(2.0 * (0.5 * 0.08 + 0.25 * 0.15 + 0.5 * (-0.5 + 0.3) * 0.15))
    assert course.integral(1.0) == course.integral(0.4)


def test_core_and_twin_agree_on_noise_and_series():
    cfg = paper_config().replace(**dict(NOISE, **SERIES, **{"time.duration": 0.45}))
    c, r = flexarm.Simulator(cfg), reference.Simulator(cfg)
    y = c.state + np.random.default_rng(1).normal(0, 1e-2, c.n_state)
    for t in (0.0, 0.03, 0.07, 0.13, 0.3, 0.42):
        np.testing.assert_allclose(c.rhs(y, t), r.rhs(y, t), rtol=0, atol=1e-13 * np.max(np.abs(r.rhs(y, t))))
    a, b = c.run(), r.run()
    np.testing.assert_allclose(a.tip, b.tip, rtol=0, atol=1e-13)
    np.testing.assert_allclose(a.disturbance_power, b.disturbance_power, rtol=0,
                               atol=1e-11 * np.abs(b.disturbance_power).max())
    sim = flexarm.Simulator(cfg.replace(**{"time.integrator": "adaptive", "time.rtol": 1e-4, "time.atol": 1e-5}))
    sim.run()
    ends = sim.step_history()[:, 0]
    for stop in (0.05, 0.02, 0.4):                             # the noise's start, the series' span
        assert np.min(np.abs(ends - stop)) < 1e-12, stop


def test_a_constant_series_gives_the_static_deflection_of_a_constant_load():
    const = _static_tips(_locked(**{"disturbance.f2_kind": "constant", "disturbance.f2_amplitude": 1.5}))
    series = _static_tips(_locked(**{"disturbance.f2_kind": "series", "disturbance.f2_amplitude": 1.0,
                                     "disturbance.f2_series": [[0.0, 1.5], [2.0, 1.5]]}))
    assert series == pytest.approx(const, rel=1e-12)


def test_a_channel_may_be_a_sub_table_and_bad_noise_or_series_are_refused():
    text = ('[disturbance.f2]\nkind = "noise"\namplitude = 0.4\nfrequency = 25.0\nseed = 11\ntime = 0.05\n'
            '[disturbance.q2]\nkind = "series"\namplitude = 2.0\nseries = [[0.02, 0.0], [0.1, 1.0], [0.25, -0.5], [0.4, 0.3]]\n')
    assert flexarm.Config.from_toml(text) == paper_config().replace(**NOISE, **SERIES)
    assert flexarm.Config.from_toml(paper_config().replace(**NOISE).to_toml()) == paper_config().replace(**NOISE)
    bad = [('[disturbance.f2]\nkinds = "sine"\n', r"unknown key 'disturbance.f2.kinds'; did you mean 'kind'"),
           ('[disturbance]\nf2_kind = "step"\n[disturbance.f2]\nkind = "sine"\n', "given twice"),
           ('[disturbance.f2]\nkind = "series"\namplitude = 1.0\nseries = [[0.1, 1.0]]\n', r"f2_series .* is too short"),
           ('[disturbance.f2]\nkind = "series"\nseries = [[0.1, 1.0], [0.2, 0.0]]\n', r"f2_amplitude = 0.0 .*nonzero"),
           ('[disturbance.f2]\nkind = "step"\namplitude = 1.0\nseries = [[0.1, 1.0], [0.2, 0.0]]\n', "is not used"),
           ('[disturbance.f2]\nkind = "noise"\namplitude = 1.0\n', r"f2_frequency = 0.0 .* > 0 Hz"),
           ('[disturbance.f2]\nkind = "noise"\namplitude = -1.0\nfrequency = 5.0\n', r"f2_amplitude = -1.0 .* >= 0"),
           ('[disturbance.f2]\nkind = "noise"\namplitude = 1.0\nfrequency = 5000.0\n', "Nyquist"),
           ('[disturbance.q1]\nkind = "series"\namplitude = 1.0\nseries = [[0.3, 1.0], [0.2, 0.0]]\n', "out of order")]
    for text, match in bad:
        with pytest.raises(flexarm.ConfigError, match=match):
            flexarm.Config.from_toml(text)
    # the core refuses the same, naming the field
    for changes, field in [({"f2_kind": "series", "f2_amplitude": 1.0, "f2_series": [[0.1, 1.0]]}, "disturbance.f2_series"),
                           ({"f2_kind": "noise", "f2_amplitude": 1.0}, "disturbance.f2_frequency"),
                           ({"f2_kind": "step", "f2_amplitude": 1.0, "f2_series": [[0.1, 1.0], [0.2, 0.0]]},
                            "disturbance.f2_series")]:
        with pytest.raises(ValueError, match=field):
            _core.validate_config({"disturbance": changes})


# ------------------------------------------------------------------------------- shaped loads
@pytest.mark.parametrize("channel, link, shape, formula", [
    ("q1", 0, [[0.0, 0.0], [1.0, 1.0]], lambda p, q: 11 * q * p.L1 ** 4 / (120 * p.EI1)),   # rising to the tip
    ("q2", 1, [[0.0, 0.0], [1.0, 1.0]], lambda p, q: 11 * q * p.L2 ** 4 / (120 * p.EI2)),
    ("q2", 1, [[0.0, 1.0], [1.0, 0.0]], lambda p, q: q * p.L2 ** 4 / (30 * p.EI2)),          # falling to the tip
])
def test_shaped_loads_give_the_beam_formulas_at_second_order(channel, link, shape, formula):
    """A linearly varying load on a clamped-free beam: q0 x/L gives u(L) = 11 q0 L⁴/(120 EI), q0 (1 - x/L)
    gives q0 L⁴/(30 EI); the shape's nodal loads converge at second order (measured 2.00 for the rising
    loads, 4.00 for the falling one), as the uniform load does."""
    amplitude = 0.1
    exact = formula(comparison_config().plant, amplitude)
    errors = []
    for dx in (0.06, 0.03, 0.015):
        tips = _static_tips(_locked(dx, **{f"disturbance.{channel}_kind": "constant",
                                            f"disturbance.{channel}_amplitude": amplitude,
                                            f"disturbance.{channel}_shape": shape}))
        errors.append(abs(tips[link] / exact - 1))
    assert errors[0] < 3e-2, errors
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(orders > 1.95), orders      # (the falling load on link 2 converges at order 4)


def test_shaped_loads_agree_in_core_and_twin_and_keep_the_V_identity():
    cfg = paper_config().replace(**{"controller.kind": "boundary", "time.duration": 0.3,
                                    "disturbance.q2_kind": "sine", "disturbance.q2_amplitude": 0.5,
                                    "disturbance.q2_frequency": 3.0, "disturbance.q2_shape": [[0, 0], [0.5, 1], [1, 0.2]],
                                    "disturbance.q1_kind": "constant", "disturbance.q1_amplitude": 0.3,
                                    "disturbance.q1_shape": [[0.2, 1], [1, 0]]})
    c, r = flexarm.Simulator(cfg), reference.Simulator(cfg)
    y = c.state + np.random.default_rng(4).normal(0, 1e-2, c.n_state)
    for t in (0.0, 0.13):
        np.testing.assert_allclose(c.rhs(y, t), r.rhs(y, t), rtol=0, atol=1e-14 * np.max(np.abs(r.rhs(y, t))))
    a, b = c.run(), r.run()
    np.testing.assert_allclose(a.tip, b.tip, rtol=0, atol=1e-13)
    np.testing.assert_allclose(a.disturbance_power, b.disturbance_power, rtol=0,
                               atol=1e-12 * np.abs(b.disturbance_power).max())
    m = reference.build_model(cfg)
    for t in (0.05, 0.2):                                       # dV/dt = (70) + P_d, the shapes in P_d
        F = reference.rhs(m, y, t)
        dV = (reference.lyapunov(m, y + 1e-6 * F) - reference.lyapunov(m, y - 1e-6 * F)) / 2e-6
        st, sig, kin, inp = reference.evaluate(m, y)
        mu_dot = reference.root_half_cell(m, st)[1]
        rate = (-m.k2 * st.dtheta1 ** 2 - m.k4 * st.dtheta2 ** 2 - (m.k5 * inp.a_hat + 0.5 * (kin.a_dot + mu_dot))
                * kin.z1E_dot ** 2 - m.k6 * kin.z2E_dot ** 2)
        P = reference.disturbance_power(m, y, t)
        # the central difference's round-off: eps_machine V / 1e-6, with V ≈ 375 J of tracking energy here
        tol = 1e-9 * reference.lyapunov(m, y) + 1e-7 * (abs(rate) + abs(P))
        assert abs(P) > 1e-4 and dV == pytest.approx(rate + P, abs=tol)
        assert abs(dV - rate) > 100 * tol                       # P_d is what closes it
    for shape, match in [([[0.0, 1.0], [1.5, 0.0]], r"q1_shape\[1\]\[0\] = 1.5 is out of range"),
                         ([[0.5, 1.0]], "q1_shape .* is too short"),
                         ([[0.5, 1.0], [0.2, 0.0]], "out of order")]:
        with pytest.raises(flexarm.ConfigError, match=match):
            paper_config().replace(**{"disturbance.q1_shape": shape})


def test_shape_messages_speak_of_positions_along_the_link():
    for shape, match in [([[0.5, 1.0], [0.2, 1.0]], r"q1_shape\[1\]\[0\] = 0.2 is out of order: expected positions "
                                                   r"strictly increasing, after x/L = 0.5"),
                         ([[-0.5, 1.0], [0.2, 1.0]], r"q1_shape\[0\]\[0\] = -0.5 is out of range: expected 0 <= x/L <= 1"),
                         ([[1.5, 1.0], [2.0, 1.0]], r"q1_shape\[0\]\[0\] = 1.5 is out of range")]:
        with pytest.raises(flexarm.ConfigError, match=match):
            paper_config().replace(**{"disturbance.q1_shape": shape})


def test_the_sub_table_form_works_in_replace_and_unknown_channels_get_a_suggestion():
    nested = paper_config().replace(disturbance={"f2": {"kind": "sine", "amplitude": 1.0, "frequency": 3.0}})
    flat = paper_config().replace(**{"disturbance.f2_kind": "sine", "disturbance.f2_amplitude": 1.0,
                                     "disturbance.f2_frequency": 3.0})
    assert nested == flat
    with pytest.raises(flexarm.ConfigError, match=r"unknown channel 'disturbance.f3'; .*f2"):
        flexarm.Config.from_toml('[disturbance.f3]\nkind = "sine"\n')
    with pytest.raises(flexarm.ConfigError, match="unknown channel 'disturbance.f3'"):
        paper_config().replace(disturbance={"f3": {"kind": "sine"}})


@pytest.mark.filterwarnings("ignore::flexarm.errors.AccuracyWarning")  # 1e300 N: the modes there are nonsense too
def test_a_huge_disturbance_is_not_blamed_on_the_law():
    """A tip force of 1e300 N throws the state far out in the first Newton iterate: the law's NaN is
    reported with the diverged measurement it read, and the simulation, not the law, is named."""
    cfg = paper_config().replace(**{"time.duration": 0.05, "disturbance.f2_kind": "constant",
                                    "disturbance.f2_amplitude": 1e300})
    with pytest.raises(flexarm.NumericalInstabilityError,
                       match=r"^the simulation diverged at t = 0 s \(step 0\), before the law: the measurements the "
                             r"law read had already diverged \(\w+ = .*e\+\d+, beyond 1e\+06\), and the controller "
                             r"'rbf' returned") as info:
        flexarm.Simulator(cfg).run()
    assert "the law's outputs must be finite" not in str(info.value)
    assert str(info.value).endswith("(active disturbances: disturbance.f2 (constant, amplitude 1e+300))")


@pytest.mark.parametrize("kind", ["two_link", "single_link"])
@pytest.mark.parametrize("integrator,dt", [("trapezoidal", 5e-4), ("explicit", 2e-5)])
def test_an_onset_off_the_step_grid_acts_from_its_time(kind, integrator, dt):
    """A 10 N m torque step at t = 0.0101 s or 0.0104 s (off the grid of dt = 5e-4 s): the step that holds
    it is split there, the first part ending at the course's left limit, so the hub rate at 20 ms follows
    the onset (before, both onsets gave one value, 7 % and 15 % off) and agrees with a reference at
    dt = 1e-6 s (the onsets off its grid too, split the same way) to 1e-4."""
    ch = "tau1" if kind == "two_link" else "tau"

    def rate(step, onset, integ="trapezoidal"):
        cfg = paper_config().replace(**{"plant.kind": kind, "controller.kind": "none", "time.integrator": integ,
                                        "time.dt": step, "time.duration": 0.02, "time.record_every": 0.02,
                                        f"disturbance.{ch}_kind": "step", f"disturbance.{ch}_amplitude": 10.0,
                                        f"disturbance.{ch}_time": onset})
        sim = flexarm.Simulator(cfg)
        sim.run()
        return float(sim.dtheta[0])

    onsets = (0.01010025, 0.01040025)  # off the grid of dt and of the reference's 1e-6 s
    early, late = (rate(dt, t, integrator) for t in onsets)
    ref_early, ref_late = (rate(1e-6, t) for t in onsets)
    assert abs(early - late) > 0.02 * abs(late)
    assert abs(early - ref_early) < 1e-4 * abs(ref_early) and abs(late - ref_late) < 1e-4 * abs(ref_late)


def test_the_twin_refuses_a_step_an_onset_falls_inside():
    cfg = paper_config().replace(**{"controller.kind": "none", "time.duration": 0.02, "disturbance.tau1_kind": "step",
                                    "disturbance.tau1_amplitude": 1.0, "disturbance.tau1_time": 0.0101})
    with pytest.raises(ValueError, match=r"onset or payload change at t = 0.0101 s falls inside the step"):
        reference.Simulator(cfg).run()


@pytest.mark.parametrize("kind", ["two_link", "single_link"])
def test_a_jump_on_the_step_grid_is_taken_at_its_left_limit(kind):
    """A 10 N m torque step at t = 0.0105 s, a multiple of dt: the trapezoidal step that ends there takes the
    torque's left limit (before, its end took the new torque: half a step's impulse early, an error of
    first order, 2.6 % in the hub rate 10 ms later at dt = 5e-4), so the rate at 20 ms is within 2e-6 of the
    run at dt = 1e-6 s, and closer at dt/2."""
    ch = "tau1" if kind == "two_link" else "tau"

    def rate(step):
        cfg = paper_config().replace(**{"plant.kind": kind, "controller.kind": "none", "time.dt": step,
                                        "time.duration": 0.02, "time.record_every": 0.02,
                                        f"disturbance.{ch}_kind": "step", f"disturbance.{ch}_amplitude": 10.0,
                                        f"disturbance.{ch}_time": 0.0105})
        sim = flexarm.Simulator(cfg)
        sim.run()
        return float(sim.dtheta[0])

    ref = rate(1e-6)
    errors = [abs(rate(dt) - ref) for dt in (5e-4, 2.5e-4)]
    # measured: 8.3e-7 and 2.8e-7 relative (two-link), 2.5e-5 before, at both dt (the impulse's error)
    assert errors[0] < 2e-6 * abs(ref) and errors[1] < 0.6 * errors[0], errors


def test_a_series_ends_right_continuous_and_the_balance_closes_there():
    """A series of 10 N m from 0 to 0.05 s: its value at 0.05 s is 0 (right-continuous, as a step), the
    step that ends there takes the left limit, and the energy balance from records closes across the
    end (it jumped by 6e-3 J there)."""
    cfg = paper_config().replace(**{"controller.kind": "none", "time.duration": 0.1, "time.record_every": 5e-4,
                                    "disturbance.tau1_kind": "series", "disturbance.tau1_amplitude": 1.0,
                                    "disturbance.tau1_series": [[0.0, 10.0], [0.05, 10.0]]})
    res = flexarm.Simulator(cfg).run()
    jump = np.max(np.abs(np.diff(analysis.energy(res).balance)))
    assert jump < 1e-5, jump


def test_a_failure_inside_a_split_step_leaves_the_state_at_its_start():
    """An onset inside the first step splits it; a law that raises in the second part leaves the state and
    the clock where the step began, as a failed whole step does."""
    from flexarm.controllers import Controller

    class Fails(Controller):
        calls = 0

        def compute(self, m, xc):
            Fails.calls += 1
            if Fails.calls > 1:
                raise RuntimeError("the law fails")
            return [0.0, 0.0], 0.0, None

    cfg = paper_config().replace(**{"plant.kind": "single_link", "time.integrator": "explicit", "time.dt": 2e-5,
                                    "time.record_every": 2e-5, "time.duration": 1e-4,
                                    "disturbance.tau_kind": "step", "disturbance.tau_amplitude": 1.0,
                                    "disturbance.tau_time": 1e-5})
    sim = flexarm.Simulator(cfg, controller=Fails(), check_stability=False)
    Fails.calls = 0
    start = sim.state.copy()
    with pytest.raises(RuntimeError, match="the law fails"):
        sim.step(1)
    assert sim.time == 0.0 and sim.steps == 0 and np.array_equal(sim.state, start)


def test_a_clock_set_before_zero_steps_across_an_onset_at_zero():
    """A torque step at t = 0 on a free arm whose clock starts a quarter step before it: the step across
    t = 0 is split there, so the hub rate at 9.875 ms agrees with dt = 1e-6 s to 1e-5 (the onset at 0 left
    out, the trapezoidal rule averaged it over the whole step: 1.3 % off). The twin, which steps on its
    grid only, refuses the step."""
    base = paper_config().replace(**{"controller.kind": "none", "disturbance.tau1_kind": "step",
                                     "disturbance.tau1_amplitude": 10.0, "time.duration": 0.02})

    def rate(dt):
        sim = flexarm.Simulator(base.replace(**{"time.dt": dt, "time.record_every": dt}))
        sim.set_state(sim.state, time=-1.25e-4)
        sim.step(int(round(0.01 / dt)))
        assert sim.time == pytest.approx(0.009875, abs=1e-12)
        return sim.dtheta[0]

    coarse, fine = rate(5e-4), rate(1e-6)
    assert abs(coarse - fine) < 1e-5 * abs(fine)
    twin = flexarm.reference.Simulator(base)
    twin.set_state(twin.state, time=-1.25e-4)
    with pytest.raises(ValueError, match=r"onset or payload change at t = 0 s falls inside the step"):
        twin.step(1)


def test_a_float_overflow_in_the_twin_is_the_runs_failure_with_what_it_recorded():
    """A load of 1e300 N/m overflows the twin's floats (Python's OverflowError): a NumericalInstabilityError
    with the partial results, as the core reports the same run."""
    cfg = paper_config().replace(**{"time.duration": 0.1, "disturbance.q1_kind": "step",
                                    "disturbance.q1_amplitude": 1e300, "disturbance.q1_time": 0.01})
    for sim in (flexarm.reference.Simulator(cfg), flexarm.Simulator(cfg)):
        with pytest.raises(flexarm.NumericalInstabilityError) as err:
            sim.run()
        assert len(err.value.partial_results) == 3 and err.value.time == pytest.approx(0.01, abs=6e-4)


def test_a_solver_failure_under_a_disturbance_names_the_disturbance():
    """A Newton iteration that cannot converge (or an adaptive step at its floor) under a huge load: the
    message names the active disturbances, not only the gains and tolerances."""
    cfg = paper_config().replace(**{"time.duration": 0.1, "disturbance.f2_kind": "constant",
                                    "disturbance.f2_amplitude": 1e12})
    with pytest.raises(flexarm.NumericalInstabilityError,
                       match=r"did not converge.*active disturbances: disturbance.f2 \(constant, amplitude 1e\+12\)"):
        flexarm.Simulator(cfg).run()
    with pytest.raises(flexarm.NumericalInstabilityError) as err:  # no disturbance: nothing added
        flexarm.Simulator(paper_config().replace(**{"time.duration": 0.1, "controller.k1": 1e12,
                                                    "controller.k2": 1e12})).run()
    assert "did not converge" in str(err.value) and "disturbance" not in str(err.value)
