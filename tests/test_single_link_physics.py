"""Physics evidence for the single flexible link (plant.kind = "single_link"), on the compiled core.

Each test checks a physical or numerical property that a wrong model or discretisation breaks: the
locked-hub frequencies and their order in dx (a wrong tip condition or lumped mass shifts them and
breaks the order), the static tip compliance, the conservation of the energy and of the angular
momentum about the hub, the discrete energy balance with damping, inputs and disturbances, the
Lyapunov function of the classical law, the rigid-body limit, the explicit scheme's stability
limit and the adaptive law's payload estimate. The closed forms are in
flexarm/plants/single_link/analytic.py; every number in a docstring was measured on this core.

The configurations are nested dicts passed to flexarm._core directly (validate_config fills in the
defaults: L = 0.8 m, EI = 4 N m^2, rho = 0.2 kg/m, Jh = 0.2 kg m^2, mt = 0.5 kg).
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

import flexarm._core as core
from flexarm import Config, analysis
from flexarm.plants import beam
from flexarm.plants.single_link import analytic

LOCKED = 1e9   # hub inertia (kg m^2) that locks the hub for the beam's modes
JTS = (0.0, 0.01)  # the payload's rotary inertia (kg m^2): a point mass, and a rotary tip


def config(**fields: Any) -> dict:
    """A single-link configuration: ``section__field=value`` overrides on the core's defaults, from a
    set-point of 1 rad (the step, under which V = E + kp e^2/2 is the classical law's Lyapunov function)."""
    d: dict = {"plant": {"kind": "single_link"}, "controller": {"kind": "none"},
               "target": {"theta_d": 1.0, "profile": "step"}}
    for key, value in fields.items():
        section, name = key.split("__")
        d.setdefault(section, {})[name] = value
    return core.validate_config(d)


def simulator(d: dict, check_stability: bool = False) -> Any:
    return core.Simulator(d, check_stability, "bordered", None)


def grid(d: dict) -> tuple[int, float]:
    """Cells N = floor(L/dx + 1/2) and spacing h = L/N of the link."""
    L = d["plant"]["L"]
    N = int(math.floor(L / d["grid"]["dx"] + 0.5))
    return N, L / N


def fitted_order(hs: list[float], errors: list[float]) -> float:
    return float(np.polyfit(np.log(hs), np.log(errors), 1)[0])


def angular_momentum(sim: Any, y: np.ndarray, p: dict, N: int, h: float) -> float:
    """H = Jh theta_t + sum_j w_j rho x_j y_t,j + mt L y_t(L) + Jt (theta_t + psi_t), w_j the trapezoid
    weights (h/2 at both ends), y_t,j = x_j theta_t + w_t,j the absolute transverse velocities."""
    lay = sim.layout
    v = y[lay["rates"]]
    x = np.arange(N + 1) * h
    weights = np.full(N + 1, h)
    weights[[0, N]] = h / 2
    ydot = x * v[0]
    ydot[1:] += v[1:N + 1]
    H = p["Jh"] * v[0] + p["rho"] * np.sum(weights * x * ydot) + p["mt"] * p["L"] * ydot[N]
    if "psi" in lay:
        H += p["Jt"] * (v[0] + y[lay["dpsi"]][0])
    return float(H)


# =====================================================================================================
# 0. The analytic module itself
# =====================================================================================================
def test_analytic_frequencies_classic_values():
    """The determinant's roots: the bare clamped-free beam's beta L = 1.8751041, 4.6940911, 7.8547574,
    10.9955407; the pinned / sliding limits of heavy tips (the tip loads' roots are checked against the
    simulation's converging frequencies below)."""
    lam = np.sqrt(analytic.clamped_free_frequencies(1.0, 1.0, 1.0, count=4))
    np.testing.assert_allclose(lam, [1.8751040687, 4.6940911330, 7.8547574382, 10.9955407349], rtol=1e-10)
    z = 1.3
    assert beam.frequency_determinant(z) == pytest.approx(2.0 * (1.0 + math.cos(z) * math.cosh(z)) / math.cosh(z) ** 2,
                                                          rel=1e-13)
    heavy = np.sqrt(analytic.clamped_free_frequencies(1.0, 1.0, 1.0, mt=1e8, count=3))[1:]
    np.testing.assert_allclose(heavy, [3.9266023, 7.0685835], rtol=1e-6)      # clamped-pinned
    sliding = np.sqrt(analytic.clamped_free_frequencies(1.0, 1.0, 1.0, Jt=1e8, count=3))[1:]
    np.testing.assert_allclose(sliding, [2.3650204, 5.4978039], rtol=1e-6)    # clamped-sliding
    # a tip mass alone lowers every frequency; a rotary inertia added lowers them further
    bare = analytic.clamped_free_frequencies(4.0, 0.2, 0.8)
    point = analytic.clamped_free_frequencies(4.0, 0.2, 0.8, 0.5)
    rotary = analytic.clamped_free_frequencies(4.0, 0.2, 0.8, 0.5, 0.01)
    assert np.all(rotary < point) and np.all(point < bare)
    assert analytic.static_tip_deflection(0.3, 0.8, 4.0) == pytest.approx(0.3 * 0.512 / 12.0, rel=1e-15)
    assert analytic.rigid_inertia(0.2, 0.2, 0.8, 0.5, 0.01) == pytest.approx(0.2 + 0.2 * 0.512 / 3 + 0.32 + 0.01)
    with pytest.raises(ValueError, match="EI"):
        analytic.clamped_free_frequencies(-1.0, 0.2, 0.8)
    with pytest.raises(ValueError, match="Jt"):
        analytic.clamped_free_frequencies(4.0, 0.2, 0.8, Jt=float("nan"))


# =====================================================================================================
# 1. Locked hub: the link's natural frequencies, order 2 in dx
# =====================================================================================================
@pytest.mark.parametrize("Jt", JTS)
def test_locked_hub_frequencies_converge_at_order_two(Jt):
    """The four lowest frequencies of the Jacobian (law "none", Jh = 1e9) against the determinant's.

    Measured relative errors (discrete below analytic, all four modes) at dx = 0.08, 0.04, 0.02:
      Jt = 0:    mode 1 2.92e-3, 7.32e-4, 1.83e-4;  mode 4 1.04e-1, 2.76e-2, 7.02e-3;
      Jt = 0.01: mode 1 2.60e-3, 6.51e-4, 1.63e-4;  mode 4 8.25e-2, 2.20e-2, 5.61e-3;
    fitted orders (three grids) 1.997, 1.983, 1.964, 1.942 (Jt = 0.01: 1.998, 1.989, 1.968, 1.939);
    analytic omega = 6.6016, 109.76, 351.33, 730.65 rad/s (Jt = 0.01: 6.3939, 43.204, 166.71, 437.56).
    """
    exact = analytic.clamped_free_frequencies(4.0, 0.2, 0.8, 0.5, Jt, count=4)
    hs, errors = [], []
    for dx in (0.08, 0.04, 0.02):
        d = config(plant__Jh=LOCKED, plant__mt=0.5, plant__Jt=Jt, grid__dx=dx)
        sim = simulator(d)
        eig = np.linalg.eigvals(sim.jacobian(np.zeros(sim.n_state), 0.0))
        # undamped: a purely imaginary spectrum (and the hub's rigid-body pair at zero)
        assert np.max(np.abs(eig.real)) < 1e-9 * np.max(np.abs(eig))
        omega = np.sort(eig.imag[eig.imag > 1e-3])[:4]
        # analysis.natural_frequencies, the link's own K and M with the hub locked exactly, gives the same
        # modes (the 1e9 kg m^2 hub moves them by about 1e-10 relative)
        np.testing.assert_allclose(analysis.natural_frequencies(Config.from_dict(d), 1, 4), omega, rtol=1e-8)
        hs.append(grid(d)[1])
        errors.append(np.abs(omega / exact - 1.0))
    errors_ = np.array(errors)
    orders = [fitted_order(hs, errors_[:, k]) for k in range(4)]
    assert all(1.7 <= q <= 2.3 for q in orders), orders
    assert np.all(errors_[-1] < [2e-4, 2e-3, 5e-3, 1e-2]), errors_[-1]
    with pytest.raises(ValueError, match=r"link = 2: expected 1 \(plant.kind = 'single_link' has 1 link\)"):
        analysis.natural_frequencies(Config.from_dict(d), 2)


# =====================================================================================================
# 2. Static tip deflection under a tip force
# =====================================================================================================
@pytest.mark.parametrize("Jt", JTS)
def test_static_tip_deflection(Jt):
    """The equilibrium of the linear rhs (rhs(y) = A y + b) under a constant tip force F = 0.3 N,
    hub locked (Jh = 1e12), against F L^3 / (3 EI) = 0.0128 m.

    The discrete tip compliance is the trapezoid rule of int_0^L x^2 dx / EI: w_N = F (L^3/3 +
    L h^2/6) / EI, a relative error of exactly (h/L)^2 / 2 = 5.0e-3, 1.25e-3, 3.13e-4 at dx = 0.08,
    0.04, 0.02 (order 2.000, with and without Jt). The root moment EI w''(0) = F L and the tip
    shear EI w'''(L) = -F come out exact.
    """
    F, L, EI = 0.3, 0.8, 4.0
    exact = analytic.static_tip_deflection(F, L, EI)
    hs, errors = [], []
    for dx in (0.08, 0.04, 0.02):
        d = config(plant__Jh=1e12, plant__Jt=Jt, grid__dx=dx, disturbance__f_kind="constant",
                   disturbance__f_amplitude=F)
        sim = simulator(d)
        lay, n = sim.layout, sim.n_state
        b = sim.rhs(np.zeros(n), 0.0)
        A = np.column_stack([sim.rhs(e, 0.0) - b for e in np.eye(n)])
        pos = np.arange(1, lay["q"].stop)          # the link's positions (and psi): the hub held at 0
        rates = lay["rates"].start + pos           # their accelerations are the rows to zero
        y = np.zeros(n)
        y[pos] = np.linalg.solve(A[np.ix_(rates, pos)], -b[rates])
        assert np.max(np.abs(sim.rhs(y, 0.0))) < 1e-6 * np.max(np.abs(b))  # an equilibrium of the whole rhs
        N, h = grid(d)
        wL = y[lay["w"]][-1]
        err = wL / exact - 1.0
        assert err == pytest.approx((h / L) ** 2 / 2, rel=1e-4)
        m = dict(zip(("theta", "dtheta", "e", "de", "wL", "yL_dot", "wpp0", "wppL", "wpppL"),
                     sim.measurements(y, 0.0)))
        assert m["wL"] == pytest.approx(wL, rel=1e-14)
        assert EI * m["wpp0"] == pytest.approx(F * L, rel=1e-6)
        assert EI * m["wpppL"] == pytest.approx(-F, rel=1e-6)
        assert m["wppL"] == pytest.approx(0.0, abs=1e-9)
        hs.append(h)
        errors.append(abs(err))
    assert 1.95 <= fitted_order(hs, errors) <= 2.05


# =====================================================================================================
# 3. Conservation and the energy balance
# =====================================================================================================
@pytest.mark.parametrize("Jt", JTS)
def test_energy_and_angular_momentum_conserved(Jt):
    """Undamped, uncontrolled (law "none"), from an initial deflection and rates, dt = 5e-4, 2 s:
    the trapezoidal rule keeps the discrete energy E (the plant is linear and E quadratic) and the
    angular momentum about the hub H (a linear invariant) to the Newton tolerance.

    Measured: relative E drift -1.5e-15 per simulated second, E0 = 0.181 J (Jt = 0.01: -4.5e-16 /s,
    E0 = 0.185 J), spread of E 1.6e-15 J (1.4e-15 J); |H - H0| <= 8.9e-16 (1.3e-15), H0 = 0.396
    (0.403) kg m^2/s: round-off, the Newton iteration converging in one step (the plant is linear).
    """
    dt, T = 5e-4, 2.0
    d = config(plant__Jt=Jt, grid__dx=0.04, time__dt=dt, time__record_every=dt)
    p = d["plant"]
    sim = simulator(d)
    lay = sim.layout
    N, h = grid(d)
    x = np.arange(1, N + 1) * h
    y = np.zeros(sim.n_state)
    y[lay["w"]] = 0.05 * (x / p["L"]) ** 2
    if "psi" in lay:
        y[lay["psi"]] = 0.1 / p["L"]
    y[lay["dtheta"]] = 0.7
    y[lay["v"]] = 0.2 * np.sin(np.pi * x / p["L"])
    sim.set_state(y, 0.0)
    H0 = angular_momentum(sim, sim.state.copy(), p, N, h)
    E, H = [], [H0]
    for _ in range(10):
        E.append(sim.run(T / 10, None)["E"])
        H.append(angular_momentum(sim, sim.state.copy(), p, N, h))
    E_ = np.concatenate(E)
    assert E_[0] > 0.1
    drift_per_second = (E_[-1] - E_[0]) / E_[0] / T
    assert abs(drift_per_second) < 1e-12
    assert np.ptp(E_) < 1e-12 * E_[0]
    assert np.max(np.abs(np.array(H) - H0)) < 1e-12 * abs(H0)
    assert abs(H0) > 0.3


@pytest.mark.parametrize("Jt", JTS)
def test_energy_balance_closes_at_second_order(Jt):
    """Damped (kv = 2e-3 s, cv = 0.05 N s/m^2), held inputs tau = 0.3 N m, F = -0.1 N, disturbances
    tau (sine 0.2 N m, 1.5 Hz), f (constant 0.05 N) and q (constant 0.4 N/m):
    (E_{n+1} - E_n)/dt = the trapezoid mean of tau theta_t + F y_t(L) - dissipation + disturbance_power.

    The residual over t >= 0.05 s, measured max 1.283e-6 W at dt = 1e-3 and 3.207e-7 W at dt = 5e-4:
    ratio 4.000 (Jt = 0.01: 1.356e-6, 3.389e-7, ratio 4.000), against powers up to 0.46 W, a
    dissipation of 2.7e-4..1.1e-2 W and a disturbance power up to 0.26 W: dropping either term leaves
    a residual orders of magnitude larger. (The first steps answer the inputs' step at t = 0 with the
    stencil's unresolved modes, omega dt >> 1: there the residual is O(dt), 1.0e-5 W and 5.0e-6 W.)
    """
    residuals = []
    for dt in (1e-3, 5e-4):
        d = config(plant__Jt=Jt, plant__kv=2e-3, plant__cv=0.05, grid__dx=0.04, time__dt=dt,
                   time__record_every=dt, disturbance__tau_kind="sine", disturbance__tau_amplitude=0.2,
                   disturbance__tau_frequency=1.5, disturbance__f_kind="constant",
                   disturbance__f_amplitude=0.05, disturbance__q_kind="constant", disturbance__q_amplitude=0.4)
        sim = simulator(d)
        sim.hold(np.array([0.3, -0.1]), "replace")
        r = sim.run(1.0, None)
        np.testing.assert_array_equal(r["tau"], 0.3)
        np.testing.assert_array_equal(r["f"], -0.1)
        inputs = r["tau"] * r["dtheta"] + r["f"] * r["tip_velocity"]
        P = inputs - r["dissipation"] + r["disturbance_power"]
        mean = lambda a: 0.5 * (a[1:] + a[:-1])  # noqa: E731
        later = r["t"][1:] >= 0.05
        residual = (np.diff(r["E"]) / dt - mean(P))[later]
        worst = np.max(np.abs(residual))
        residuals.append(worst)
        assert worst < 2e-6
        # each term matters: without it the balance misses by far more than the residual
        for term in (r["dissipation"], r["disturbance_power"]):
            assert np.max(np.abs(mean(term)[later])) > 100 * worst
    ratio = residuals[0] / residuals[1]
    assert 3.5 <= ratio <= 4.5, residuals


# =====================================================================================================
# 4. The classical law: V never rises, the closed loop is stable
# =====================================================================================================
@pytest.mark.parametrize("Jt", JTS)
def test_classical_lyapunov_and_closed_loop_eigenvalues(Jt):
    """Law "classical" (kp = 20, kd = 5, ks = 2), step to theta_d = 1 rad, dt = 5e-4, 5 s, undamped link:
    V = E + kp e^2/2 falls at every step (measured: largest step -1.4e-12 J, i.e. no rise, from V0 = 10 J
    to 1.3e-4 J; Jt = 0.01: largest step -4.2e-10 J, to 7.1e-4 J). The closed-loop Jacobian's
    eigenvalues (dx = 0.08) all have Re < 0: the least damped pair Re = -7.4e-5 1/s (Jt = 0.01:
    -2.6e-4 1/s) at 2.73e3 rad/s, the stencil's top, far above the eigen-solver's noise (law "none":
    |Re| <= 1.1e-13, 2.3e-13); the most damped -12.4 1/s.
    """
    d = config(plant__Jt=Jt, controller__kind="classical", grid__dx=0.08, time__dt=5e-4, time__duration=5.0,
               time__record_every=5e-4)
    sim = simulator(d, check_stability=True)
    r = sim.run(None, None)
    V = r["V"]
    assert V[0] == pytest.approx(0.5 * 20.0 * 1.0 ** 2)
    assert np.max(np.diff(V)) <= 1e-12 * V[0]
    assert V[-1] < 1e-3 * V[0]
    y = np.zeros(sim.n_state)
    y[0] = 1.0  # the set-point
    eig = np.linalg.eigvals(sim.jacobian(y, 0.0))
    assert np.max(eig.real) < -1e-6, np.max(eig.real)
    # analysis.modes, the user's path, linearises the same loop at the same point
    modes = analysis.modes(Config.from_dict(d))
    assert not modes.unstable and np.max(modes.eigenvalues.real) < -1e-6
    np.testing.assert_allclose(np.sort_complex(modes.eigenvalues), np.sort_complex(eig),
                               rtol=0, atol=1e-9 * np.abs(eig).max())
    # without the law the same link is undamped: the real parts are the eigen-solver's noise
    none = simulator(dict(d, controller=dict(d["controller"], kind="none")))
    assert np.max(np.abs(np.linalg.eigvals(none.jacobian(y, 0.0)).real)) < 1e-9


# =====================================================================================================
# 5. The rigid limit
# =====================================================================================================
@pytest.mark.parametrize("Jt", JTS)
@pytest.mark.parametrize("F", [0.0, 0.3])
def test_rigid_limit(Jt, F):
    """A stiff link (EI = 1e3, 1e4, 1e5) under a held hub torque tau = 0.5 N m and tip force F (0 or
    0.3 N), at rest at t = 0, law "none", dt = 1e-4, 0.5 s: I theta'' = tau + F L, so theta(t) =
    (tau + F L) t^2 / (2 I), I = Jh + rho L^3/3 + mt L^2 + Jt.

    Two errors, separated: the grid's, O(h^2), is the trapezoid rule's inertia of the link,
    I_h = I + rho L h^2/6 (relative 3.1e-4 at dx = 0.08, 7.7e-5 at 0.04); the flexibility's, O(1/EI),
    is the link's vibration about the rigid motion: max |theta - tau t^2/(2 I_h)| EI = 0.1059 at
    dx = 0.08, 0.1050..0.1054 at dx = 0.04 (Jt = 0.01: 0.1111, 0.1107) N m^2 rad at each of EI = 1e3,
    1e4, 1e5, constant to 0.5 %. At EI = 1e5 the
    total error against the continuum's I is the grid's: 3.46e-5 rad, 8.56e-6 rad at dx = 0.08, 0.04
    (predicted 3.47e-5, 8.68e-6). With F = 0.3 N the torque about the hub is tau + F L = 0.74 N m and
    the vibration's constant smaller, 0.0759 (Jt = 0.01: 0.0816) at dx = 0.08; the grid's part scales
    with the torque (5.14e-5 rad at EI = 1e5, dx = 0.08, measured 5.13e-5).
    """
    tau, T = 0.5, 0.5
    for dx in (0.08, 0.04):
        flex = []
        for EI in (1e3, 1e4, 1e5):
            d = config(plant__Jt=Jt, plant__EI=EI, grid__dx=dx, time__dt=1e-4, time__duration=T,
                       time__record_every=1e-3)
            p = d["plant"]
            sim = simulator(d)
            sim.hold(np.array([tau, F]), "replace")
            r = sim.run(None, None)
            N, h = grid(d)
            I = analytic.rigid_inertia(p["Jh"], p["rho"], p["L"], p["mt"], p["Jt"])
            I_h = I + p["rho"] * p["L"] * h ** 2 / 6.0
            torque = tau + F * p["L"]
            flex.append(EI * np.max(np.abs(r["theta"] - analytic.rigid_hub_angle(r["t"], torque, I_h))))
            total = np.max(np.abs(r["theta"] - analytic.rigid_hub_angle(r["t"], torque, I)))
            grid_part = torque * T ** 2 / 2 * (1.0 / I - 1.0 / I_h)
            assert total <= grid_part + 1.02 * flex[-1] / EI
            if EI == 1e5:
                assert total == pytest.approx(grid_part, rel=0.05)
        np.testing.assert_allclose(flex, flex[0], rtol=0.01)
        assert (0.09 < flex[0] < 0.12) if F == 0.0 else (0.07 < flex[0] < 0.09)


# =====================================================================================================
# 6. The explicit scheme's stability limit
# =====================================================================================================
@pytest.mark.parametrize("Jt", JTS)
def test_explicit_stability_limit(Jt):
    """time.integrator = "explicit", law "classical", dx = 0.04, a 1e-6 m random deflection on top of the
    step to theta_d = 1: stability_limit() = 1.7995e-4 s (Jt = 0.01: 1.7992e-4 s; the stencil bound
    2 / omega_max = 1.7889e-4 s). 5 % above it the state explodes (the core raises at step 31);
    5 % below it stays bounded for 2000 steps (0.34 s): max |w| = 0.283 m, the step response, within
    3.1e-4 m of the trapezoidal rule's at the same dt.
    """
    base = config(plant__Jt=Jt, controller__kind="classical", grid__dx=0.04,
                  time__integrator="explicit", time__dt=1e-5)
    limit = simulator(base).stability_limit()
    assert 1.7e-4 < limit < 1.9e-4
    rng = np.random.default_rng(3)
    for factor, steps in ((1.05, 400), (0.95, 2000)):
        dt = factor * limit
        d = dict(base, time=dict(base["time"], dt=dt, record_every=dt, duration=steps * dt))
        sim = simulator(d)
        y = sim.state.copy()
        y[sim.layout["w"]] += 1e-6 * rng.normal(size=y[sim.layout["w"]].size)
        sim.set_state(y, 0.0)
        try:
            w = sim.run(None, None)["w"]
            blew_up = not (np.all(np.isfinite(w)) and np.max(np.abs(w)) < 100.0)  # 1000 x the step response
        except Exception as error:  # the core's blow-up guard (NumericalInstabilityError)
            assert "explod" in str(error), error
            blew_up = True
        assert blew_up == (factor > 1.0), (factor, dt)
        if not blew_up:  # and it is the motion: the implicit scheme's from the same state, to 3e-4 m
            implicit = simulator(dict(d, time=dict(d["time"], integrator="trapezoidal")))
            implicit.set_state(y, 0.0)
            assert np.max(np.abs(w - implicit.run(None, None)["w"])) < 1e-3
            assert 0.2 < np.max(np.abs(w)) < 0.4


# =====================================================================================================
# 7. The adaptive law's payload estimate
# =====================================================================================================
@pytest.mark.parametrize("Jt", JTS)
def test_adaptive_estimate_converges_to_the_payload(Jt):
    """Law "adaptive" (defaults: m_hat(0) = 0.2 kg, gamma = 5, lam = 20, ka = 4), move to theta_d = 1 rad,
    dt = 5e-4, dx = 0.06 (N = 13): the estimate converges to the payload mt = 0.5 kg itself: the law
    takes the tip node's half cell of link, rho h/2 = 0.0062 kg, out of the balance it identifies.

    Measured relative errors m_hat / mt - 1, Jt = 0: -5.9e-2 at 0.5 s, -4.9e-3 at 1 s, -2.5e-4 at 2 s,
    -2.2e-6 at 5 s, -8.3e-8 at 10 s. V = E + kp e^2/2 never rises (largest step -2.6e-9 J).
    """
    d = config(plant__Jt=Jt, controller__kind="adaptive", grid__dx=0.06, target__theta_d=1.0, time__dt=5e-4,
               time__duration=10.0, time__record_every=5e-3)
    p = d["plant"]
    r = simulator(d, check_stability=True).run(None, None)
    t, m_hat = r["t"], r["m_hat"]
    assert m_hat[0] == pytest.approx(0.2)
    at = lambda time: m_hat[np.searchsorted(t, time - 1e-9)]  # noqa: E731
    assert abs(at(1.0) / p["mt"] - 1.0) < 2e-2
    assert abs(at(5.0) / p["mt"] - 1.0) < 1e-5
    assert abs(m_hat[-1] / p["mt"] - 1.0) < 1e-6
    assert np.max(np.diff(r["V"])) <= 1e-12 * r["V"][0]
    assert r["theta"][-1] == pytest.approx(1.0, abs=1e-4)


@pytest.mark.parametrize("case", ["payload above m_max", "tip-force disturbance"])
def test_adaptive_estimate_held_at_its_bounds(case):
    """The estimate held within [m_min, m_max] by the smooth projection, and the run going on with the
    implicit rule: a payload of 6 kg beyond m_max = 5 kg (m_hat settles at 4.9996 kg); a constant tip
    force of 0.2 N, which the law does not see and takes for inertia (m_hat first falls towards m_min =
    0.05 kg, to 0.0546 kg, then rises to 0.561 kg by 3 s: a biased estimate).  V never rises in the first
    case; in the second V - int P_d never rises (1.4e-7 J: the quadrature of P_d on the records).
    (A projection that switches the rate off at the bound left the trapezoidal step without a solution.)
    """
    if case == "payload above m_max":
        d = config(plant__mt=6.0, controller__kind="adaptive", controller__m_max=5.0, time__duration=3.0)
    else:
        d = config(controller__kind="adaptive", disturbance__f_kind="constant", disturbance__f_amplitude=0.2,
                   time__duration=3.0)
    c = d["controller"]
    r = simulator(d, check_stability=True).run(None, None)
    assert np.all(r["m_hat"] >= c["m_min"]) and np.all(r["m_hat"] <= c["m_max"])
    t, V, P = r["t"], r["V"], r["disturbance_power"]
    if case == "payload above m_max":
        assert r["m_hat"][-1] > 0.999 * c["m_max"]
        assert np.max(np.diff(V)) <= 1e-12 * V[0]
    else:
        assert r["m_hat"].min() < 2 * c["m_min"] and r["m_hat"][-1] > r["payload"][-1]
        injected = np.concatenate([[0.0], np.cumsum(0.5 * (P[1:] + P[:-1]) * np.diff(t))])
        assert np.max(np.diff(V - injected)) < 1e-6
