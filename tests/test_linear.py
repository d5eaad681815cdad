"""Linear models (flexarm.analysis.linearize, Simulator.linearize, LinearModel; docs/linear.md).

The checks: the Jacobians (the core's analytic tangents) against central differences of the core's
right-hand side at a generic moving state, and exact for the linear single link; the locked-joint frequencies and the static tip compliance of both
plants against the clamped-free beam, converging at order 2 in dx; the closed loop's poles against
analysis.modes; the linear prediction against the nonlinear run, its error shrinking quadratically with
the perturbation; the frequency response against dense solves and python-control; names, units and
bad input.  Every number in a docstring was measured on this core.
"""
from __future__ import annotations


import numpy as np
import pytest

import flexarm
from flexarm.analysis import LinearModel, linearize, modes
from flexarm.plants import beam
from flexarm.plants.single_link import analytic

LOCKED = 1e9  # kg m^2: a hub inertia that locks the joint
JOINTS2 = ["theta1", "theta2", "dtheta1", "dtheta2", "I1", "I2"]  # the arm's free integrators


def paper(**fields):
    return flexarm.paper_config().replace(**fields)


def single(**fields):
    return paper(**{"plant.kind": "single_link", **fields})


def orders(errors, dxs):
    e = np.abs(np.asarray(errors))
    return np.log(e[:-1] / e[1:]) / np.log(np.asarray(dxs[:-1]) / np.asarray(dxs[1:]))


# ------------------------------------------------------------------------------------------- Jacobians
def test_jacobian_matches_the_core_at_a_moving_state(rng, central):
    """At a generic state (deflected, joints turning at 0.7 and -1.1 rad/s, t = 0.3 s) A and C match
    central differences of the core's right-hand side and measurements: the difference is the
    differences' own truncation error, O(h^2): 5.0e-10 relative at h = 2^-6, 3.2e-11 at 2^-8 (16 x
    smaller); the centrifugal and Coriolis terms are in it."""
    cfg = paper()
    sim = flexarm.Simulator(cfg.replace(**{"controller.kind": "none"}))
    x = np.array(sim.state) + 1e-2 * rng.standard_normal(sim.n_state)
    x[sim.layout["dtheta"]] = [0.7, -1.1]
    m = linearize(cfg, at=x, t=0.3)
    scale = np.max(np.abs(m.A))
    err = [np.max(np.abs(central(lambda y: sim.rhs(y, 0.3), x, h) - m.A)) / scale for h in (2.0 ** -6, 2.0 ** -8)]
    assert err[0] < 1e-8 and 12 < err[0] / err[1] < 20  # second order: the differences converge to A
    names = [mi[0] for mi in flexarm._core.PLANTS["two_link"]["measurements"]]
    meas = [names.index(o) for o in m.outputs]
    Cd = central(lambda y: sim.measurements(y, 0.3)[meas], x, 2.0 ** -10)
    assert np.max(np.abs(Cd - m.C)) <= 1e-7 * np.max(np.abs(m.C))
    # B: a held input moves the rates by exactly its column
    du = np.array([0.3, -0.2, 0.1, 0.05])
    sim.hold(du, "replace")
    f1 = sim.rhs(x, 0.3)
    sim.hold(np.zeros(4), "replace")
    f0 = sim.rhs(x, 0.3)
    assert np.allclose(f1 - f0, m.B[:, :4] @ du, rtol=1e-9, atol=1e-12 * np.max(np.abs(f1)))


def test_single_link_is_exactly_linear():
    """The single link's right-hand side is linear in the state and the inputs: the model predicts it
    to rounding anywhere."""
    cfg = single()
    m = linearize(cfg)
    sim = flexarm.Simulator(cfg.replace(**{"controller.kind": "none"}))
    rng = np.random.default_rng(3)
    for _ in range(3):
        dx = rng.standard_normal(m.x0.size)
        du = rng.standard_normal(2)
        sim.hold(m.u0[:2] + du, "replace")
        f = sim.rhs(m.x0 + dx, m.t0)
        assert np.allclose(f, m.A @ dx + m.B[:, :2] @ du, rtol=0, atol=1e-11 * np.max(np.abs(f)))


# ------------------------------------------------------------------------------------------- physics
def test_single_link_locked_hub_frequencies_and_compliance_converge_at_order_two():
    """Hub locked (Jh = 1e9), payload 0.5 kg with Jt = 0.01 kg m^2: the first four open-loop
    frequencies against the clamped-free beam with tip mass and rotary inertia, and the DC gain f -> wL
    against L^3/(3 EI) (measured: first mode -6.5e-4, -1.6e-4, -4.1e-5; compliance 1.25e-3, 3.1e-4,
    7.8e-5 at dx = 0.04, 0.02, 0.01): order 2 in dx."""
    dxs = (0.04, 0.02, 0.01)
    freq_err, gain_err = [], []
    for dx in dxs:
        cfg = single(**{"grid.dx": dx, "plant.Jh": LOCKED, "plant.Jt": 0.01})
        m = linearize(cfg).remove_states(["theta", "dtheta"])
        lam = m.poles()
        w = np.sort(np.abs(lam.imag[lam.imag > 0]))[:4]
        p = cfg.plant
        ref = analytic.clamped_free_frequencies(p.EI, p.rho, p.L, p.mt, p.Jt, count=4)
        freq_err.append((w - ref) / ref)
        gain_err.append(m.dc_gain("f", "wL")[0, 0] / analytic.static_tip_deflection(1.0, p.L, p.EI) - 1.0)
    freq_err = np.array(freq_err)
    assert np.all(np.abs(freq_err[-1]) < 2e-3)
    for k in range(4):
        assert np.all(np.abs(orders(freq_err[:, k], dxs) - 2.0) < 0.15), freq_err[:, k]
    assert abs(gain_err[-1]) < 1e-4
    assert np.all(np.abs(orders(gain_err, dxs) - 2.0) < 0.05), gain_err


def test_two_link_locked_joints_compliance_and_link_two_frequencies():
    """Both joints locked (Jm1 = Jm2 = 1e9; the joints and integral states removed): the DC gains
    f1 -> u1E and f2 -> u2E are L^3/(3 EI) of each link to the grid's accuracy (measured 5.6e-4 and
    3.1e-4 at dx = 0.02), order 2, and neither force moves the other tip; with link 1 made rigid
    (EI1 x 1e6) the three lowest frequencies are link 2's, clamped with the payload mt at its tip
    (-1.6e-4, -1.4e-3, -3.7e-3 at dx = 0.02), order 2."""
    dxs = (0.04, 0.02, 0.01)
    g1, g2, f = [], [], []
    for dx in dxs:
        cfg = paper(**{"grid.dx": dx, "plant.Jm1": LOCKED, "plant.Jm2": LOCKED})
        p = cfg.plant
        g = linearize(cfg).remove_states(JOINTS2).dc_gain(["f1", "f2"], ["u1E", "u2E"])
        g1.append(g[0, 0] / beam.static_tip_deflection(1.0, p.L1, p.EI1) - 1)
        g2.append(g[1, 1] / beam.static_tip_deflection(1.0, p.L2, p.EI2) - 1)
        assert abs(g[0, 1]) < 1e-8 * g[1, 1] and abs(g[1, 0]) < 1e-8 * g[0, 0]
        rigid = cfg.replace(**{"plant.EI1": 1e6 * p.EI1})
        lam = linearize(rigid, disturbances=False).remove_states(JOINTS2).poles()
        w = np.sort(np.abs(lam.imag[lam.imag > 0]))[:3]
        ref = beam.clamped_free_frequencies(p.EI2, p.rho2, p.L2, count=3, tip_mass=p.mt)
        f.append((w - ref) / ref)
    for e in (g1, g2):
        assert abs(e[-1]) < 2e-4
        assert np.all(np.abs(orders(e, dxs) - 2.0) < 0.05), e
    f = np.array(f)
    assert np.all(np.abs(f[-1]) < 1e-3)
    for k in range(3):
        assert np.all(np.abs(orders(f[:, k], dxs) - 2.0) < 0.25), f[:, k]


@pytest.mark.parametrize("kind,law", [("two_link", "rbf"), ("two_link", "pd"), ("single_link", "classical"),
                                      ("single_link", "adaptive")])
def test_closed_loop_poles_are_the_modes(kind, law):
    """Closed with a built-in law, A's eigenvalues are analysis.modes' (the core's forward
    differences) to their 1e-8 relative accuracy; the law's states are among the model's."""
    cfg = paper(**{"plant.kind": kind, "controller.kind": law})
    m = linearize(cfg, law=law)
    sim = flexarm.Simulator(cfg)
    assert len(m.states) == sim.n_state and m.law == law
    lam = np.sort_complex(m.poles())
    ref = np.sort_complex(modes(cfg).eigenvalues)
    assert np.max(np.abs(lam - ref)) < 1e-6 * np.max(np.abs(ref))


def _trapezoidal_prediction(m: LinearModel, dt: float, x: np.ndarray, steps: int, every: int) -> np.ndarray:
    """The trapezoidal rule on the linear model (what the core's integrator does to a linear system):
    the outputs every ``every`` steps."""
    n = m.A.shape[0]
    M = np.linalg.solve(np.eye(n) - 0.5 * dt * m.A, np.eye(n) + 0.5 * dt * m.A)
    out = [m.C @ x]
    for k in range(1, steps + 1):
        x = M @ x
        if k % every == 0:
            out.append(m.C @ x)
    return np.array(out).T


def test_linear_prediction_error_shrinks_quadratically():
    """PD loop of the arm about its target, perturbed by delta (joint rates +-1 rad/s and a deflection
    of link 2), 0.3 s: the nonlinear run against the linear model advanced by the same trapezoidal rule
    differ by the neglected terms alone, which halve twice when delta halves (measured: 2.1e-6 at
    delta = 0.1 on theta1, ratios 4.00)."""
    cfg = paper(**{"controller.kind": "pd", "time.duration": 0.3})
    outs = ["theta1", "theta2", "u1E", "u2E"]
    m = linearize(cfg, law="pd", outputs=outs, disturbances=False)
    sim0 = flexarm.Simulator(cfg)
    d = np.zeros(sim0.n_state)
    d[sim0.layout["dtheta"]] = [1.0, -1.0]
    n2 = sim0.layout["u2"].stop - sim0.layout["u2"].start
    d[sim0.layout["u2"]] = 0.05 * np.linspace(0, 1, n2 + 1)[1:]
    dt = cfg.time.dt
    every = int(round(cfg.time.record_every / dt))
    steps = int(round(cfg.time.duration / dt))
    errs = []
    for delta in (0.1, 0.05, 0.025):
        sim = flexarm.Simulator(cfg)
        sim.set_state(m.x0 + delta * d, 0.0)
        res = sim.run()
        lin = _trapezoidal_prediction(m, dt, delta * d, steps, every) + m.y0[:, None]
        nl = np.vstack([res.theta.T, res.tip.T])
        assert nl.shape == lin.shape
        errs.append(np.max(np.abs(nl - lin), axis=1))
    errs = np.array(errs)
    print(errs)
    big = errs[0] > 1e-9  # theta2's neglected terms cancel at this state: its error is rounding
    ratios = errs[:-1, big] / errs[1:, big]
    assert big.sum() >= 3 and np.all(np.abs(ratios - 4.0) < 0.01), ratios
    assert np.all(errs[:, ~big] < 1e-12)


def test_python_control_initial_response_against_the_run():
    """python-control's continuous initial_response of the PD loop against the nonlinear run with a
    tenth of the default step, delta = 1e-4: they agree to 1e-4 of the response (the neglected terms and
    the integrator's error are both far below)."""
    control = pytest.importorskip("control")
    cfg = paper(**{"controller.kind": "pd", "time.duration": 0.2, "time.dt": 5e-5})
    m = linearize(cfg, law="pd", outputs=["theta1", "u2E"], disturbances=False)
    sim = flexarm.Simulator(cfg)
    d = np.zeros(sim.n_state)
    d[sim.layout["dtheta"]] = [1.0, -1.0]
    sim.set_state(m.x0 + 1e-4 * d, 0.0)
    res = sim.run()
    sys = m.to_control()
    r = control.initial_response(sys, T=res.t, X0=1e-4 * d)
    y = np.asarray(r.outputs) + m.y0[:, None]
    nl = np.vstack([res.theta[:, 0], res.tip[:, 1]])
    scale = np.max(np.abs(nl - m.y0[:, None]), axis=1)
    assert np.all(np.max(np.abs(nl - y), axis=1) < 1e-4 * scale), (np.max(np.abs(nl - y), axis=1), scale)


# ------------------------------------------------------------------------------- responses, conversions
def test_frequency_response_matches_dense_solves_and_python_control():
    control = pytest.importorskip("control")
    m = linearize(paper(**{"grid.dx": 0.1})).select(["tau1", "f2"], ["theta1", "u2E"])
    w = np.array([0.3, 2.0, 17.0, 250.0])
    H = m.frequency_response(w)
    n = m.A.shape[0]
    for k, wk in enumerate(w):
        ref = m.C @ np.linalg.solve(1j * wk * np.eye(n) - m.A, m.B) + m.D
        assert np.max(np.abs(H[:, :, k] - ref)) <= 1e-10 * np.max(np.abs(ref))
    fr = control.frequency_response(m.to_control(), w)
    assert np.max(np.abs(np.asarray(fr.frdata if hasattr(fr, "frdata") else fr.fresp) - H)) <= 1e-8 * np.max(np.abs(H))
    xa = m.frequency_response(w, xarray=True)
    assert xa.dims == ("output", "input", "omega") and list(xa.coords["input"].values) == ["tau1", "f2"]
    assert xa.attrs["output_units"] == ["rad", "m"]
    assert np.array_equal(xa.sel(output="u2E", input="f2").values, H[1, 1])


def test_names_units_and_conversions():
    m = linearize(paper())
    assert m.inputs[:4] == ("tau1", "tau2", "f1", "f2") and m.inputs[4:] == ("d_tau1", "d_tau2", "d_f1", "d_f2",
                                                                           "d_q1", "d_q2")
    assert "a" not in m.outputs and "a_dot" not in m.outputs  # the oracle is not a measurement
    assert m.output_units[m.outputs.index("u2E")] == "m" and m.input_units[0] == "N m"
    assert m.states[:2] == ("theta1", "theta2") and len(m.states) == m.A.shape[0]
    # a disturbance on the torque enters where the torque does; its distributed load does not
    assert np.allclose(m.B[:, m.inputs.index("d_tau1")], m.B[:, 0], rtol=1e-12, atol=0)
    assert not np.allclose(m.B[:, m.inputs.index("d_q2")], m.B[:, 3])
    s = linearize(single())
    assert s.inputs == ("tau", "f", "d_tau", "d_f", "d_q")
    pytest.importorskip("control")
    sys = m.select(["tau1"], ["theta1", "u2E"]).to_control()
    assert sys.input_labels == ["tau1"] and sys.output_labels == ["theta1", "u2E"]
    assert sys.state_labels[:2] == ["theta1", "theta2"]
    ss = m.to_scipy()
    assert np.array_equal(ss.A, m.A)
    # state components as outputs
    mo = linearize(paper(), outputs=["u2E", "u2[3]"])
    assert mo.outputs == ("u2E", "u2[3]") and mo.output_units == ("m", "m")
    assert mo.C[1, mo.states.index("u2[3]")] == 1.0


def test_simulator_linearize_leaves_the_simulator_alone():
    sim = flexarm.Simulator(paper(**{"time.duration": 0.05}))
    sim.run()
    sim.hold([1.0, 0.0, 0.0, 0.0], "add")
    state, time = sim.state.copy(), sim.time
    open_ = sim.linearize()
    closed = sim.linearize(closed=True)
    assert np.array_equal(sim.state, state) and sim.time == time
    assert sim.held == ((1.0, 0.0, 0.0, 0.0), "add")
    assert np.allclose(open_.A, linearize(paper()).A, rtol=0, atol=1e-9 * np.max(np.abs(open_.A)))
    assert len(closed.states) == sim.n_state and closed.law == "rbf"


def test_python_law_closed_loop():
    """A Python law closes the loop as well as the built-in one it copies."""
    from flexarm.controllers import Controller

    class PD(Controller):
        def compute(self, m, xc):
            return [-50 * m.e1 - 10 * m.de1, -30 * m.e2 - 8 * m.de2, 0.0, 0.0], 0.0, None

    cfg = paper(**{"controller.kind": "pd", "controller.k1": 50.0, "controller.k2": 10.0, "controller.k3": 30.0,
                   "controller.k4": 8.0})
    mine = flexarm.Simulator(cfg, controller=PD()).linearize(closed=True, disturbances=False)
    built = linearize(cfg, law="pd", disturbances=False)
    assert np.allclose(mine.A, built.A, rtol=0, atol=1e-9 * np.max(np.abs(built.A)))


@pytest.mark.parametrize("kwargs,match", [
    ({"law": "lqr"}, r"law = 'lqr' is not valid for plant.kind = 'two_link'"),
    ({"u": [1.0, 2.0]}, r"u = \[1.0, 2.0\] is not valid: expected 4 finite numbers"),
    ({"u": [1.0, 2.0, np.nan, 0.0]}, "expected 4 finite numbers"),
    ({"at": np.zeros(3)}, r"at has shape \(3,\)"),
    ({"t": float("inf")}, "t = inf is not valid"),
    ({"t": "1"}, "t = .1. is not valid"),
    ({"outputs": ["u2E", "u2E"]}, "given twice"),
    ({"outputs": ["a"]}, "an oracle"),
    ({"at": np.full(52, 1e300)}, "non-finite entries at this operating point"),
    ({"outputs": ["u3E"]}, r"outputs 'u3E' not known for plant.kind = 'two_link'"),
])
def test_bad_input(kwargs, match):
    with pytest.raises(ValueError, match=match):
        linearize(paper(), **kwargs)


def test_bad_model_queries():
    m = linearize(paper(**{"grid.dx": 0.1}))
    with pytest.raises(ValueError, match="input 'tau3' not in this model"):
        m.select(inputs="tau3")
    with pytest.raises(ValueError, match="omega = .* is not valid"):
        m.frequency_response([1.0, np.nan])
    with pytest.raises(np.linalg.LinAlgError):
        m.dc_gain()  # the free joints' rigid-body modes
    with pytest.raises(TypeError, match="config must be a flexarm.Config"):
        linearize({"plant": {}})
    sim = flexarm.Simulator(paper(**{"control.period": 1e-3}))
    with pytest.raises(ValueError, match="closed = True needs a continuous-time law"):
        sim.linearize(closed=True)


def test_bode_figure():
    import matplotlib

    matplotlib.use("Agg")
    from flexarm import plot

    m = linearize(single())
    fig = plot.bode(m, "tau", ["theta", "wL"])
    ax_m, ax_p = fig.axes
    assert len(ax_m.get_lines()) >= 2 and ax_m.get_xscale() == "log" and ax_m.get_yscale() == "log"
    lo, hi = ax_m.get_xlim()
    w = np.sort(np.abs(m.poles().imag[m.poles().imag > 0]))
    assert lo <= w[0] / 10 and hi >= 2 * w[5]  # a decade below the first mode to beyond the sixth
    with pytest.raises(TypeError, match="expected a flexarm.analysis.LinearModel"):
        plot.bode("model")
    with pytest.raises(ValueError, match="omega"):
        plot.bode(m, omega=[1.0])
    import matplotlib.pyplot as plt

    plt.close("all")


def _toy(A):
    n = len(A)
    return LinearModel(A=np.array(A, dtype=float), B=np.eye(n)[:, :1], C=np.eye(n)[:1], D=np.zeros((1, 1)),
                       x0=np.zeros(n), u0=np.zeros(1), y0=np.zeros(1), t0=0.0,
                       states=tuple(f"x{i}" for i in range(n)), inputs=("u",), outputs=("y",), input_units=("-",),
                       output_units=("-",), plant="two_link")


@pytest.mark.parametrize("A", [[[1.0, 1.0], [3.0, -1.0]], [[1.0, 2.0], [0.0, -1.0]], [[0.0, 1.0], [-4.0, 1.0]]])
def test_frequency_response_with_unit_or_zero_diagonal_entries(A):
    """jωI - A keeps its diagonal whatever A's diagonal holds (an entry 1.0 made I - A drop it)."""
    m = _toy(A)
    w = np.array([0.5, 2.0, 3.0])
    H = m.frequency_response(w)[0, 0]
    ref = [np.linalg.solve(1j * wk * np.eye(2) - m.A, m.B)[0, 0] for wk in w]
    assert np.allclose(H, ref, rtol=1e-12, atol=0)


def test_the_model_is_a_value_and_bad_queries_are_refused():
    m = linearize(paper(**{"grid.dx": 0.1}))
    with pytest.raises(ValueError):
        m.A[0, 0] = 1.0  # read-only
    with pytest.raises(TypeError, match="give the states to remove"):
        m.remove_states(None)
    with pytest.raises(ValueError, match="no input given"):
        m.select(inputs=[])
    with pytest.raises(ValueError, match="given twice"):
        m.select(outputs=["u2E", "u2E"])
    with pytest.raises(TypeError, match="expected a name or a list of names"):
        m.select(inputs=0)
    with pytest.raises(np.linalg.LinAlgError, match="singular"):
        m.select("tau1", "theta1").frequency_response(1e-300)  # the free joints' poles at 0
    with pytest.raises(TypeError, match="disturbances = 'no'"):
        linearize(paper(), disturbances="no")


def test_at_may_be_the_configurations_own_simulator_state():
    cfg = paper()
    state = flexarm.Simulator(cfg).state  # with the rbf law's six weights
    m = linearize(cfg, at=state)
    assert np.array_equal(m.A, linearize(cfg, at=state[:52]).A) and np.array_equal(m.x0, state[:52])
    with pytest.raises(ValueError, match=r"expected a state of 52 entries \(the plant's 52\)"):
        linearize(cfg, at=np.zeros(57))


def test_bode_refuses_what_it_cannot_draw():
    from flexarm import plot

    m = linearize(single())
    with pytest.raises(ValueError, match="no input given"):
        plot.bode(m, inputs=[])
    with pytest.raises(TypeError, match="hz = 'no'"):
        plot.bode(m, "tau", "wL", hz="no")
    with pytest.raises(ValueError, match="increasing"):
        plot.bode(m, "tau", "wL", omega=[10.0, 1.0])


def test_simulator_linearize_leaves_a_sampled_simulator_alone():
    """Under sampled control an open-loop model comes from a simulator of its own: the next steps are the
    same as without the call."""
    cfg = single(**{"control.period": 2e-3, "time.duration": 0.05})
    a, b = flexarm.Simulator(cfg), flexarm.Simulator(cfg)
    a.step(10)
    b.step(10)
    m = a.linearize(at=a.state)
    a.step(50)
    b.step(50)
    assert np.array_equal(a.state, b.state) and len(m.states) == a.layout["W"].start


def test_a_sampled_configuration_is_linearised_as_its_continuous_loop():
    """Sampled control with noise, actuator limits and backward differences: the model is the continuous
    law's (what only sampling has goes with it), open loop and closed, from Simulator.linearize too."""
    sampled = paper(**{"grid.dx": 0.1, "control.period": 1e-3, "control.tau_max": 50.0, "control.f_max": 20.0,
                       "control.noise_angle": 1e-4, "control.velocity": "backward"})
    continuous = paper(**{"grid.dx": 0.1})
    for law in (None, "pd"):
        a, b = linearize(sampled, law=law), linearize(continuous, law=law)
        assert np.array_equal(a.A, b.A) and np.array_equal(a.B, b.B) and np.array_equal(a.C, b.C)
    assert np.array_equal(flexarm.Simulator(sampled).linearize().A, linearize(continuous).A)


@pytest.mark.parametrize("kind, extra", [("two_link", {"tip_moment": "rotary"}), ("single_link", {"Jt": 0.01})])
def test_state_outputs_carry_their_blocks_units(kind, extra):
    """A state read as an output has its block's unit from the plant's registry entry (block_units): angles
    and tip slopes in rad, deflections in m, and their rates."""
    cfg = flexarm.Config.from_dict({"plant": {"kind": kind, **extra}, "grid": {"dx": 0.15}})
    states = linearize(cfg).states
    units = dict(zip(states, linearize(cfg, outputs=list(states)).output_units))
    expected = {"theta": "rad", "dtheta": "rad/s", "psi": "rad", "dpsi": "rad/s", "u": "m", "du": "m/s", "w": "m",
                "dw": "m/s"}
    for name, unit in units.items():
        stem = name.split("[")[0].rstrip("0123456789")
        if stem in expected:
            assert unit == expected[stem], (name, unit)
    assert any(n.startswith("psi") for n in units) and all(u != "-" for u in units.values())
