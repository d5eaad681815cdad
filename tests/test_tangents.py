"""The core's exact Jacobians (docs/model.md §6): each plant's analytic tangents and each built-in law's.

Simulator.jacobian and Simulator.linear_parts differentiate the closed loop exactly: the plant by hand
(the two-link joint geometry) or by its linearity (the beams, the whole single link), a built-in law by
its own tangent, a Python or compiled law by Richardson-extrapolated central differences of the law
alone.  The checks: central differences of the right-hand side converge to the Jacobian at their order 2
(the error falls 16 x when the step is quartered) on every plant option and every built-in law, at
generic moving states; the inputs' and loads' columns against the right-hand side's exact differences
(it is affine in them); a Python and a compiled law against the built-in one they restate; held and
clipped inputs.
"""
from __future__ import annotations

import numpy as np
import pytest

import flexarm
from flexarm.config import paper_config


def moving_state(sim, rng, scale=1.0):
    """A generic state: joints turned and turning, beams deflected and moving, law state perturbed."""
    y = np.array(sim.state, dtype=float)
    lay = sim.layout
    for name, size in (("theta", 0.4), ("dtheta", 0.8), ("u1", 5e-3), ("u2", 5e-3), ("w", 5e-3), ("v1", 0.05),
                       ("v2", 0.05), ("v", 0.05), ("I", 1e-3), ("psi", 1e-2), ("dpsi", 0.1)):
        if name in lay:
            sl = lay[name]
            y[sl] += scale * size * rng.uniform(-1, 1, sl.stop - sl.start)
    return y


def converges(central, sim, y, t, tol=1e-6):
    """Central differences of F converge to Simulator.jacobian at order 2, or agree to rounding."""
    J = sim.jacobian(y, t)
    scale = np.max(np.abs(J))
    e = [np.max(np.abs(central(lambda x: sim.rhs(x, t), y, h) - J)) / scale for h in (2.0 ** -6, 2.0 ** -8)]
    assert e[1] < tol, e
    assert e[1] < 1e-12 or 10 < e[0] / e[1] < 22, e  # the differences' own O(h^2) error, nothing else
    return e


TWO_LINK = [
    {},
    {"plant.tip_moment": "rotary"},
    {"plant.kv1": 1e-3, "plant.kv2": 2e-3, "plant.cv1": 0.3, "plant.cv2": 0.5},
    {"disturbance.f2_kind": "constant", "disturbance.f2_amplitude": 0.7, "disturbance.q2_kind": "constant",
     "disturbance.q2_amplitude": 0.3, "disturbance.q1_kind": "sine", "disturbance.q1_amplitude": 0.2,
     "disturbance.q1_frequency": 2.0, "disturbance.f1_kind": "constant", "disturbance.f1_amplitude": -0.4},
    {"controller.kind": "pd"},
    {"controller.kind": "boundary"},
    {"controller.kind": "adaptive", "controller.adapt": "both"},
    {"controller.kind": "adaptive", "controller.adapt": "payload"},
    {"controller.kind": "identifier"},
    {"controller.kind": "none"},
    {"target.profile": "quintic", "target.ramp_time": 1.0},
    {"plant.tip_moment": "rotary", "plant.kv1": 1e-3, "plant.kv2": 2e-3, "plant.cv1": 0.3, "plant.cv2": 0.5},
    {"disturbance.tau1_kind": "sine", "disturbance.tau1_amplitude": 0.3, "disturbance.tau1_frequency": 1.0,
     "disturbance.tau2_kind": "constant", "disturbance.tau2_amplitude": -0.2,
     "disturbance.q1_kind": "constant", "disturbance.q1_amplitude": 0.4, "disturbance.q1_shape": [[0.0, 0.0], [1.0, 2.0]],
     "disturbance.q2_kind": "constant", "disturbance.q2_amplitude": 0.3, "disturbance.q2_shape": [[0.5, 1.0], [1.0, 0.0]]},
    {"plant.mt_schedule": [[0.1, 0.2], [0.25, 1.5]]},
    {"control.period": 1e-3, "control.tau_max": 50.0, "control.f_max": 20.0},
]


@pytest.mark.parametrize("fields", TWO_LINK, ids=lambda f: ",".join(f) or "paper")
def test_two_link_jacobian_is_exact(fields, rng, central):
    sim = flexarm.Simulator(paper_config().replace(**{"grid.dx": 0.1, **fields}), check_stability=False)
    y = moving_state(sim, rng)
    w = sim.layout["W"]
    kind = fields.get("controller.kind")
    # the estimates inside their ranges (the projections and clamps are C1 at the edges of their last
    # 2 %, where central differences lose their order)
    if kind == "adaptive":
        y[w] = [0.7, 1.5] if fields["controller.adapt"] == "both" else [1.5]
    if kind == "identifier":
        y[w] += 0.05 * rng.uniform(-1, 1, w.stop - w.start)  # filters and covariance away from the start
        y[w.start + 4: w.start + 6] = [0.8, 1.5]
    converges(central, sim, y, 0.3)


SINGLE = [
    {},
    {"plant.Jt": 0.01},
    {"plant.kv": 1e-3, "plant.cv": 0.4},
    {"disturbance.q_kind": "constant", "disturbance.q_amplitude": 0.5, "disturbance.f_kind": "constant",
     "disturbance.f_amplitude": 0.3},
    {"controller.kind": "pd"},
    {"controller.kind": "adaptive"},
    {"controller.kind": "none"},
    {"controller.kind": "linear", "linear.measurements": ["e", "yL_dot"], "linear.A": [[-2.0]],
     "linear.B": [[1.0, 0.5]], "linear.C": [[1.0], [0.0]], "linear.D": [[-30.0, -1.0], [0.0, -2.0]]},
    {"plant.Jt": 0.01, "plant.kv": 1e-3, "plant.cv": 0.4, "disturbance.q_kind": "sine", "disturbance.q_amplitude": 0.2,
     "disturbance.q_frequency": 3.0, "disturbance.q_shape": [[0.0, 1.0], [1.0, 0.0]], "plant.mt_schedule": [[0.1, 0.9]]},
]


@pytest.mark.parametrize("fields", SINGLE, ids=lambda f: ",".join(f) or "classical")
def test_single_link_jacobian_is_exact(fields, rng, central):
    cfg = paper_config().replace(**{"plant.kind": "single_link", "grid.dx": 0.05, **fields})
    sim = flexarm.Simulator(cfg, check_stability=False)
    y = moving_state(sim, rng)
    if fields.get("controller.kind") == "adaptive":
        w = sim.layout["W"]
        y[w] = [0.02, -0.01, 0.4]  # filters running, the estimate inside its range
    converges(central, sim, y, 0.2)


def test_single_link_jacobian_is_linear_everywhere(rng):
    """The single link is linear: its Jacobian is the same at any two states, to rounding."""
    sim = flexarm.Simulator(paper_config().replace(**{"plant.kind": "single_link", "controller.kind": "classical"}),
                            check_stability=False)
    J0 = sim.jacobian(sim.state, 0.0)
    J1 = sim.jacobian(moving_state(sim, rng, 50.0), 0.7)
    assert np.array_equal(J0, J1)


def test_the_linear_law_is_differentiated_exactly(rng, central):
    """The built-in linear law's tangent is its own map: continuous and discrete."""
    for dt in (0.0, 1e-3):
        fields = {"controller.kind": "linear", "linear.measurements": ["e1", "u2E", "z2E_dot"],
                  "linear.A": [[-3.0, 1.0], [0.0, -2.0]], "linear.B": [[1.0, 0.0, 2.0], [0.0, 3.0, 0.0]],
                  "linear.C": [[1.0, 0.0], [0.0, 1.0], [0.5, 0.0], [0.0, 0.0]],
                  "linear.D": [[-10.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 2.0, 0.0], [0.0, 0.0, 0.5]],
                  "linear.dt": dt, "control.period": dt}
        sim = flexarm.Simulator(paper_config().replace(**{"grid.dx": 0.1, **fields}), check_stability=False)
        converges(central, sim, moving_state(sim, rng), 0.0)


def test_input_and_load_columns_are_the_right_hand_sides_differences(rng, central):
    """F is affine in the inputs and in the loads: B's and Bd's columns are its exact differences."""
    cfg = paper_config().replace(**{"grid.dx": 0.1, "controller.kind": "none"})
    sim = flexarm.Simulator(cfg, check_stability=False)
    y, t = moving_state(sim, rng), 0.4
    parts = sim._core.linear_parts(y, t)
    sim.hold([0.0] * 4, "replace")
    f0 = sim.rhs(y, t)
    for j in range(4):
        u = np.zeros(4)
        u[j] = 1.0
        sim.hold(u, "replace")
        assert np.allclose(sim.rhs(y, t) - f0, parts["B"][:, j], rtol=1e-12, atol=1e-12 * np.max(np.abs(f0)))
    sim.release()
    base = flexarm.Simulator(cfg, check_stability=False).rhs(y, t)
    for k, (name, _, _) in enumerate(flexarm._core.PLANTS["two_link"]["channels"]):
        loaded = flexarm.Simulator(cfg.replace(**{f"disturbance.{name}_kind": "constant",
                                                  f"disturbance.{name}_amplitude": 1.0}), check_stability=False)
        d = loaded.rhs(y, t) - base
        assert np.allclose(d, parts["Bd"][:, k], rtol=1e-11, atol=1e-11 * np.max(np.abs(base))), name
    # C: the measurements' tangent, against their central differences
    C = central(lambda x: sim.measurements(x, t), y, 2.0 ** -10)
    assert np.max(np.abs(C - parts["C"])) <= 1e-8 * np.max(np.abs(parts["C"]))


def test_a_python_law_is_differentiated_numerically_like_the_builtin(rng):
    """A Python law has no tangent: the core differentiates it by central differences of the law
    alone; the paper's law in Python gives the built-in's exact Jacobian to about 1e-11."""
    from flexarm.controllers import PythonRBFController

    cfg = paper_config().replace(**{"grid.dx": 0.1})
    builtin = flexarm.Simulator(cfg, check_stability=False)
    python = flexarm.Simulator(cfg, controller=PythonRBFController(cfg), check_stability=False)
    y = moving_state(builtin, rng)
    J = builtin.jacobian(y, 0.3)
    assert np.max(np.abs(python.jacobian(y, 0.3) - J)) <= 1e-9 * np.max(np.abs(J))


def test_a_compiled_law_is_differentiated_numerically_like_the_builtin(rng, import_example):
    pytest.importorskip("numba")
    cfg = paper_config().replace(**{"grid.dx": 0.1})
    builtin = flexarm.Simulator(cfg, check_stability=False)
    compiled = flexarm.Simulator(cfg, controller=import_example("compiled_rbf").make_controller(cfg),
                                 check_stability=False)
    y = moving_state(builtin, rng)
    J = builtin.jacobian(y, 0.3)
    assert np.max(np.abs(compiled.jacobian(y, 0.3) - J)) <= 1e-9 * np.max(np.abs(J))


def test_held_inputs_do_not_move_with_the_state(rng):
    """Inputs held from outside (or a held sample) contribute nothing to dF/dy: the Jacobian is the open
    loop's; a held input an actuator limit clips has no column in B."""
    cfg = paper_config().replace(**{"grid.dx": 0.1})
    sim = flexarm.Simulator(cfg, check_stability=False)
    open_loop = flexarm.Simulator(cfg.replace(**{"controller.kind": "none"}), check_stability=False)
    y = moving_state(sim, rng)
    sim.hold([0.5, -0.2, 0.1, 0.3], "replace")
    open_loop.hold([0.5, -0.2, 0.1, 0.3], "replace")  # the joint geometry's terms depend on the inputs
    n = open_loop.n_state
    J, J0 = sim.jacobian(y, 0.3), open_loop.jacobian(y[:n], 0.3)
    assert np.array_equal(J[:n, :n], J0) and not J[:, n:].any() and not J[n:, :].any()
    sampled = flexarm.Simulator(cfg.replace(**{"control.period": 1e-3, "control.tau_max": 0.3}), check_stability=False)
    sampled.hold([0.5, -0.2, 0.1, 0.0], "replace")  # tau1 beyond its limit: clipped to 0.3
    B = sampled._core.linear_parts(y, 0.3)["B"]
    assert not B[:, 0].any() and B[:, 1].any()


def test_a_held_sample_and_a_clipped_residual_do_not_move_with_the_state(rng):
    """Sampled control: once a sample is held, the law contributes nothing to dF/dy (its state neither
    drives the plant nor moves between samples), where the continuous law's weights drive f1; a
    residual added to the law's output ("add") that an actuator limit clips has no column in B."""
    cfg = paper_config().replace(**{"grid.dx": 0.1})
    w = flexarm.Simulator(cfg, check_stability=False).layout["W"]
    y = moving_state(flexarm.Simulator(cfg, check_stability=False), rng)
    continuous = flexarm.Simulator(cfg, check_stability=False).jacobian(y, 0.3)
    assert np.any(continuous[:, w]) and np.any(continuous[w, :])
    sampled = flexarm.Simulator(cfg.replace(**{"control.period": 1e-3}), check_stability=False)
    sampled.step(1)  # the first sample is held from now on
    J = sampled.jacobian(y, 0.3)
    assert not np.any(J[:, w]) and not np.any(J[w, :])
    limited = flexarm.Simulator(cfg.replace(**{"control.period": 1e-3, "control.tau_max": 1e4}), check_stability=False)
    limited.hold([1e6, 0.0, 0.0, 0.0], "add")  # tau1 beyond its limit whatever the law says, tau2 within it
    B = limited._core.linear_parts(y, 0.3)["B"]
    assert not np.any(B[:, 0]) and np.any(B[:, 1])
