"""Physics evidence: natural frequencies, convergence orders, the Lyapunov rate (70), the explicit
stability limit and an independent ODE oracle.

Every number asserted here was measured (see each test's docstring for the measured values) and each
assertion fails when the physics or the discretisation is wrong: a wrong tip condition shifts the
frequencies and breaks the order, a wrong sign in the boundary law breaks (70), a wrong stability
limit misses the observed blow-up, an integrator bug breaks its order against the Radau oracle.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

import flexarm
from flexarm import analysis, reference
from flexarm.config import comparison_config, paper_config

DXS = (0.06, 0.03, 0.015)


# =====================================================================================================
# 1. Natural frequencies
# =====================================================================================================
def test_frequency_equation_classic_roots():
    """λ = βL of the clamped beam: bare 1+cos λ cosh λ = 0, and the limits of heavy tip loads.

    Bare: 1.8751041, 4.6940911, 7.8547574.  Tip mass m = ρL (μ = 1): λ1 = 1.24792 (the classic
    table value).  μ → ∞ (pinned tip): the higher roots tend to the clamped-pinned 3.9266023,
    7.0685835; j → ∞ (sliding tip): 2.3650204, 5.4978039; both (clamped-clamped): 4.7300408, 7.8532046.
    Heavy tip mass: ω1² → 3EI / (L³ (m + 33/140 ρL)) (Rayleigh, the static tip stiffness 3EI/L³).
    """
    lam = lambda **kw: np.sqrt(analysis.clamped_free_frequencies(1.0, 1.0, 1.0, **kw))  # noqa: E731
    np.testing.assert_allclose(lam(count=3), [1.8751040687, 4.6940911330, 7.8547574382], rtol=1e-10)
    assert analysis.frequency_determinant(1.8751040687119611) == pytest.approx(0.0, abs=1e-14)
    assert analysis.frequency_determinant(1.0) == pytest.approx(2 * (1 + math.cos(1) * math.cosh(1))
                                                                 / math.cosh(1) ** 2, rel=1e-14)
    assert lam(count=1, tip_mass=1.0)[0] == pytest.approx(1.24792, abs=2e-5)
    np.testing.assert_allclose(lam(count=3, tip_mass=1e8)[1:], [3.9266023, 7.0685835], rtol=1e-6)
    np.testing.assert_allclose(lam(count=3, tip_inertia=1e8)[1:], [2.3650204, 5.4978039], rtol=1e-6)
    np.testing.assert_allclose(lam(count=4, tip_mass=1e8, tip_inertia=1e8)[2:],
                               [4.7300408, 7.8532046], rtol=1e-6)
    m = 1e3
    omega1 = analysis.clamped_free_frequencies(2.0, 0.5, 0.7, count=1, tip_mass=m)[0]
    assert omega1 ** 2 == pytest.approx(3 * 2.0 / (0.7 ** 3 * (m + 33 / 140 * 0.5 * 0.7)), rel=1e-6)
    # tip loads only ever lower the frequencies
    bare = analysis.clamped_free_frequencies(4.0, 0.2, 0.8, 3)
    assert np.all(analysis.clamped_free_frequencies(4.0, 0.2, 0.8, 3, 2.0, 2.0) < bare)


def test_frequency_arguments_are_checked():
    """Bad beam data, an unknown link and too many modes are refused with the argument named."""
    with pytest.raises(ValueError, match="EI"):
        analysis.clamped_free_frequencies(-1.0, 0.2, 0.6)
    with pytest.raises(ValueError, match="tip_mass"):
        analysis.clamped_free_frequencies(1.0, 0.2, 0.6, tip_mass=float("nan"))
    with pytest.raises(ValueError, match="link"):
        analysis.natural_frequencies(paper_config(), 3)
    with pytest.raises(ValueError, match="count"):
        analysis.natural_frequencies(paper_config(), 1, count=11)


@pytest.mark.parametrize("tip_moment", ["free", "rotary"])
@pytest.mark.parametrize("link", [1, 2])
def test_assembled_stiffness_is_the_twins_beam_force(link, tip_moment):
    """K q equals the beam forces of the NumPy twin's curvature/moment/stencil functions (docs/model.md §5).

    M ü = -K q with (K q)_j = h S_j inside, -(M_N - M_{N-1})/h at the tip, M_N for ψ: K is the
    Hessian of U = ½ EI Σ w_j κ_j² (trapezoid weights), symmetric and positive definite.
    """
    cfg = paper_config().replace(**{"plant.tip_moment": tip_moment})
    K, mass = analysis.beam_matrices(cfg, link)
    N, h, EI = (cfg.N1, cfg.h1, cfg.plant.EI1) if link == 1 else (cfg.N2, cfg.h2, cfg.plant.EI2)
    rotary = tip_moment == "rotary"
    assert K.shape == (N + rotary, N + rotary) and mass.shape == (N + rotary,)
    rng = np.random.default_rng(4)
    for _ in range(3):
        q = rng.normal(size=N + rotary)
        M = reference.moments(reference.curvature(q[:N], h, q[N] if rotary else None), EI)
        force = np.empty(N + rotary)
        force[:N - 1] = h * reference.stencil(M, h)
        force[N - 1] = -(M[N] - M[N - 1]) / h
        if rotary:
            force[N] = M[N]
        np.testing.assert_allclose(K @ q, force, rtol=1e-12, atol=1e-12 * np.max(np.abs(force)))
    np.testing.assert_array_equal(K, K.T)
    assert np.all(np.linalg.eigvalsh(K) > 0)


@pytest.mark.parametrize("tip_moment", ["free", "rotary"])
@pytest.mark.parametrize("link", [1, 2])
def test_frequencies_are_those_of_the_simulated_plant(link, tip_moment):
    """natural_frequencies == the eigenvalues of the twin's own linearisation with the joints held.

    Joints held by Jm1 = Jm2 = 1e9, no control, at θ2 = π/2: there cos θ2 = 0, so link 2's root does
    not move with link 1's tip (G3 = 0, C = 0 at rest), and link 1 carries the whole of link 2 as a
    tip mass, a = rho2 L2 + m2 + mt (17).  The (v, u) block of the FD Jacobian is -M⁻¹K.
    """
    cfg = paper_config().replace(**{"controller.kind": "none", "plant.Jm1": 1e9, "plant.Jm2": 1e9,
                                    "plant.tip_moment": tip_moment})
    sim = reference.Simulator(cfg)
    y = np.zeros(sim.n_state)
    y[1] = math.pi / 2
    J = sim.jacobian(y)
    lay = sim.layout
    pos = list(range(*lay[f"u{link}"].indices(sim.n_state)))
    vel = list(range(*lay[f"v{link}"].indices(sim.n_state)))
    if tip_moment == "rotary":
        pos.append(lay["psi"].start + link - 1)
        vel.append(lay["dpsi"].start + link - 1)
    omega2_sim = np.sort(np.linalg.eigvals(-J[np.ix_(vel, pos)]).real)
    p = cfg.plant
    tipped = cfg.replace(**{"plant.m2": p.rho2 * p.L2 + p.m2 + p.mt}) if link == 1 else cfg
    omega = analysis.natural_frequencies(tipped, link, count=len(pos))
    np.testing.assert_allclose(omega ** 2, omega2_sim, rtol=1e-6)


#: (link, tip_moment, changes) -- "bare" sets the tip mass to 1e-12 kg (the config needs m > 0).
FREQUENCY_CASES = {
    "link1-bare": (1, "free", {"plant.m2": 1e-12}),
    "link1-mass": (1, "free", {}),
    "link1-mass-inertia": (1, "rotary", {}),
    "link1-inertia": (1, "rotary", {"plant.m2": 1e-12}),
    "link2-bare": (2, "free", {"plant.mt": 1e-12}),
    "link2-mass": (2, "free", {}),
    "link2-mass-inertia": (2, "rotary", {}),
    "link2-inertia": (2, "rotary", {"plant.mt": 1e-12}),
}
#: Measured relative error of the first mode at dx = 0.06 (discrete below analytic in every case).
FIRST_MODE_ERROR_AT_0_06 = {
    "link1-bare": -8.37e-3, "link1-mass": -2.75e-3, "link1-mass-inertia": -5.82e-5,
    "link1-inertia": -3.00e-5, "link2-bare": -4.97e-3, "link2-mass": -1.54e-3,
    "link2-mass-inertia": -5.32e-5, "link2-inertia": -1.26e-5,
}


@pytest.mark.parametrize("case", sorted(FREQUENCY_CASES))
def test_discrete_frequencies_converge_at_second_order(case):
    """The three lowest discrete frequencies converge to the analytic ones at order 2 in h.

    Nominal plant (link 1: EI 3.5, ρ 0.2, L 0.6, m2 0.65, Jt1 0.6; link 2: EI 4, ρ 0.2, L 0.8, mt 2,
    Jt2 2); dx = 0.06, 0.03, 0.015 (h1 = dx; h2 = 0.8/13, 0.8/27, 0.8/53, orders use the actual h).
    Measured orders 1.90 ... 2.08 for all cases and modes (mode 3 on the coarsest pair is the lowest);
    first-mode errors at dx = 0.06 in FIRST_MODE_ERROR_AT_0_06 (0.84 % bare link 1, 0.27 % with m2,
    6e-5 with m2 and Jt1; 0.50 %, 0.15 %, 5e-5 for link 2).  Rotary inertia shifts the first mode
    by a factor 2-3, so it cannot be confused with a free tip.
    """
    link, tip_moment, changes = FREQUENCY_CASES[case]
    errors, widths = [], []
    for dx in DXS:
        cfg = paper_config().replace(**{"grid.dx": dx, "plant.tip_moment": tip_moment, **changes})
        p = cfg.plant
        EI, rho, L, m, Jt = ((p.EI1, p.rho1, p.L1, p.m2, p.Jt1) if link == 1
                             else (p.EI2, p.rho2, p.L2, p.mt, p.Jt2))
        exact = analysis.clamped_free_frequencies(EI, rho, L, 3, tip_mass=m,
                                                  tip_inertia=Jt if tip_moment == "rotary" else 0.0)
        errors.append(analysis.natural_frequencies(cfg, link, 3) / exact - 1.0)
        widths.append(cfg.h1 if link == 1 else cfg.h2)
    errors = np.array(errors)
    assert np.all(errors < 0), "lumped masses put the discrete frequencies below the analytic ones"
    assert errors[0, 0] == pytest.approx(FIRST_MODE_ERROR_AT_0_06[case], rel=0.02)
    assert np.all(np.abs(errors[0]) < 0.1)
    for mode in range(3):
        orders = analysis.error_orders(np.abs(errors[:, mode]), widths)
        assert np.all(np.abs(orders - 2.0) < 0.12), (mode, orders)


# =====================================================================================================
# 2. Convergence studies of the nominal run
# =====================================================================================================
def test_grid_convergence_of_the_key_outputs():
    """Nominal run (trapezoidal, dt = 5e-4, 15 s, records every 1 ms) on dx = 0.06, 0.03, 0.015.

    Measured                 dx = 0.06       0.03         0.015        order
    peak |u1(L1)| (m)        0.2048346       0.2044799    0.2043750    1.76
    peak |u2(L2)| (m)        0.3740167       0.3737518    0.3737070    2.56
    settling θ1 (s)          2.650022        2.648548     2.648161     1.93
    settling θ2 (s)          3.451220        3.451304     3.451131     (not monotone)
    â(15 s) (kg)             2.1794386       2.1794380    2.1794396    (not monotone)
    (With link 2's root half cell missing from link 1's tip, docs/model.md §5, the peaks were
    0.2047819, 0.2044544, 0.2043620 and 0.3740716, 0.3737782, 0.3737204 m.)
    The peaks and θ1's settling time converge at about second order.  θ2's settling time moves by
    < 2e-4 s (6e-5 relative) and does not converge monotonically; â at the end is a(θ2(15 s)), which
    tends to the grid-independent a(θ2d) = 2.17944 kg, so its grid dependence (1e-6) is noise.
    """
    study = analysis.grid_convergence(paper_config(), DXS)
    v, p = study.values, study.orders()
    assert study.info["h1"] == pytest.approx((0.06, 0.03, 0.015))
    for name, lo, hi in (("peak_tip_deflection_1", 1.6, 2.1), ("peak_tip_deflection_2", 2.0, 2.7),
                         ("settling_time_theta1", 1.7, 2.2)):
        assert lo < p[name][0] < hi, (name, p[name])
        d = np.abs(np.diff(v[name]))
        assert d[1] < d[0] / 3, (name, v[name])
    np.testing.assert_allclose(v["peak_tip_deflection_1"], [0.2048346, 0.2044799, 0.2043750], atol=2e-6)
    np.testing.assert_allclose(v["peak_tip_deflection_2"], [0.3740167, 0.3737518, 0.3737070], atol=2e-6)
    np.testing.assert_allclose(v["settling_time_theta1"], [2.650022, 2.648548, 2.648161], atol=2e-5)
    assert np.ptp(v["settling_time_theta2"]) < 3e-4
    np.testing.assert_allclose(v["settling_time_theta2"], 3.4512, atol=2e-4)
    s2 = math.sin(1.0) ** 2
    a_target = 0.2 * 0.8 * s2 + 0.65 + 2.0 * s2                                  # (17) at θ2d
    np.testing.assert_allclose(v["a_hat_final"], a_target, atol=5e-6)
    assert "order" in study.table()


def test_time_convergence_of_whole_runs():
    """Whole nominal runs (dx = 0.06, records every 2 ms) under time-step refinement.

    explicit, dt = 4e-4, 2e-4, 1e-4, 5e-5: first order, measured orders 0.88 ... 1.16
        peak |u1(L1)| 0.2047095 0.2047445 0.2047625 0.2047720 (orders 0.95, 0.93)
        settling θ1   2.650344  2.650184  2.650096  2.650056  (0.88, 1.10)
    trapezoidal, dt = 1e-3, 5e-4, 2.5e-4, 1.25e-4: the changes are tiny (peak |u1(L1)| moves by
    5e-6, 1.5e-7, 6.3e-7 m; settling θ1 by 1.1e-4, 3.6e-5, 8.7e-6 s) and their three-point orders are
    erratic (peak |u1(L1)| 5.1, -2.1; peak |u2(L2)| -0.01, 0.41; settling θ1 1.63, 2.06; settling θ2
    1.36, 1.92; â(15 s) 1.92, 0.56): the lightly damped flexible modes excited at t = 0 (ζ < 1e-3) run for seconds,
    and their phase error grows like ω³ dt² t, so whole-run outputs carry a ripple whose phase is not
    converged.  What is true and asserted: the changes shrink under refinement, the nominal dt is
    converged to 3e-6 (peaks) and 5e-5 s (settling), far below the grid error at dx = 0.06 (3e-4 m,
    1.5e-3 s), and Richardson-extrapolated explicit values (2 v(dt) - v(2 dt)) are closer to the finest
    trapezoidal ones than the raw explicit values (peak |u1(L1)|: 3e-7 against 9e-6 m).
    """
    cfg = paper_config()
    explicit = analysis.time_convergence(cfg, (4e-4, 2e-4, 1e-4, 5e-5), "explicit")
    orders = explicit.orders()
    for name in ("peak_tip_deflection_1", "peak_tip_deflection_2", "settling_time_theta1",
                 "settling_time_theta2"):
        assert np.all((0.8 < orders[name]) & (orders[name] < 1.25)), (name, orders[name])
    trap = analysis.time_convergence(cfg, (1e-3, 5e-4, 2.5e-4, 1.25e-4), "trapezoidal")
    tv, ev = trap.values, explicit.values
    for name in analysis.KEY_OUTPUTS:
        d = np.abs(np.diff(tv[name]))
        assert d[2] < d[0], (name, tv[name])
        extrapolated = 2 * ev[name][-1] - ev[name][-2]          # first order: Richardson
        raw = abs(ev[name][-1] - tv[name][-1])
        if raw > 1e-8 * abs(tv[name][-1]):                      # (â(15 s) differs by 1e-9 kg: noise)
            assert abs(extrapolated - tv[name][-1]) < 0.5 * raw, (name, extrapolated, tv[name])
    nominal, finest = tv["peak_tip_deflection_1"][1], tv["peak_tip_deflection_1"][-1]
    assert abs(nominal - finest) < 1e-5 * finest
    assert abs(tv["settling_time_theta1"][1] - tv["settling_time_theta1"][-1]) < 1e-4
    assert abs(tv["a_hat_final"][1] - tv["a_hat_final"][-1]) < 1e-6


def test_trajectory_orders_over_a_short_horizon():
    """θ1, θ2, u1(L1), u2(L2) over the first 0.05 s against a trapezoidal run at dt = 1e-6.

    Measured max errors over the records (every 1 ms) and orders:
    trapezoidal dt = 2.5e-4 ... 3.125e-5: θ2 2.3e-6, 5.6e-7, 1.4e-7, 3.5e-8 rad, orders 2.00 ± 0.02
    (at dt = 5e-4 the stiff layer of the t = 0 step is not resolved: order 1.94-2.07 to 2.5e-4);
    explicit dt = 2.5e-4 ... 3.125e-5: θ2 2.9e-4, 1.4e-4, 7.2e-5, 3.6e-5 rad, orders 1.000 ± 0.002.
    """
    cfg = paper_config()
    trap = analysis.trajectory_convergence(cfg, (2.5e-4, 1.25e-4, 6.25e-5, 3.125e-5), "trapezoidal",
                                           reference_dt=1e-6)
    for name, p in trap.orders().items():
        assert np.all(np.abs(p - 2.0) < 0.08), (name, p)
    assert trap.errors["theta2"][-1] < 5e-8
    explicit = analysis.trajectory_convergence(cfg, (2.5e-4, 1.25e-4, 6.25e-5, 3.125e-5), "explicit",
                                               reference_dt=1e-6)
    for name, p in explicit.orders().items():
        assert np.all(np.abs(p - 1.0) < 0.03), (name, p)
    # both schemes approach the same trajectory: the explicit error is its own, not the reference's
    assert explicit.errors["theta2"][-1] > 100 * trap.errors["theta2"][-1]


def test_the_explicit_scheme_integrates_the_law_state_at_its_own_order():
    """The explicit scheme advances the law's own first-order states (the RBF weights W, the tracking
    integrals, the adaptive estimate) by forward Euler beside the symplectic Euler step of the beam:
    both are first order, so the scheme's order is the state's. Measured over the first 0.05 s
    against the trapezoidal rule at dt = 1e-6 (max over the records every 1 ms) at dt = 2e-4, 1e-4,
    5e-5: W 9.6e-5, 4.8e-5, 2.4e-5 and â 5.7e-4, 2.9e-4, 1.4e-4 (orders 1.00); the trapezoidal rule
    integrates the same states at order 2 (W 1.7e-7, 4.5e-8, 1.2e-8)."""
    cfg = paper_config().replace(**{"time.duration": 0.05, "time.record_every": 1e-3})
    ref = flexarm.Simulator(cfg.replace(**{"time.dt": 1e-6})).run()
    orders = {}
    for scheme, dts in (("explicit", (2e-4, 1e-4, 5e-5)), ("trapezoidal", (2e-4, 1e-4, 5e-5))):
        errs = {"W": [], "a_hat": []}
        for dt in dts:
            r = flexarm.Simulator(cfg.replace(**{"time.integrator": scheme, "time.dt": dt})).run()
            for name in errs:
                errs[name].append(float(np.abs(getattr(r, name) - getattr(ref, name)).max()))
        orders[scheme] = {n: np.log2(np.array(e[:-1]) / np.array(e[1:])) for n, e in errs.items()}
        assert all(e[-1] > 0 for e in errs.values()), errs
    for name, p in orders["explicit"].items():
        assert np.all(np.abs(p - 1.0) < 0.1), (name, p)
    for name, p in orders["trapezoidal"].items():
        assert np.all(np.abs(p - 2.0) < 0.2), (name, p)


# =====================================================================================================
# 3. The Lyapunov function (65)-(68) and its rate (70)
# =====================================================================================================
def _recorded_every_step(tip_moment, dt, duration=3.0):
    """lyapunov_rate of the nominal run with the given tips and step, recorded at every step."""
    cfg = paper_config().replace(**{"plant.tip_moment": tip_moment, "time.dt": dt,
                                    "time.record_every": dt, "time.duration": duration})
    return analysis.lyapunov_rate(flexarm.Simulator(cfg).run())


def test_V_never_increases_and_its_rate_is_70_with_free_tips():
    """Free tips, trapezoidal, 3 s recorded every step.

    Measured (dt = 5e-4 | 2.5e-4): V 375 J → 0.360 J, decreasing at every step (largest change
    -4.0e-4 | -2.0e-4 J); dV/dt - (70) after the first 0.1 s: 1.7e-7 | 4.3e-8 of max |rate| (second
    order); the cumulative mismatch V(t) - V(0) - ∫(70) dt: 0.089 | 0.022 J, all of it from the stiff
    layer of the first milliseconds, where the rate jumps from 0 to 940 W.
    """
    coarse, fine = _recorded_every_step("free", 5e-4), _recorded_every_step("free", 2.5e-4)
    for run in (coarse, fine):
        assert run.V[0] == pytest.approx(375.0)
        assert run.max_increase <= 1e-12 * run.V[0]         # never increases, not even by round-off
        assert run.V[-1] < 1e-3 * run.V[0]
        assert np.all(run.rate <= 1e-12)                    # (70) is dissipative: k5 â + ½ ȧ > 0 here
    scale = np.max(np.abs(fine.rate))
    late = [np.max(np.abs(r.residual[r.t_mid > 0.1])) / scale for r in (coarse, fine)]
    assert late[1] < 1e-7
    assert 1.8 < math.log2(late[0] / late[1]) < 2.2, late
    drift = [np.max(np.abs(r.mismatch)) for r in (coarse, fine)]
    assert drift[1] < 0.03 and 1.8 < math.log2(drift[0] / drift[1]) < 2.2, drift


def test_rotary_tips_break_the_rate_identity_and_V_rises():
    """Rotary tips (docs/model.md §3): observed behaviour, recorded, not the paper's claim.

    3 s recorded every step: dV/dt - (70) after 0.1 s is 0.75 % of max |rate| at dt = 5e-4 and at
    2.5e-4 alike: a property of the model, not an integration error (the law (31)-(34) no longer
    cancels the tip moments u''(L) ≠ 0 that the rotary inertias carry).  Whole 15 s nominal run
    (records every 5 ms): V still decays (375 J → 1.7e-4 J) but rises in ~730 of 3000 record intervals
    from t ≈ 4.5 s on, by up to 2.8e-4 J (at t ≈ 4.7 s, where V ≈ 0.031 J), at both time steps.
    """
    coarse, fine = _recorded_every_step("rotary", 5e-4), _recorded_every_step("rotary", 2.5e-4)
    scale = np.max(np.abs(fine.rate))
    late = [np.max(np.abs(r.residual[r.t_mid > 0.1])) / scale for r in (coarse, fine)]
    assert min(late) > 1e-3, late                           # four orders above the free-tip residual
    assert late[0] / late[1] == pytest.approx(1.0, abs=0.05)  # does not shrink with dt
    for dt in (5e-4, 2.5e-4):
        cfg = paper_config().replace(**{"plant.tip_moment": "rotary", "time.dt": dt})
        run = analysis.lyapunov_rate(flexarm.Simulator(cfg).run())
        rises = np.flatnonzero(np.diff(run.V) > 0)
        assert run.max_increase > 1e-4, run.max_increase    # far above round-off (V ~ 0.03 J there)
        assert rises.size > 100 and run.t[rises[0]] > 3.0
        assert run.V[-1] < 1e-3                             # the run still converges


# =====================================================================================================
# 4. The explicit stability limit is where runs blow up
# =====================================================================================================
@pytest.mark.parametrize("name, factory, horizon", [
    ("nominal", paper_config, 0.1),
    ("comparison", comparison_config, 0.2),
    ("nominal-dx0.03", lambda: paper_config().replace(**{"grid.dx": 0.03}), 0.1),
])
def test_computed_stability_limit_is_where_runs_blow_up(name, factory, horizon):
    """Bisection (relative width 2e-4) on the explicit step at which a run blows up within the horizon.

    Measured: nominal 4.2930e-4 s computed vs 4.2955e-4 observed (+0.06 %); comparison 1.4422e-4 vs
    1.4475e-4 (+0.37 %: its limiting mode, the joint-2 rate k4 (Jt1+Jm2)/(Jt1 Jm2), grows only by
    about 2ε per step at dt = (1+ε) limit, so the 0.2 s horizon needs ε ~ 0.4 %, where a beam mode
    grows by ~2 sqrt(2ε)); dx = 0.03 9.8478e-5 vs 9.8497e-5 (+0.02 %).  The observed value can only be
    at or above the true limit (a run must grow to 1e6 within the horizon).
    """
    cfg = factory()
    limit = flexarm.Simulator(cfg).stability_limit()
    observed = analysis.stability_threshold(cfg, horizon=horizon, rtol=2e-4)
    assert 0.9995 * limit < observed < 1.01 * limit, (limit, observed)
    # the boundary is sharp on either side, and longer runs below it stay bounded
    assert analysis.blows_up(cfg, 1.02 * limit, horizon)
    assert not analysis.blows_up(cfg, 0.99 * limit, 5 * horizon)


@pytest.mark.parametrize("name, base, changes, border", [
    ("nominal", paper_config, {}, False),
    ("comparison, rotary tips", comparison_config, {"plant.tip_moment": "rotary"}, False),
    ("stiff joint-2 damping", paper_config, {"controller.k4": 5e4}, True),
    ("light rotary tip 1", paper_config, {"plant.Jt1": 1e-3, "plant.tip_moment": "rotary"}, True),
])
def test_the_structured_stability_analysis_agrees_with_the_dense_one(name, base, changes, border):
    """Border block + stencil bound (docs/model.md §6) against the dense eigen-analysis of the whole
    amplification matrix, dx = 0.012. Where the beam stencil limits the step, the structured limit
    is the bound h²/2 sqrt(ρ/EI) of the link with the smaller one, below the dense limit by the
    finite link's frequency deficit, about π²/(4 (N+1)²) (measured 5.4e-4 nominal, N2 = 67; 9.3e-4
    comparison, N = 50). Where a mode of the joints or the tips limits it (a stiff joint-2 damping
    loop, dt = 2/rate; a light rotary tip inertia), the border block finds it: measured +3e-13 and
    +2e-5. At dx = 0.006 (478 states) it takes 0.07 s against 6.7 s (bench/RESULTS.md)."""
    cfg = base().replace(**dict(changes, **{"grid.dx": 0.012, "time.integrator": "explicit"}))
    from flexarm import _core

    sim = _core.Simulator(cfg.to_dict(), False)
    dense, structured = sim.stability_limit("dense"), sim.stability_limit("structured")
    p = cfg.plant
    stencil = min(0.5 * (p.L1 / cfg.N1) ** 2 * math.sqrt(p.rho1 / p.EI1),
                  0.5 * (p.L2 / cfg.N2) ** 2 * math.sqrt(p.rho2 / p.EI2))
    if border:
        assert structured < 0.99 * stencil and abs(structured / dense - 1) < 1e-4, (structured, dense)
    else:
        N = cfg.N2 if stencil == 0.5 * (p.L2 / cfg.N2) ** 2 * math.sqrt(p.rho2 / p.EI2) else cfg.N1
        deficit = math.pi ** 2 / (4 * (N + 1) ** 2)
        assert structured == pytest.approx(stencil, rel=1e-12)
        assert 0.5 * deficit < dense / structured - 1 < 1.5 * deficit, (dense / structured - 1, deficit)


def test_fine_grids_use_the_structured_analysis_and_its_limit_is_where_runs_blow_up():
    """dx = 0.006 (478 states, above the dense analysis' 400): the run at 0.99 of the limit stays
    bounded, at 1.02 it blows up, and Simulator refuses the latter at set-up."""
    cfg = paper_config().replace(**{"grid.dx": 0.006, "time.integrator": "explicit"})
    assert cfg.n_state > 400
    limit = flexarm.Simulator(cfg, check_stability=False).stability_limit()
    assert limit == pytest.approx(0.5 * (0.8 / cfg.N2) ** 2 * math.sqrt(0.2 / 4.0), rel=1e-12)
    assert not analysis.blows_up(cfg, 0.99 * limit, horizon=0.02)
    assert analysis.blows_up(cfg, 1.02 * limit, horizon=0.004)
    run = {"time.duration": 0.001}
    with pytest.raises(ValueError, match="stability limit"):
        flexarm.Simulator(cfg.replace(**dict(run, **{"time.dt": 1.02 * limit, "time.record_every": 1.02 * limit})))
    flexarm.Simulator(cfg.replace(**dict(run, **{"time.dt": 0.99 * limit, "time.record_every": 0.99 * limit})))


# =====================================================================================================
# 5. An independent oracle: the NumPy twin's F under solve_ivp (Radau) against the C++ trapezoidal run
# =====================================================================================================
def test_trapezoidal_run_converges_to_the_radau_solution_of_the_twin():
    """0.02 s from the initial state; Radau rtol 1e-10, atol 1e-13 on flexarm.reference.rhs.

    Whole state at t = 0.02 s, C++ trapezoidal minus Radau, measured for dt = 1e-5 | 5e-6:
    θ 1.05e-11 | 2.6e-12 rad, u1 5.1e-9 | 1.3e-9 m, u2 1.5e-8 | 3.8e-9 m, θ̇ 2.0e-8 | 5.0e-9 rad/s,
    u̇ 5.0e-5 | 1.25e-5 m/s, I 4.7e-9 | 1.1e-9, W 3.5e-10 | 8.8e-11 kg: every group at order 2.00,
    i.e. the difference is the trapezoidal rule's own error, and the oracle's is below it.
    """
    horizon = 0.02
    sol = analysis.solve_ivp_reference(paper_config(), horizon, times=np.array([horizon]))
    y_ref = sol.y[:, -1]
    diffs = []
    for dt in (1e-5, 5e-6):
        cfg = paper_config().replace(**{"time.dt": dt, "time.duration": horizon,
                                        "time.record_every": horizon})
        sim = flexarm.Simulator(cfg)
        sim.step(int(round(horizon / dt)))
        diffs.append(sim.state - y_ref)
    lay = sol.layout
    bounds = {"theta": 4e-12, "u1": 2e-9, "u2": 5e-9, "dtheta": 8e-9, "v1": 1e-5, "v2": 2e-5,
              "I": 2e-9, "W": 2e-10}
    for group, bound in bounds.items():
        coarse, fine = (float(np.max(np.abs(d[lay[group]]))) for d in diffs)
        assert fine < bound, (group, fine)
        assert 1.9 < math.log2(coarse / fine) < 2.1, (group, coarse, fine)


# ------------------------------------------------------------------------- the assembled arm's modes
def _locked_arm_frequencies(dx, theta2, count=4):
    """The lowest ``count`` natural frequencies (rad/s) of the whole arm, joints locked (huge hub and
    joint-2 inertias), no control, linearised at rest with link 2 at ``theta2``: both links and the
    tip masses coupled through link 1's tip (docs/model.md §5)."""
    cfg = comparison_config().replace(**{"controller.kind": "none", "grid.dx": dx,
                                         "plant.Jm1": 1e12, "plant.Jm2": 1e12, "plant.Jt1": 1e12})
    sim = flexarm.Simulator(cfg)
    y = np.zeros(sim.n_state)
    y[1] = theta2
    eig = np.linalg.eigvals(sim.jacobian(y))
    return np.sort(np.abs(eig.imag[eig.imag > 1.0]))[:count]


@pytest.mark.parametrize("theta2", [0.0, 1.0])
def test_the_assembled_arms_lowest_modes_converge_at_second_order(theta2):
    """Links of equal length (0.6 m, the comparison case) so that dx halves both cells exactly; the
    reference is the Richardson extrapolation of the two finest grids. Without link 2's root half cell
    at link 1's tip, mode 2 at theta2 = 0 converged at order -1.0 and 0.7 (docs/model.md §5)."""
    dxs = [0.06, 0.03, 0.015, 0.0075, 0.00375]
    f = np.array([_locked_arm_frequencies(dx, theta2) for dx in dxs])
    extrapolated = (4.0 * f[-1] - f[-2]) / 3.0
    errors = np.abs(f[:-2] - extrapolated)
    orders = np.log2(errors[:-1] / errors[1:])
    assert np.all(orders >= 1.8) and np.all(orders <= 2.2), orders
    # the twin's linearisation is the same
    ref_sim = reference.Simulator(comparison_config().replace(**{
        "controller.kind": "none", "plant.Jm1": 1e12, "plant.Jm2": 1e12, "plant.Jt1": 1e12}))
    y = np.zeros(ref_sim.n_state)
    y[1] = theta2
    eig = np.linalg.eigvals(reference.finite_difference_jacobian(lambda v: ref_sim.rhs(v), y))
    np.testing.assert_allclose(np.sort(np.abs(eig.imag[eig.imag > 1.0]))[:4], f[0], rtol=1e-6)


def test_modes_find_the_weak_instability_of_pd_at_the_target():
    """Joint PD alone on the nominal plant: the third mode (107 rad/s) of the linearised loop at the
    target grows, slowly (Re λ ≈ +2.4e-4 1/s); the paper's law damps it (ζ ≈ 6e-4)."""
    pd = analysis.modes(paper_config().replace(**{"controller.kind": "pd"}))
    k = int(np.argmax(pd.growth))
    assert pd.unstable and 1e-4 < pd.growth[k] < 5e-4 and 100 < pd.omega[k] < 115
    rbf = analysis.modes(paper_config())
    assert not rbf.unstable and np.all(rbf.zeta > -1e-8)
    j = int(np.argmin(np.abs(rbf.omega - pd.omega[k])))
    assert rbf.zeta[j] > 1e-4                                   # the same mode, damped
    assert rbf.u1.shape[1] == paper_config().N1 + 1 and np.all(rbf.u1[:, 0] == 0.0)


def test_modes_of_the_locked_arm_are_undamped_and_match_a_free_vibration():
    """No control, joints locked: the modes are undamped, and a free vibration from a deflected link
    1 rings at the lowest one (the peak of the tip deflection's spectrum)."""
    cfg = comparison_config().replace(**{"controller.kind": "none", "plant.Jm1": 1e12, "plant.Jm2": 1e12,
                                         "plant.Jt1": 1e12, "target.theta1d": 0.0, "target.theta2d": 0.0})
    m = analysis.modes(cfg)
    assert np.all(np.abs(m.zeta[:6]) < 1e-6)
    np.testing.assert_allclose(m.omega[:4], _locked_arm_frequencies(0.06, 0.0), rtol=1e-9)
    run = cfg.replace(**{"time.duration": 60.0, "time.record_every": 0.01})
    sim = flexarm.Simulator(run)
    y = sim.state.copy()
    x = np.asarray(sim._core.x1)[1:] / cfg.plant.L1
    y[sim.layout["u1"]] = 1e-3 * x ** 2 * (3 - x)             # a static tip-load shape
    sim.set_state(y)
    res = sim.run()
    tip = res.tip[:, 0] - np.mean(res.tip[:, 0])
    spectrum = np.abs(np.fft.rfft(tip * np.hanning(tip.size)))
    freqs = np.fft.rfftfreq(tip.size, d=0.01) * 2 * np.pi
    i = int(np.argmax(spectrum[1:])) + 1
    a, b, c = np.log(spectrum[i - 1:i + 2])
    peak = freqs[i] + 0.5 * (a - c) / (a - 2 * b + c) * (freqs[1] - freqs[0])   # parabolic interpolation
    assert peak == pytest.approx(m.omega[0], rel=5e-3)


def _rigid_joint_poles(cfg, law):
    """The joint poles of the rigid-limit closed loop, derived by hand (docs/model.md §5, "The rigid
    limit"): the link PDEs integrated from the free tips give the root moments and shears in terms of
    the joint accelerations; (9), (10) and the law, linearised at rest at the target, are then
    M θ̈ + D θ̇ + K e = 0. ``law``: "pd" or "boundary" (its fixed estimate)."""
    p, g = cfg.plant, cfg.controller
    c, s2 = math.cos(cfg.target.theta2d), math.sin(cfg.target.theta2d) ** 2
    a = p.rho2 * p.L2 * s2 + p.m2 + p.mt * s2
    a_hat = p.rho2 * p.L2 * s2 + g.m2_hat + g.mt_hat * s2
    L1, L2, r1, r2 = p.L1, p.L2, p.rho1, p.rho2
    boundary = law == "boundary"

    def residual(acc, vel, err):
        z1_dot = L1 * vel[0]
        z2_dot = L2 * (vel[0] + vel[1]) + L1 * c * vel[0]
        z2_ddot = L2 * (acc[0] + acc[1]) + L1 * c * acc[0]          # A2(L2)
        f2 = -g.k6 * z2_dot if boundary else 0.0                      # (34), free tips
        S2 = p.mt * z2_ddot - f2                                      # EI2 u2'''(L2), (15)
        shear2 = S2 + r2 * (L2 ** 2 / 2 * (acc[0] + acc[1]) + L1 * c * L2 * acc[0])           # EI2 u2'''(0)
        moment2 = -L2 * S2 - r2 * (L2 ** 3 / 3 * (acc[0] + acc[1]) + L1 * c * L2 ** 2 / 2 * acc[0])  # EI2 u2''(0)
        C = c * (shear2 + f2)                                         # I1 = I2 = 0 at rest
        f1 = -g.k5 * a_hat * z1_dot + C - c * shear2 if boundary else 0.0   # (33)
        S1 = a * L1 * acc[0] - f1 + C                                 # EI1 u1'''(L1), (12)
        moment1 = -L1 * S1 - r1 * L1 ** 3 / 3 * acc[0]                # EI1 u1''(0)
        tau1 = -g.k1 * err[0] - g.k2 * vel[0] + (moment2 if boundary else 0.0)               # (31)
        tau2 = -g.k3 * err[1] - g.k4 * vel[1]
        if boundary:
            tau2 += p.Jt1 * L1 / (p.Jt1 + p.Jm2) * f1 + moment2                            # (32)
        return np.array([p.Jm1 * acc[0] - moment1 - tau1,                                    # (9)
                         p.Jt1 * p.Jm2 * acc[1] + p.Jt1 * L1 * f1 - (p.Jt1 + p.Jm2) * tau2])  # (10)

    zero, unit = np.zeros(2), np.eye(2)
    M, D, K = (np.column_stack([residual(*(unit[k] if i == j else zero for j in range(3)))
                                for k in range(2)]) for i in range(3))
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [-np.linalg.solve(M, K), -np.linalg.solve(M, D)]])
    return np.sort_complex(np.linalg.eigvals(A))


def _joint_pole_errors(law, EI, dx):
    cfg = paper_config().replace(**{"controller.kind": law, "plant.EI1": EI, "plant.EI2": EI, "grid.dx": dx})
    rigid = _rigid_joint_poles(cfg, law)
    lam = analysis.modes(cfg).eigenvalues
    nearest = np.array([lam[np.argmin(np.abs(lam - r))] for r in rigid])
    return np.abs(nearest - rigid) / np.abs(rigid)


@pytest.mark.parametrize("law", ["pd", "boundary"])
@pytest.mark.filterwarnings("ignore::flexarm.errors.AccuracyWarning")  # near-rigid links: stiff beam modes, on purpose
def test_joint_poles_converge_to_the_rigid_closed_loop(law):
    """Stiff links (EI = 1e6 ... 1e8, nominal otherwise): the closed loop's four joint poles converge
    to those of the rigid arm derived by hand. Measured (relative errors, poles sorted by real part,
    dx = 0.06): pd (-3466, -196.5, -1.729, -1.154 1/s) 7e-14, 1.3e-2, 3.5e-7, 1.6e-12 at EI = 1e6 and
    1.3e-3 for the second at 1e7; boundary (-1209, -84.4, -1.653, -1.146) 0.14, 2.5e-3, 6.8e-7, 2.3e-7
    at 1e6 and 1.2e-2, 2.1e-4 at 1e7. The fast poles' error falls as 1/EI (ratios 10.5 ... 12.3 per
    decade), the slow poles' with the
    grid as h² (3.5e-7 -> 8.2e-8 at dx = 0.03). A wrong sign or a missing reaction in (9), (10) or
    the laws moves a pole by O(1)."""
    e6, e7, e8 = (_joint_pole_errors(law, EI, 0.06) for EI in (1e6, 1e7, 1e8))
    fast = slice(0, 2)
    ratio = e6[fast] / e7[fast]
    assert np.all(e8 < 2e-3), e8
    if law == "pd":
        assert max(e6[0], e6[3]) < 1e-10, e6                     # joint 2 decouples, exactly
        ratio = ratio[1:]
    order = np.log10(ratio)                                      # per decade of EI
    assert np.all((order > 0.9) & (order < 1.2)), ratio          # error ∝ 1/EI
    fine = _joint_pole_errors(law, 1e8, 0.03)
    assert 3.0 < e8[2] / fine[2] < 5.0, (e8[2], fine[2])          # the slow pole's grid error, O(h²)


# --------------------------------------------------------------------------------- energy balance
def _energy_run(kind, dt, integrator="trapezoidal", duration=1.0, tip_moment="free", results=False):
    """A run from a deflected, moving state (not an equilibrium), every step recorded."""
    cfg = paper_config().replace(**{"controller.kind": kind, "time.dt": dt, "time.record_every": dt,
                                    "time.duration": duration, "time.integrator": integrator,
                                    "plant.tip_moment": tip_moment})
    sim = flexarm.Simulator(cfg, check_stability=False)
    y, lay = sim.state.copy(), sim.layout
    n1, n2 = lay["u1"].stop - lay["u1"].start, lay["u2"].stop - lay["u2"].start
    y[lay["u1"]] = 0.02 * np.linspace(0, 1, n1 + 1)[1:] ** 2
    y[lay["u2"]] = -0.03 * np.linspace(0, 1, n2 + 1)[1:] ** 2
    y[lay["theta"]], y[lay["dtheta"]] = [0.2, 0.7], [0.5, -0.8]
    sim.set_state(y)
    res = sim.run()
    return (analysis.energy(res), res) if results else analysis.energy(res)


@pytest.mark.parametrize("kind,integrator,dts,order,tip_moment", [
    ("none", "trapezoidal", (1e-3, 5e-4, 2.5e-4), 2, "free"),
    ("rbf", "trapezoidal", (1e-3, 5e-4, 2.5e-4), 2, "free"),
    ("none", "explicit", (1e-4, 5e-5), 1, "free"),
    ("none", "trapezoidal", (2.5e-4, 1.25e-4, 6.25e-5), 2, "rotary"),
    ("rbf", "trapezoidal", (2.5e-4, 1.25e-4, 6.25e-5), 2, "rotary"),
])
def test_energy_balance_closes_at_the_integrators_order(kind, integrator, dts, order, tip_moment):
    """E - E0 - ∫ (power + leak) dt falls at the scheme's order: the closed forms of the input power
    and of the model's non-conservative terms (docs/model.md §7) are the whole of dE/dt. Without
    inputs the energy is not conserved: it moves by a large fraction of E0, all of it the leak.
    With rotary tips E holds the tip bodies' rotation and the leak the work of (10)'s tip moments on
    joint 2; without those two terms the balance misses by a fixed amount that no step removes (measured:
    law none 0.90 J at every dt, against 8.1e-5, 2.1e-5, 5.3e-6 J with them at dt = 2.5e-4, 1.25e-4,
    6.25e-5 s; rbf 0.78-0.79 J against 1.9e-2, 4.8e-3, 1.2e-3 J)."""
    balances, missing = [], []
    for dt in dts:
        eb, res = _energy_run(kind, dt, integrator, tip_moment=tip_moment, results=True)
        balances.append(float(np.max(np.abs(eb.balance))))
        if tip_moment == "rotary":
            p, w = res.config.plant, res.tip_rotation_rate
            rotation = 0.5 * p.Jt1 * w[:, 0] ** 2 + 0.5 * p.Jt2 * w[:, 1] ** 2
            work = np.concatenate(([0.0], np.cumsum(0.5 * (eb.tip_rotation[1:] + eb.tip_rotation[:-1])
                                                    * np.diff(eb.t))))
            missing.append(float(np.max(np.abs(eb.balance - (rotation - rotation[0]) + work))))
    orders = np.log2(np.array(balances[:-1]) / np.array(balances[1:]))
    assert np.all(orders > order - 0.15), (balances, orders)
    if tip_moment == "rotary":                                    # the rotary terms are what closes it
        assert min(missing) > 100 * balances[-1] and missing[-1] > 0.5 * missing[0], (balances, missing)
    if kind == "none":
        assert np.all(eb.power == 0.0)
        assert np.ptp(eb.E) > 0.3 * eb.E[0]                       # not conserved ...
        assert balances[-1] < 1e-3 * np.ptp(eb.E)                # ... and the leak accounts for it
        for term in (eb.root_moment, eb.projected_momentum, eb.mass_rate):
            assert np.max(np.abs(term)) > 0                       # all three act


def test_natural_frequencies_with_a_vanishing_rotary_inertia_are_the_free_tips():
    """A rotary tip of inertia 1e-14 kg m^2 adds a degree of freedom of its own far above the beam's modes;
    the link's lowest modes are then the free tip's (the eigenproblem is solved for 1/ω², where the tiny
    inertia is harmless: as K φ = ω² M φ the lowest frequency lost its digits below about 1e-12)."""
    free = analysis.natural_frequencies(paper_config(), 2, 4)
    for Jt2 in (1e-14, 1e-12, 1e-10):
        tiny = paper_config().replace(**{"plant.tip_moment": "rotary", "plant.Jt2": Jt2})
        np.testing.assert_allclose(analysis.natural_frequencies(tiny, 2, 4), free, rtol=1e-6)
    single = flexarm.Config.from_dict({"plant": {"kind": "single_link", "Jt": 1e-15}})
    point = flexarm.Config.from_dict({"plant": {"kind": "single_link"}})
    np.testing.assert_allclose(analysis.natural_frequencies(single, 1, 3), analysis.natural_frequencies(point, 1, 3),
                               rtol=1e-9)


def test_energy_refuses_what_it_does_not_cover():
    with pytest.raises(TypeError, match=r"energy\(\) takes a flexarm.Results, got str"):
        analysis.energy("results.npz")
    kept = [f for f in flexarm._core.RECORD_FIELDS if f[0] not in ("t", "tip_moment")]
    res = flexarm.Simulator(paper_config().replace(**{"plant.tip_moment": "rotary", "time.duration": 0.01,
                                                      "time.record": [f[0] for f in kept]})).run()
    with pytest.raises(ValueError, match=r"plant.tip_moment = 'rotary' needs the recorded tip_moment in energy\(\)"):
        analysis.energy(res)
    res = flexarm.Simulator(paper_config().replace(**{"target.profile": "quintic", "time.duration": 0.01})).run()
    with pytest.raises(ValueError, match=r"target.profile = 'quintic' is not supported"):
        analysis.energy(res)
