"""Tests of the NumPy twin (flexarm.reference): the discrete model, its integrators and interface."""
from __future__ import annotations

import math

import numpy as np
import pytest

from flexarm.config import comparison_config, paper_config
from flexarm import reference as ref

NOMINAL_LIMIT = 4.29e-4      # s, docs/model.md §6
COMPARISON_LIMIT = 1.44e-4   # s


def random_state(model: ref.Model, rng: np.random.Generator) -> np.ndarray:
    """A generic state of realistic magnitude (angles ~1 rad, deflections ~1 cm, rates ~1)."""
    lay = ref.state_layout(model)
    y = rng.normal(size=model.n_state)
    y[lay["u1"]] *= 0.01
    y[lay["u2"]] *= 0.01
    y[lay["psi"]] *= 0.05
    y[lay["I"]] *= 0.1
    if model.K:
        y[lay["W"]] = 0.5 + 0.2 * rng.normal(size=model.K)
    return y


def acceleration_part(model: ref.Model, ydot: np.ndarray) -> np.ndarray:
    return ydot[model.npos:2 * model.npos]


# --------------------------------------------------------------------------------- closed loop
@pytest.mark.parametrize("tip_moment", ["free", "rotary"])
@pytest.mark.parametrize("kind", ["rbf", "boundary"])
def test_plant_plus_controller_is_the_closed_loop(kind, tip_moment):
    """Substituting (31)-(34) into (9), (10), (12), (15), (7), (8) gives (44)-(50)."""
    cfg = paper_config().replace(**{"controller.kind": kind, "plant.tip_moment": tip_moment})
    model = ref.build_model(cfg)
    rng = np.random.default_rng(20200)
    for _ in range(20):
        y = random_state(model, rng)
        acc = acceleration_part(model, ref.rhs(model, y))
        closed = ref.closed_loop_accelerations(cfg, y)
        scale = np.max(np.abs(acc))
        np.testing.assert_allclose(closed, acc, rtol=1e-9, atol=1e-9 * scale)


def test_closed_loop_needs_a_boundary_controller():
    with pytest.raises(ValueError, match="controller.kind"):
        ref.closed_loop_accelerations(paper_config().replace(**{"controller.kind": "pd"}),
                                      np.zeros(ref.build_model(paper_config()).n_state))


# --------------------------------------------------------------------------------- initial state
def test_rhs_at_the_initial_state_gives_the_analytic_accelerations():
    cfg = paper_config()
    sim = ref.Simulator(cfg)
    m = sim.model
    y0 = sim.state.copy()
    assert np.all(y0[sim.layout["W"]] == np.asarray(cfg.controller.W0))
    ydot = sim.rhs(y0)
    lay = sim.layout
    dd1 = m.k1 * m.theta1d / m.Jm1
    dd2 = (m.Jt1 + m.Jm2) / (m.Jt1 * m.Jm2) * m.k3 * m.theta2d
    assert dd1 == pytest.approx(1500.0, rel=1e-14)
    assert dd2 == pytest.approx(4000.0, rel=1e-14)
    acc = ydot[lay["rates"]]
    np.testing.assert_allclose(acc[:2], [dd1, dd2], rtol=1e-14)
    # no curvature, no tip velocity: the beams only follow the rigid-body motion
    np.testing.assert_allclose(ydot[lay["v1"]], -m.x1[1:] * dd1, rtol=1e-13, atol=1e-12)
    np.testing.assert_allclose(ydot[lay["v2"]], -m.x2[1:] * (dd1 + dd2), rtol=1e-13, atol=1e-12)
    assert np.all(ydot[lay["q"]] == 0.0)
    assert np.all(ydot[lay["I"]] == 0.0)
    # (41): Ẇ = α (a - â) Φ with a = m2 at θ2 = 0
    phi = ref.rbf_phi(np.array([-m.theta1d, -m.theta2d, 0, 0, 0, 0]), m.centers, m.sigma)
    a_hat = float(m.W0 @ phi)
    np.testing.assert_allclose(ydot[lay["W"]], m.alpha * (m.m2 - a_hat) * phi, rtol=1e-14)
    inp = sim.inputs(y0)
    assert inp["tau1"] == pytest.approx(300.0) and inp["tau2"] == pytest.approx(600.0)
    assert inp["a"] == m.m2 and inp["a_hat"] == pytest.approx(a_hat, rel=1e-15)
    assert sim.lyapunov(y0) == pytest.approx(375.0, rel=1e-14)    # ½ k1 θ1d² + ½ k3 θ2d²


def test_rbf_phi_is_the_gaussian_of_each_centre():
    centers = np.array([[0.0] * 6, [1.0, 0, 0, 0, 0, 2.0]])
    sigma = np.array([1.0, 2.0])
    p = np.array([1.0, 0, 0, 0, 0, 0])
    expected = [math.exp(-1.0 / 2.0), math.exp(-(0.0 + 4.0) / 8.0)]
    np.testing.assert_allclose(ref.rbf_phi(p, centers, sigma), expected, rtol=1e-15)


# --------------------------------------------------------------------------------- the discrete beam
def _decoupled_config(dx=0.06):
    """No control, (almost) immovable joints, (almost) massless joint 2 and payload."""
    return paper_config().replace(**{"controller.kind": "none", "plant.Jm1": 1e9, "plant.Jm2": 1e9,
                                     "plant.m2": 1e-12, "plant.mt": 1e-12, "grid.dx": dx})


def _link_stiffness(sim, link, theta2=None):
    """-d(ü_link)/d(u_link) at rest, and the lumped masses; link 2 at θ2 = π/2 (by default for link 2),
    where cos θ2 = 0 decouples its root from the link-1 tip (at θ2 = 0 the root shear of link 2 drives
    the link-1 tip, which carries link 2's root half cell, docs/model.md §5, and at π/2 it carries the
    axial mass rho2 L2 of link 2 instead, a of (17))."""
    m = sim.model
    y = np.zeros(sim.n_state)
    y[1] = (0.0 if link == 1 else math.pi / 2) if theta2 is None else theta2
    J = sim.jacobian(y)
    K = -J[sim.layout[f"v{link}"], sim.layout[f"u{link}"]]
    N, h, rho = (m.N1, m.h1, m.rho1) if link == 1 else (m.N2, m.h2, m.rho2)
    c, s = math.cos(y[1]), math.sin(y[1])
    tip_mass = (m.rho2 * m.L2 * s * s + m.m2 + m.mt * s * s + m.rho2 * m.h2 / 2 * c * c) if link == 1 else m.mt
    mass = np.full(N, rho * h)
    mass[-1] = rho * h / 2 + tip_mass          # the half cell at the tip
    return K, mass


@pytest.mark.parametrize("link", [1, 2])
def test_free_beam_stiffness_is_symmetric_with_the_lumped_mass(link):
    sim = ref.Simulator(_decoupled_config())
    K, mass = _link_stiffness(sim, link)
    S = mass[:, None] * K
    assert np.max(np.abs(S - S.T)) <= 1e-12 * np.max(np.abs(S))
    assert np.all(np.linalg.eigvalsh(0.5 * (S + S.T)) > 0.0)


@pytest.mark.parametrize("link", [1, 2])
def test_clamped_free_frequency_converges_at_second_order(link):
    """Each link, alone (θ2 = π/2 decouples them), against the analytic clamped beam with its tip mass:
    none for link 2 (mt ≈ 0), the axial mass rho2 L2 of link 2 for link 1 (a of (17) at θ2 = π/2)."""
    from flexarm.analysis import clamped_free_frequencies

    errors = []
    for dx in (0.06, 0.03, 0.015):
        sim = ref.Simulator(_decoupled_config(dx))
        m = sim.model
        K, _ = _link_stiffness(sim, link, theta2=math.pi / 2)
        omega = math.sqrt(float(np.min(np.linalg.eigvals(K).real)))
        L, EI, rho = (m.L1, m.EI1, m.rho1) if link == 1 else (m.L2, m.EI2, m.rho2)
        tip = m.rho2 * m.L2 + m.m2 + m.mt if link == 1 else m.mt
        errors.append(abs(omega / float(clamped_free_frequencies(EI, rho, L, count=1, tip_mass=tip)[0]) - 1.0))
    assert errors[0] < 1e-2
    orders = [math.log2(errors[i] / errors[i + 1]) for i in range(2)]
    assert all(1.8 < p < 2.2 for p in orders), orders


# --------------------------------------------------------------------------------- Lyapunov
def _rate70(m, y, half_cell=True):
    """(70) without its network terms: -k2 ė1² - k4 ė2² - (k5 â + ½ (ȧ + μ̇)) ż1E² - k6 ż2E², with μ the
    mass of link 2's root half cell that link 1's tip carries (docs/model.md §5, §7)."""
    st, sig, kin, inp = ref.evaluate(m, y)
    mu_dot = ref.root_half_cell(m, st)[1] if half_cell else 0.0
    return (-m.k2 * st.dtheta1 ** 2 - m.k4 * st.dtheta2 ** 2
            - (m.k5 * inp.a_hat + 0.5 * (kin.a_dot + mu_dot)) * kin.z1E_dot ** 2 - m.k6 * kin.z2E_dot ** 2)


def _dV_along_F(m, y, V):
    F = ref.rhs(m, y)
    eps = 1e-6
    return (V(m, y + eps * F) - V(m, y - eps * F)) / (2 * eps)


@pytest.mark.parametrize("kind", ["rbf", "boundary"])
@pytest.mark.parametrize("tip", ["free", "rotary"])
def test_discrete_dissipation_identity(kind, tip):
    """dV/dt along F is exactly (70) without its network terms, at any state, for the discrete V whose
    kinetic energy uses the plant's lumped masses (none at the link roots)."""
    cfg = paper_config().replace(**{"controller.kind": kind, "plant.tip_moment": tip})
    m = ref.build_model(cfg)
    rng = np.random.default_rng(7)
    for _ in range(5):
        y = random_state(m, rng)
        dV, rate = _dV_along_F(m, y, ref.lyapunov), _rate70(m, y)
        if tip == "free":
            assert dV == pytest.approx(rate, rel=1e-7, abs=1e-7 * abs(rate))
        else:  # rotary tips store energy in Jt (θ̇ + ψ̇)²/2 that V does not count: report, do not assert
            assert np.isfinite(dV)


@pytest.mark.parametrize("kind", ["rbf", "boundary"])
@pytest.mark.parametrize("damping", [{"plant.kv1": 2e-3, "plant.kv2": 1e-3},
                                     {"plant.cv1": 0.3, "plant.cv2": 0.5},
                                     {"plant.kv1": 1e-3, "plant.kv2": 3e-3, "plant.cv1": 0.2, "plant.cv2": 0.1}],
                         ids=["kelvin-voigt", "viscous", "both"])
def test_with_structural_damping_the_identity_loses_exactly_the_dissipation(kind, damping):
    """dV/dt = (70) - D at any state, D = reference.dissipation (Kelvin-Voigt on the strain weights,
    drag on the lumped masses); without D the identity misses by D (docs/model.md §7)."""
    cfg = paper_config().replace(**dict(damping, **{"controller.kind": kind}))
    m = ref.build_model(cfg)
    rng = np.random.default_rng(11)
    for _ in range(5):
        y = random_state(m, rng)
        dV, rate, D = _dV_along_F(m, y, ref.lyapunov), _rate70(m, y), ref.dissipation(m, y)
        assert D > 0
        assert dV == pytest.approx(rate - D, rel=1e-7, abs=1e-7 * (abs(rate) + D))
        assert abs(dV - rate) > 1e-3 * D


@pytest.mark.parametrize("channel", ["tau1", "tau2", "f1", "f2", "q1", "q2"])
def test_with_disturbances_the_identity_gains_exactly_their_power(channel):
    """dV/dt = (70) - D + P_d at any state and time, P_d = reference.disturbance_power: each load times
    the velocity it works on, less what C carries of link 2's loads to link 1's tip (docs/model.md §7);
    without P_d the identity misses by P_d. A sine with damping, at two times (D2 ≠ 0 at the second)."""
    cfg = paper_config().replace(**{"controller.kind": "boundary", "plant.kv2": 1e-3, "plant.cv1": 0.2,
                                    f"disturbance.{channel}_kind": "sine", f"disturbance.{channel}_amplitude": 0.8,
                                    f"disturbance.{channel}_frequency": 3.0, f"disturbance.{channel}_phase": 0.4,
                                    f"disturbance.{channel}_time": 0.05})
    m = ref.build_model(cfg)
    rng = np.random.default_rng(13)
    for t in (0.2, 0.9):
        y = random_state(m, rng)
        F = ref.rhs(m, y, t)
        eps = 1e-6
        dV = (ref.lyapunov(m, y + eps * F) - ref.lyapunov(m, y - eps * F)) / (2 * eps)
        rate, D, P = _rate70(m, y), ref.dissipation(m, y), ref.disturbance_power(m, y, t)
        assert abs(P) > 1e-3 and D > 0
        assert dV == pytest.approx(rate - D + P, rel=1e-7, abs=1e-7 * (abs(rate) + D + abs(P)))
        assert abs(dV - (rate - D)) > 1e-3 * abs(P)
    assert ref.disturbance_power(m, y, 0.01) == 0.0            # before the onset


def test_without_the_root_half_cell_the_identity_breaks():
    """Why link 2's root half cell is in V (trapezoid weight h2/2) and in the tip equation of link 1:
    dropping it from V leaves dV/dt short of (70) by the power of that cell, rho2 (h2/2) ż2(0) d/dt ż2(0),
    which is not round-off."""
    cfg = paper_config()
    m = ref.build_model(cfg)
    rng = np.random.default_rng(11)
    gaps = []
    for _ in range(5):
        y = random_state(m, rng)
        F = ref.rhs(m, y)
        root = lambda yy: (ref.kinematics(m, ref.unpack_state(m, yy)).z1E_dot
                           * math.cos(ref.unpack_state(m, yy).theta2))  # ż2(0)

        def V_without(mm, yy):
            return ref.lyapunov(mm, yy) - 0.5 * mm.rho2 * (mm.h2 / 2) * root(yy) ** 2

        eps = 1e-6
        root_rate = (root(y + eps * F) - root(y - eps * F)) / (2 * eps)
        dV = _dV_along_F(m, y, V_without)
        rate = _rate70(m, y)
        half_cell = m.rho2 * m.h2 / 2 * root(y) * root_rate
        assert dV == pytest.approx(rate - half_cell, rel=1e-7, abs=1e-7 * abs(rate))
        gaps.append(abs(half_cell / rate))
    assert max(gaps) > 1e-3  # the gap is not round-off


def test_trapezoidal_run_keeps_V_non_increasing():
    cfg = paper_config().replace(**{"time.duration": 0.5, "time.record_every": 5e-4})
    res = ref.Simulator(cfg).run()
    assert len(res) == 1001
    V = res.V
    assert V[0] == pytest.approx(375.0)
    rise = float(np.max(np.diff(V)))
    assert rise <= 1e-6 * V[0], f"V rose by {rise:.3g} J in one step"
    assert V[-1] < 0.5 * V[0]
    d = res.diagnostics
    assert d["jacobian_updates"] >= 1
    assert 1 <= d["max_newton_iterations"] <= ref.NEWTON_MAX_ITERATIONS
    assert d["newton_iterations"] >= d["steps"] == 1000


# --------------------------------------------------------------------------------- stability
@pytest.mark.parametrize("make, expected", [(paper_config, NOMINAL_LIMIT),
                                            (comparison_config, COMPARISON_LIMIT)])
def test_explicit_stability_limit(make, expected):
    sim = ref.Simulator(make())
    limit = sim.stability_limit()
    assert limit == pytest.approx(expected, rel=0.01)
    assert sim.stability_limit() is limit or sim.stability_limit() == limit   # cached
    J0 = sim.jacobian(ref.initial_state(sim.model))
    assert ref.spectral_radius(sim.model, J0, limit) <= 1 + ref.STABILITY_TOL
    assert ref.spectral_radius(sim.model, J0, limit * (1 + 1e-5)) > 1 + ref.STABILITY_TOL


@pytest.mark.parametrize("make", [paper_config, comparison_config])
def test_explicit_step_test_agrees_with_the_limit(make):
    sim = ref.Simulator(make())
    limit = sim.stability_limit()
    J0 = sim.jacobian(ref.initial_state(sim.model))
    assert ref.explicit_stable(sim.model, J0, 0.999 * limit)
    assert not ref.explicit_stable(sim.model, J0, 1.001 * limit)


def test_explicit_scheme_refuses_the_papers_dt():
    cfg = paper_config().replace(**{"time.integrator": "explicit", "time.dt": 5e-4})
    with pytest.raises(ValueError, match=r"time\.dt") as info:
        ref.Simulator(cfg)
    message = str(info.value)
    assert "0.0005" in message
    assert "0.000429" in message


def test_explicit_blow_up_is_detected():
    limit = ref.Simulator(paper_config()).stability_limit()
    dt = 1.5 * limit
    cfg = paper_config().replace(**{"time.integrator": "explicit", "time.dt": dt,
                                    "time.record_every": 10 * dt, "time.duration": 2.0})
    sim = ref.Simulator(cfg, check_stability=False)
    with pytest.raises(ref.NumericalInstabilityError) as info:
        sim.run()
    err = info.value
    assert isinstance(err, RuntimeError)
    assert err.component in ref.component_names(sim.model)
    assert not (abs(err.value) <= ref.BLOWUP_LIMIT)
    assert 0 < err.step == sim.steps
    assert err.time == pytest.approx(err.step * dt, rel=1e-12)
    assert err.time < 0.5
    assert f"step {err.step}" in str(err) and err.component in str(err)
    assert err.partial_results is not None and len(err.partial_results) >= 1


def test_explicit_run_below_the_limit_tracks_the_target():
    cfg = paper_config().replace(**{"time.integrator": "explicit", "time.dt": 4e-4,
                                    "time.record_every": 4e-3, "time.duration": 0.4})
    res = ref.Simulator(cfg).run()
    assert np.all(np.isfinite(res.V)) and res.V[-1] < res.V[0]
    assert res.diagnostics["integrator"] == "explicit"
    assert res.diagnostics["newton_iterations"] == 0


# --------------------------------------------------------------------------------- interface
def test_state_views_layout_and_set_state():
    sim = ref.Simulator(paper_config())
    m = sim.model
    assert sim.n_state == 2 * m.npos + 2 + m.K == 58
    names = ref.component_names(m)
    assert len(names) == sim.n_state and names[-1] == "W[5]" and "du2[13]" in names
    covered = np.zeros(sim.n_state, dtype=int)
    for key in ("theta", "u1", "u2", "psi", "dtheta", "v1", "v2", "dpsi", "I", "W"):
        covered[sim.layout[key]] += 1
    assert np.all(covered == 1)
    sim.theta[:] = [0.1, 0.2]
    assert np.all(sim.state[:2] == [0.1, 0.2])
    sim.state[sim.layout["v2"]] = 3.0
    assert np.all(sim.v2 == 3.0)
    y = np.arange(sim.n_state, dtype=float)
    sim.set_state(y, time=1.25)
    assert sim.time == 1.25 and np.all(sim.state == y) and sim.state is not y
    assert sim.rhs(y) is not sim.state
    with pytest.raises(ValueError, match="shape"):
        sim.set_state(np.zeros(3))
    assert sim.W.shape == (6,) and sim.I.shape == (2,) and sim.u2.shape == (13,)
    assert ref.Simulator(paper_config().replace(**{"controller.kind": "pd"})).W.shape == (0,)


def test_recording_and_results():
    cfg = paper_config().replace(**{"time.duration": 0.05})
    sim = ref.Simulator(cfg)
    res = sim.run()
    assert len(res) == 11 and sim.steps == 100
    np.testing.assert_allclose(res.t, np.arange(11) * 5e-3, rtol=0, atol=1e-15)
    assert res.u1.shape == (11, 11) and res.u2.shape == (11, 14) and res.W.shape == (11, 6)
    assert np.all(res.u1[:, 0] == 0) and np.all(res.tip[:, 1] == res.u2[:, -1])
    np.testing.assert_allclose(res.x2, np.arange(14) * cfg.h2)
    assert res.tau[0, 0] == pytest.approx(300.0) and res.V[0] == pytest.approx(375.0)
    d = res.diagnostics
    assert d["backend"] == "numpy" and d["integrator"] == "trapezoidal" and d["steps"] == 100
    assert d["wall_time"] > 0 and d["dt"] == 5e-4
    assert set(d) >= {"stability_limit", "newton_iterations", "jacobian_updates",
                      "max_newton_iterations"}
    # a further run continues without repeating the last row
    more = sim.run(0.01)
    np.testing.assert_allclose(more.t, [0.055, 0.06], rtol=1e-12)
    assert sim.steps == 120


def test_writing_the_state_invalidates_the_cached_rhs():
    """The trapezoidal step must use F at the state actually stored, even after outside writes."""
    cfg = paper_config().replace(**{"time.duration": 0.01})
    a, b = ref.Simulator(cfg), ref.Simulator(cfg)
    a.step(3)
    b.step(3)
    a.state[0] += 1e-3
    y = b.state.copy()
    y[0] += 1e-3
    b.set_state(y)
    a.step(2)
    b.step(2)
    np.testing.assert_allclose(a.state, b.state, rtol=1e-9, atol=1e-9)


# --------------------------------------------------------------------------------- the adaptive law
def _extended_rate(m, y):
    """-k2 ė1² - k4 ė2² - (k5 ā + ½ (ȧ + μ̇)) ż1E² - k6 ż2E²: (70) with ā in place of â, ā the TRUE a (or,
    when only the payload is adapted, a with the fixed m̂2 for m2), which is what
    V + (m2 - m̂2)²/(2γ) + (mt - m̂t)²/(2γ) must obey along the adaptive law (docs/model.md §4)."""
    st, sig, kin, inp = ref.evaluate(m, y)
    mu_dot = ref.root_half_cell(m, st)[1]
    a_bar = kin.a if m.adapt_both else kin.a - (m.m2 - m.m2_hat)
    return (-m.k2 * st.dtheta1 ** 2 - m.k4 * st.dtheta2 ** 2
            - (m.k5 * a_bar + 0.5 * (kin.a_dot + mu_dot)) * kin.z1E_dot ** 2 - m.k6 * kin.z2E_dot ** 2)


@pytest.mark.parametrize("adapt", ["both", "payload"])
def test_the_adaptive_law_makes_the_extended_lyapunov_function_obey_the_true_mass_rate(adapt):
    cfg = paper_config().replace(**{"controller.kind": "adaptive", "controller.adapt": adapt,
                                    "controller.gamma": 0.5, "controller.m2_max": 5.0,
                                    "controller.mt_max": 5.0})
    m = ref.build_model(cfg)
    rng = np.random.default_rng(5)

    def extended(mm, yy):
        st = ref.unpack_state(mm, yy)
        m2_hat, mt_hat = (st.W[0], st.W[1]) if mm.adapt_both else (mm.m2_hat, st.W[0])
        return (ref.lyapunov(mm, yy) + (mm.m2 - m2_hat) ** 2 / (2 * mm.gamma)
                + (mm.mt - mt_hat) ** 2 / (2 * mm.gamma))

    for _ in range(5):
        y = random_state(m, rng)
        y[ref.state_layout(m)["W"]] = rng.uniform(0.3, 3.0, m.K)       # well inside the bounds
        dV, rate = _dV_along_F(m, y, extended), _extended_rate(m, y)
        assert dV == pytest.approx(rate, rel=1e-7, abs=1e-7 * abs(rate))


def test_the_adaptive_law_never_reads_the_oracle():
    cfg = paper_config().replace(**{"controller.kind": "adaptive"})
    m = ref.build_model(cfg)
    y = random_state(m, np.random.default_rng(2))
    st, sig, kin, _ = ref.evaluate(m, y)
    spoiled = kin._replace(a=1e3, a_dot=-1e3)
    a, b = ref.controller_adaptive(m, st, sig, kin), ref.controller_adaptive(m, st, sig, spoiled)
    assert a[:5] == b[:5] and np.array_equal(a.dW, b.dW)


@pytest.mark.parametrize("case", [paper_config, comparison_config])
def test_the_adaptive_estimates_only_rise_and_stay_below_their_bounds(case):
    """The gradient d m̂/dt = γ k5 ż1E² ∂â/∂m̂ is never negative: the estimates ratchet up from their
    initial values and stop at the smooth projection below the bounds, wherever the true masses are."""
    cfg = case().replace(**{"controller.kind": "adaptive", "controller.mt_hat": 1.0, "controller.gamma": 2.0})
    res = ref.Simulator(cfg.replace(**{"time.duration": 3.0})).run()
    m2_hat, mt_hat = res.W[:, 0], res.W[:, 1]
    assert np.all(np.diff(m2_hat) >= 0) and np.all(np.diff(mt_hat) >= 0)
    assert m2_hat[-1] > m2_hat[0] and mt_hat[-1] > mt_hat[0]
    assert np.all(m2_hat <= cfg.controller.m2_max) and np.all(mt_hat <= cfg.controller.mt_max)
