"""Structural damping (docs/model.md §3): Kelvin-Voigt (plant.kv1, kv2) and viscous (plant.cv1, cv2).

The modal damping ratios of the arm with its joints locked against the analytic ζ = kv ω/2 + cv/(2ρω)
of a clamped beam, the log decrement of a free vibration, the explicit scheme's lower limit, and the
paper's model unchanged when every damping field is zero.
"""
import math

import numpy as np
import pytest

import flexarm
from flexarm import _core, analysis
from flexarm.config import comparison_config, paper_config


def _locked(**changes):
    """Joints locked (hub and tip inertias 1e12), no control, θ2 = 90° and negligible lumped masses:
    link 2 is then a clamped-free beam of its own (at θ2 = 90° neither its root half cell nor its
    transverse load reaches link 1), and link 1 a clamped beam carrying link 2's mass at its tip."""
    base = comparison_config().replace(**{
        "controller.kind": "none", "plant.Jm1": 1e12, "plant.Jm2": 1e12, "plant.Jt1": 1e12,
        "target.theta1d": 0.0, "target.theta2d": math.pi / 2, "plant.m2": 1e-6, "plant.mt": 1e-6})
    return base.replace(**changes)


def _link_modes(m, link):
    """Indices of the oscillatory modes of one link (the other link's deflection is zero), by |λ|
    (the undamped frequency: strongly damped high modes have a small Im λ)."""
    other = m.u1 if link == 2 else m.u2
    k = np.flatnonzero(np.max(other, axis=1) < 1e-6)
    return k[np.argsort(np.abs(m.growth[k] + 1j * m.omega[k]))]


def test_every_damping_field_at_zero_is_the_paper_model():
    """Explicit zeros give the same right-hand side, bit for bit, as the defaults."""
    base = paper_config()
    zero = base.replace(**{"plant.kv1": 0.0, "plant.kv2": 0.0, "plant.cv1": 0.0, "plant.cv2": 0.0})
    a, b = flexarm.Simulator(base), flexarm.Simulator(zero)
    rng = np.random.default_rng(3)
    for _ in range(5):
        y = a.state + rng.normal(0, 1e-2, a.n_state)
        np.testing.assert_array_equal(a.rhs(y), b.rhs(y))
    damped = flexarm.Simulator(base.replace(**{"plant.kv1": 1e-3}))
    assert not np.array_equal(a.rhs(y), damped.rhs(y))


@pytest.mark.parametrize("kv", [1e-4, 1e-3])
def test_kelvin_voigt_damping_is_stiffness_proportional(kv):
    """Every stiffness of the locked arm is bending stiffness, so Kelvin-Voigt damping with
    kv1 = kv2 is Rayleigh damping C = kv K: ζ_n = kv |λ_n|/2 for every mode, exactly (measured to
    5e-12); against the analytic clamped beam (tip mass ρ2 L2 on link 1) the two lowest modes of each
    link agree to the grid's frequency error (0.4 % and 2.4 % on link 1, 0.8 % and 4 % on link 2 at
    dx = 0.06)."""
    cfg = _locked(**{"plant.kv1": kv, "plant.kv2": kv})
    m = analysis.modes(cfg)
    mags = np.abs(m.growth + 1j * m.omega)
    np.testing.assert_allclose(m.zeta[:8], kv * mags[:8] / 2, rtol=1e-9)
    p = cfg.plant
    analytic = {1: analysis.clamped_free_frequencies(p.EI1, p.rho1, p.L1, 2, tip_mass=p.rho2 * p.L2 + p.m2 + p.mt),
                2: analysis.clamped_free_frequencies(p.EI2, p.rho2, p.L2, 2, tip_mass=p.mt)}
    undamped = analysis.modes(_locked())
    for link, w in analytic.items():
        k0, k = _link_modes(undamped, link)[:2], _link_modes(m, link)[:2]
        np.testing.assert_allclose(undamped.omega[k0], w, rtol=0.05)         # the grid's frequency error
        np.testing.assert_allclose(mags[k], undamped.omega[k0], rtol=1e-9)   # |λ| is the undamped ω
        np.testing.assert_allclose(m.zeta[k], kv * w / 2, rtol=0.05)         # so ζ has the grid's error


def test_viscous_damping_of_a_clamped_beam_is_mass_proportional():
    """Link 2 alone (θ2 = 90°, negligible payload): every mass is distributed and damped, so
    ζ_n = cv/(2 ρ ω_n); measured within 3.3e-5 (the 1e-6 kg payload is the undamped rest), and with
    Kelvin-Voigt damping added the two add up."""
    for kv, cv in [(0.0, 0.05), (1e-4, 0.05)]:
        m = analysis.modes(_locked(**{"plant.kv2": kv, "plant.cv2": cv}))
        k = _link_modes(m, 2)[:2]
        mags = np.abs(m.growth[k] + 1j * m.omega[k])
        np.testing.assert_allclose(m.zeta[k], kv * mags / 2 + cv / (2 * 0.2 * mags), rtol=1e-4)


def test_the_log_decrement_of_a_free_vibration_is_the_modal_damping():
    """Link 2 deflected in its static tip-load shape and let go: the peaks of u2(L2) decay at
    ζ ω of its first mode (measured ζ = 0.003319 from the decay against 0.003320 from the modes)."""
    cfg = _locked(**{"plant.kv2": 1e-4, "plant.cv2": 0.02, "time.duration": 8.0, "time.record_every": 5e-4})
    m = analysis.modes(cfg)
    k = _link_modes(m, 2)[0]
    sim = flexarm.Simulator(cfg)
    y = sim.state.copy()
    y[1] = math.pi / 2
    x = np.asarray(sim._core.x2)[1:] / cfg.plant.L2
    y[sim.layout["u2"]] = 1e-3 * x ** 2 * (3 - x)
    sim.set_state(y)
    res = sim.run()
    tip = res.tip[:, 1]
    i = np.flatnonzero((tip[1:-1] > tip[:-2]) & (tip[1:-1] >= tip[2:]) & (tip[1:-1] > 0)) + 1
    late = res.t[i] > 0.5                     # after the higher modes have died out
    slope = np.polyfit(res.t[i][late], np.log(tip[i][late]), 1)[0]
    assert -slope / m.omega[k] == pytest.approx(m.zeta[k], rel=2e-3)


def test_kelvin_voigt_damping_lowers_the_explicit_limit_and_it_is_still_enforced():
    """The stencil's top mode with c = kv ω² is stable only for dt² ω² + 2 dt c <= 4: kv = 1e-4 s takes
    the nominal limit from 4.29e-4 s to 3.41e-4 s; the set-up test refuses a step above it, runs below
    it stay bounded and runs above it blow up."""
    cfg = paper_config().replace(**{"plant.kv1": 1e-4, "plant.kv2": 1e-4, "time.integrator": "explicit"})
    limit = flexarm.Simulator(cfg, check_stability=False).stability_limit()
    undamped = flexarm.Simulator(paper_config().replace(**{"time.integrator": "explicit"}),
                                 check_stability=False).stability_limit()
    assert limit < 0.85 * undamped          # measured 3.41e-4 s against 4.29e-4 s
    short = {"time.duration": 0.01}
    with pytest.raises(ValueError, match="stability limit"):
        flexarm.Simulator(cfg.replace(**dict(short, **{"time.dt": 1.05 * limit, "time.record_every": 1.05 * limit})))
    assert not analysis.blows_up(cfg, 0.99 * limit, horizon=0.05)
    assert analysis.blows_up(cfg, 1.05 * limit, horizon=0.05)
    # on a fine grid the structured analysis uses the damped stencil bound (conservative, within 1.2e-3)
    fine = cfg.replace(**{"grid.dx": 0.012})
    sim = _core.Simulator(fine.to_dict(), False)
    structured, dense = sim.stability_limit("structured"), sim.stability_limit("dense")
    assert 0.0 < 1 - structured / dense < 1.2e-3


def test_damping_fields_are_validated():
    for name in ("plant.kv1", "plant.kv2", "plant.cv1", "plant.cv2"):
        with pytest.raises(flexarm.ConfigError, match=rf"{name} = -1.0 is out of range: expected .*>= 0"):
            paper_config().replace(**{name: -1.0})
        with pytest.raises(ValueError, match=rf"{name} = -1 is out of range"):
            _core.validate_config({"plant": {name.split(".")[1]: -1.0}})


def test_the_balances_from_records_account_for_the_recorded_dissipation(tmp_path):
    """A damped run records D (W), the twin's dissipation at each record; the energy balance from the
    records closes at second order with it and misses by ∫ D dt without it; a file written before D
    was recorded (NaN) is refused for a damped run."""
    from flexarm import reference

    balances, misses = [], []
    for dt in (1e-3, 5e-4):
        cfg = paper_config().replace(**{"controller.kind": "none", "time.duration": 0.5, "time.dt": dt,
                                        "time.record_every": dt, "plant.kv1": 2e-3, "plant.cv2": 0.4})
        sim = flexarm.Simulator(cfg, check_stability=False)
        y, lay = sim.state.copy(), sim.layout
        y[lay["u1"]] = 0.02 * np.linspace(0, 1, lay["u1"].stop - lay["u1"].start + 1)[1:] ** 2
        y[lay["dtheta"]] = [0.5, -0.8]
        sim.set_state(y)
        res = sim.run()
        model = reference.build_model(cfg)
        assert res.dissipation[0] == pytest.approx(reference.dissipation(model, y), rel=1e-12)
        assert np.all(res.dissipation >= 0) and res.dissipation.max() > 0
        assert np.all(res.disturbance_power == 0)
        eb = analysis.energy(res)
        balances.append(np.max(np.abs(eb.balance)))
        lost = np.concatenate(([0.0], np.cumsum(0.5 * (res.dissipation[1:] + res.dissipation[:-1]) * np.diff(res.t))))
        misses.append(np.max(np.abs(eb.balance - lost)))       # the balance if D were left out
    assert 1.8 < np.log2(balances[0] / balances[1]) < 2.3, balances
    assert balances[1] < 0.05 * misses[1], (balances, misses)  # the dissipation is what closes it
    res.save(tmp_path / "r.npz")
    with np.load(tmp_path / "r.npz") as data:
        kept = {k: data[k] for k in data.files if k != "dissipation"}
    # a file written before dissipation (and time.record) were recorded: its configuration lacks time.record
    kept["config_toml"] = np.array("\n".join(line for line in str(kept["config_toml"]).splitlines()
                                              if not line.startswith("record =")))
    np.savez(tmp_path / "old.npz", **kept)
    old = flexarm.Results.load(tmp_path / "old.npz")
    assert np.isnan(old.dissipation).all()
    for fn in (analysis.energy, analysis.lyapunov_rate):
        with pytest.raises(ValueError, match=r"structural damping \(plant.kv1 = 0.002, plant.cv2 = 0.4\) but its "
                                             r"records hold no dissipation"):
            fn(old)


def test_the_energy_balance_with_kelvin_voigt_damping_on_link_2_closes_with_the_recorded_root_moment():
    """kv2 > 0: link 2's root moment EI2 (u2'' + kv2 u2_t'')(0) reads the node rates, which runs do not
    record; the recorded root_moment holds it, and the balance closes at second order with it
    (measured: 3.8e-4, 9.5e-5 J at dt = 1e-3, 5e-4 s), where leaving the Kelvin-Voigt part of the root
    moment out misses by 1.3e-3 J at both steps; without root_moment in the records energy() refuses kv2
    and names it."""
    balances, misses = [], []
    for dt in (1e-3, 5e-4):
        cfg = paper_config().replace(**{"controller.kind": "none", "time.duration": 0.5, "time.dt": dt,
                                        "time.record_every": dt, "plant.kv2": 2e-3, "plant.kv1": 1e-3})
        sim = flexarm.Simulator(cfg, check_stability=False)
        y, lay = sim.state.copy(), sim.layout
        y[lay["u2"]] = -0.03 * np.linspace(0, 1, lay["u2"].stop - lay["u2"].start + 1)[1:] ** 2
        y[lay["dtheta"]] = [0.5, -0.8]
        sim.set_state(y)
        res = sim.run()
        eb = analysis.energy(res)
        balances.append(np.max(np.abs(eb.balance)))
        h2 = float(res.x2[1] - res.x2[0])
        elastic = np.array([2 * u[1] / h2 ** 2 for u in res.u2])  # κ2_0 without the Kelvin-Voigt part
        without = -(res.dtheta[:, 0] + res.dtheta[:, 1]) * cfg.plant.EI2 * elastic
        gap = np.concatenate(([0.0], np.cumsum(0.5 * np.diff(res.t) * ((without - eb.root_moment)[1:]
                                                                       + (without - eb.root_moment)[:-1]))))
        misses.append(np.max(np.abs(gap)))
    assert 1.8 < np.log2(balances[0] / balances[1]) < 2.3, balances   # closes at second order ...
    assert abs(np.log2(misses[0] / misses[1])) < 0.05 and balances[1] < 0.1 * misses[1]  # ... what it omits, not
    kept = [f for f in res.recorded if f not in ("root_moment", "t", "x1", "x2")]
    res = flexarm.Simulator(paper_config().replace(**{"time.duration": 0.05, "plant.kv2": 1e-3,
                                                      "time.record": kept})).run()
    with pytest.raises(ValueError, match=r"plant.kv2 = 0.001 needs the recorded root_moment in energy\(\)"):
        analysis.energy(res)
    assert np.isfinite(analysis.lyapunov_rate(res).mismatch).all()
