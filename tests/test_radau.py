"""Radau IIA of order 5 (time.integrator = "radau", error-controlled; docs/model.md §6).

What is checked: the method's constants (the collocation tableau, its order conditions, the
transformation T that splits the Newton system into one real and one complex system, the embedded
estimate's order); the order of the global error with fixed steps (4 here, Radau's stiff order, not
5); agreement with a converged run; a global error within 100 x the tolerance at every tolerance from
1e-1 to 1e-10 (no "success" with a wrong answer); Jacobian and factorisation reuse; the NumPy twin
step for step. What every error-controlled scheme does (records on the grid, dense output, steps
stopping at samples, failures, interruption) is checked in test_adaptive.py for both schemes; the
complex bordered LU against sparse and dense LUs in test_core.py.
"""
import math

import numpy as np
import pytest

import flexarm
from flexarm import reference
from flexarm.config import paper_config

R = reference.RadauIntegrator
SQ6 = math.sqrt(6.0)
#: The Radau IIA tableau (Hairer & Wanner, Table IV.5.6), exact.
A = np.array([[(88 - 7 * SQ6) / 360, (296 - 169 * SQ6) / 1800, (-2 + 3 * SQ6) / 225],
              [(296 + 169 * SQ6) / 1800, (88 + 7 * SQ6) / 360, (-2 - 3 * SQ6) / 225],
              [(16 - SQ6) / 36, (16 + SQ6) / 36, 1 / 9]])

# a smooth case (no torque step at t = 0: the quintic reference), short
SMOOTH = paper_config().replace(**{"target.profile": "quintic", "time.duration": 1.0, "time.integrator": "radau"})


def error(r, ref):
    return max(np.abs(r.theta - ref.theta).max(), np.abs(r.tip - ref.tip).max())


@pytest.fixture(scope="module")
def converged():
    """The smooth case by Radau at rtol 1e-11; it agrees with the trapezoidal rule's Richardson
    extrapolation from dt = 5e-4/32 and /64 (checked here) to 5e-10, that extrapolation's own error."""
    r = flexarm.Simulator(SMOOTH.replace(**{"time.rtol": 1e-11, "time.atol": 1e-13})).run()
    fine = [flexarm.Simulator(SMOOTH.replace(**{"time.integrator": "trapezoidal", "time.dt": 5e-4 / k,
                                                "time.record_every": 5e-3})).run() for k in (32, 64)]
    rich_theta = (4 * fine[1].theta - fine[0].theta) / 3
    rich_tip = (4 * fine[1].tip - fine[0].tip) / 3
    assert max(np.abs(r.theta - rich_theta).max(), np.abs(r.tip - rich_tip).max()) < 5e-10
    return r


def test_the_constants_are_the_radau_iia_tableau_and_its_transformation():
    c = np.array(R.C)
    assert np.allclose(A.sum(1), c, atol=1e-15)
    b = A[2]                                               # stiffly accurate: y_n+1 is the last stage
    for k in range(5):                                     # order 5 = 2s - 1
        assert b @ c ** k == pytest.approx(1 / (k + 1), abs=1e-15)
    assert b @ c ** 5 != pytest.approx(1 / 6, abs=1e-4)
    for k in range(3):                                     # stage order 3: C(3)
        assert np.allclose(A @ c ** k, c ** (k + 1) / (k + 1), atol=1e-15)
    T, TI = np.array(R.T), np.array(R.TI)
    assert np.allclose(T @ TI, np.eye(3), atol=1e-15)
    lam = np.array([[R.GAMMA, 0, 0], [0, R.ALPHA, R.BETA], [0, -R.BETA, R.ALPHA]])
    assert np.allclose(TI @ np.linalg.inv(A) @ T, lam, atol=2e-14)
    # gamma, alpha +- i beta: the eigenvalues of A^-1, in closed form
    g = (6 + 81 ** (1 / 3) - 9 ** (1 / 3)) / 30
    a, bb = (12 - 81 ** (1 / 3) + 9 ** (1 / 3)) / 60, (81 ** (1 / 3) + 9 ** (1 / 3)) * math.sqrt(3) / 60
    assert R.GAMMA == pytest.approx(1 / g, rel=1e-15)
    assert complex(R.ALPHA, R.BETA) == pytest.approx(complex(a, bb) / (a * a + bb * bb), rel=1e-15)


def test_the_embedded_estimate_is_third_order():
    """On y' = z y / h: the estimate gamma0 z y0 + gamma0 (d . Z) is O(z^4) (16x per halving of z), and
    it tends to -y0 for z -> -inf (an L-stable method damps a stiff component the estimate then sees)."""
    g0, dd = 1 / R.GAMMA, np.array(R.DD)

    def estimate(z):
        Z = np.linalg.solve(np.eye(3) - z * A, z * A @ np.ones(3))
        return g0 * z + g0 * dd @ Z

    e = [abs(estimate(z)) for z in (0.1, 0.05, 0.025)]
    orders = np.log2(np.array(e[:-1]) / np.array(e[1:]))
    assert np.all(orders > 3.9) and np.all(orders < 4.2), orders
    assert estimate(-1e8) / (1 - g0 * -1e8) == pytest.approx(-1.0, rel=1e-6)   # filtered: -> -y0


def test_fixed_steps_converge_at_the_stiff_order_four(converged):
    """Fixed steps (max_step = h, tolerances so loose that every step is accepted): the error falls about
    16x per halving of h. Radau IIA is of order 5 on non-stiff problems; on this one (stiff beam modes
    driven by the quintic reference) the global error goes as h^(stage order + 1) = h^4."""
    errs = []
    for h in (0.02, 0.01, 0.005):
        sim = flexarm.Simulator(SMOOTH.replace(**{"time.max_step": h, "time.dt": 5e-4, "time.rtol": 0.1,
                                                  "time.atol": 1.0}))
        r = sim.run()
        assert sim.newton_stats()["rejected_steps"] == 0
        assert np.allclose(sim.step_history()[10:-5, 1], h)
        errs.append(error(r, converged))
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(orders > 3.4) and np.all(orders < 4.6), (errs, orders)


@pytest.mark.parametrize("tol", [1e-1, 1e-2, 1e-3, 1e-4, 1e-6, 1e-8, 1e-10])
def test_no_tolerance_returns_a_wrong_answer(converged, tol):
    """rtol = atol = tol from 1e-1 to 1e-10: the global error of the joint angles and tips stays within
    100 x tol (or the run fails clearly; it does not here)."""
    cfg = SMOOTH.replace(**{"time.rtol": max(tol, 1e-12), "time.atol": tol})
    r = flexarm.Simulator(cfg).run()
    assert error(r, converged) <= 100 * tol + 5e-10, error(r, converged)


def test_the_global_error_falls_with_the_tolerance():
    """The error per step is controlled to tol: the global error falls faster than the tolerance
    (measured: as tol^1.6), while the steps grow about as tol^(-0.4) (the estimate is O(h^4))."""
    ref = flexarm.Simulator(SMOOTH.replace(**{"time.rtol": 1e-11, "time.atol": 1e-13})).run()
    errs, steps = [], []
    tols = (1e-3, 1e-6)
    for tol in tols:
        sim = flexarm.Simulator(SMOOTH.replace(**{"time.rtol": tol, "time.atol": tol * 1e-2}))
        errs.append(error(sim.run(), ref))
        steps.append(sim.newton_stats()["accepted_steps"])
    slope = math.log(errs[0] / errs[1]) / math.log(tols[0] / tols[1])
    assert slope > 1.0, (errs, slope)
    step_slope = math.log(steps[1] / steps[0]) / math.log(tols[0] / tols[1])
    assert 0.2 < step_slope < 0.5, steps


def test_the_jacobian_and_factorisations_are_reused():
    sim = flexarm.Simulator(paper_config().replace(**{"time.integrator": "radau", "time.duration": 1.0,
                                                      "time.rtol": 1e-4, "time.atol": 1e-6}))
    sim.run()
    st = sim.newton_stats()
    assert st["jacobian_updates"] < 0.05 * st["accepted_steps"]
    assert st["factorizations"] < 0.2 * st["accepted_steps"]       # real and complex counted apart
    assert st["factorizations"] % 2 == 0
    assert st["newton_iterations"] < 2 * (st["accepted_steps"] + st["rejected_steps"])
    assert st["max_newton_iterations"] <= R.MAX_NEWTON


@pytest.mark.parametrize("case", ["plain", "payload", "disturbance"])
def test_the_core_and_the_numpy_twin_take_the_same_radau_steps(case, twin_case):
    cfg = twin_case(case, "radau")
    core = flexarm.Simulator(cfg)
    a = core.run()
    twin = reference.Simulator(cfg)
    b = twin.run()
    # round-off apart (and the Jacobian: coloured against column-by-column differences), the same
    # iterates; where a decision sits at its threshold the two take different steps, each within the
    # tolerance (as test_adaptive's twin test explains): a small fraction of atol
    assert np.array_equal(a.t, b.t)
    assert np.abs(a.theta - b.theta).max() < 1e-9
    assert np.abs(a.tip - b.tip).max() < 1e-8
    same = np.abs(a.tip - b.tip).max(axis=1) < 1e-13
    assert same[:15].all()                    # round-off alone, until the first decision differs
    na, nb = core.newton_stats()["accepted_steps"], b.diagnostics["accepted_steps"]
    assert abs(na - nb) <= 0.05 * na


def test_radau_runs_every_plant_and_law():
    """The single flexible link with its adaptive law, and the paper's arm with its identifier."""
    single = flexarm.Config().replace(**{"plant.kind": "single_link"})
    for cfg in (single.replace(**{"controller.kind": "adaptive", "time.duration": 1.0}),
                paper_config().replace(**{"controller.kind": "identifier", "time.duration": 0.5})):
        a = flexarm.Simulator(cfg.replace(**{"time.integrator": "radau", "time.rtol": 1e-8, "time.atol": 1e-10})).run()
        b = flexarm.Simulator(cfg.replace(**{"time.dt": cfg.time.dt / 16})).run()
        assert a.t.shape == b.t.shape
        assert np.abs(a.theta - b.theta).max() < 1e-6 and np.abs(a.tip - b.tip).max() < 1e-6


def test_the_work_precision_bench_runs_and_its_curves_hold(tmp_path):
    """bench/work_precision.py as RESULTS.md runs it (quick, flexarm's integrators only): it writes its
    JSON and diagram, and along Radau's curve the error falls with the tolerance and stays below it."""
    import json
    import os
    import subprocess
    import sys
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    out, png = tmp_path / "wp.json", tmp_path / "wp.png"
    proc = subprocess.run([sys.executable, os.path.join(root, "bench", "work_precision.py"), "--quick", "--no-peers",
                           "--repeat", "1", "--json", str(out), "--plot", str(png), "--cvode-native", "/nonexistent"],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    data = json.loads(out.read_text())
    assert png.stat().st_size > 10_000
    assert data["reference"]["vs_richardson"] < 1e-9
    radau = sorted(data["curves"]["radau"], key=lambda q: -q["rtol"])
    errors = [q["error"] for q in radau]
    assert all(a > b for a, b in zip(errors, errors[1:])), errors
    assert all(q["error"] < q["rtol"] for q in radau), radau
    assert set(data["curves"]) == {"trapezoidal", "explicit", "adaptive", "radau", "dop853"}
    assert all(q["error"] < q["rtol"] for q in data["curves"]["dop853"]), data["curves"]["dop853"]


@pytest.mark.parametrize("scheme", ["adaptive", "radau"])
def test_tolerances_by_state_block(scheme):
    """time.rtol_blocks / time.atol_blocks: every block named with the scalar values is the scalar run
    bit for bit; a looser atol on the beam rates (whose step-excited high modes set the steps) takes
    fewer steps, with the error moving into the positions; a block inside a named one (dtheta inside
    rates) keeps its own; the NumPy twin takes the same steps."""
    base = paper_config().replace(**{"time.integrator": scheme, "time.duration": 0.3, "time.rtol": 1e-4,
                                     "time.atol": 1e-6})
    blocks = list(flexarm.Simulator(base).layout)
    a = flexarm.Simulator(base)
    ra = a.run()
    same = flexarm.Simulator(base.replace(**{"time.atol_blocks": {b: 1e-6 for b in blocks},
                                             "time.rtol_blocks": {b: 1e-4 for b in blocks}}))
    rs = same.run()
    assert np.array_equal(ra.theta, rs.theta) and np.array_equal(ra.tip, rs.tip)
    loose = flexarm.Simulator(base.replace(**{"time.atol_blocks": {"v1": 1e-3, "v2": 1e-3}}))
    loose.run()
    assert loose.newton_stats()["accepted_steps"] < 0.7 * a.newton_stats()["accepted_steps"]
    nested = flexarm.Simulator(base.replace(**{"time.atol_blocks": {"rates": 1e-3, "dtheta": 1e-6}}))
    nested.run()
    both = flexarm.Simulator(base.replace(**{"time.atol_blocks": {"v1": 1e-3, "v2": 1e-3, "dtheta": 1e-6}}))
    both.run()
    assert nested.newton_stats()["accepted_steps"] == both.newton_stats()["accepted_steps"]
    cfg = base.replace(**{"time.atol_blocks": {"v1": 1e-3, "v2": 1e-3}, "time.rtol_blocks": {"theta": 1e-6}})
    core, twin = flexarm.Simulator(cfg).run(), reference.Simulator(cfg).run()
    assert np.array_equal(core.t, twin.t) and np.abs(core.theta - twin.theta).max() < 1e-9
    assert abs(core.diagnostics["accepted_steps"] - twin.diagnostics["accepted_steps"]) <= 0.05 * core.diagnostics["accepted_steps"]


@pytest.mark.parametrize("base, table, words", [
    ("two_link", {"time.atol_blocks": {"vv": 1e-3}},
     "time.atol_blocks.vv = 0.001 names no state block of this two_link configuration: expected a block of "
     "Simulator.layout: theta, u1, u2, q, rates, dtheta, v1, v2, I, W"),
    ("two_link", {"time.atol_blocks": {"psi": 1e-3}}, "time.atol_blocks.psi = 0.001 names no state block"),  # free tips
    ("single_link", {"time.atol_blocks": {"v1": 1e-3}},
     "expected a block of Simulator.layout: theta, w, q, rates, dtheta, v, W"),
    ("two_link", {"time.rtol_blocks": {"theta": 0.5}}, "time.rtol_blocks.theta = 0.5 is out of range: expected "
                                                      "1e-12 <= theta <= 0.1"),
    ("two_link", {"time.atol_blocks": {"v1": 0.0}}, "time.atol_blocks.v1 = 0.0 is out of range: expected "
                                                   "1e-14 <= v1 <= 1"),
    ("two_link", {"time.atol_blocks": {"v1": "a"}}, "time.atol_blocks.v1 = 'a' has the wrong type (str): expected a "
                                                   "number, 1e-14 <= v1 <= 1"),
    ("two_link", {"time.atol_blocks": {"v1": float("nan")}}, "time.atol_blocks.v1 = nan is not finite: expected a "
                                                            "number, 1e-14 <= v1 <= 1"),
    ("two_link", {"time.atol_blocks.v1.x": 1e-3}, "time.atol_blocks = 'v1.x' has a key that is not a valid name"),
    ("two_link", {"time.atol": 1e-300}, "time.atol = 1e-300 is out of range: expected 1e-14 <= atol <= 1"),
])
def test_bad_block_tolerances_are_refused_naming_the_field(base, table, words):
    """At configuration time (Config.replace, load, sweeps), as every other field."""
    from flexarm.config import ConfigError
    cfg = paper_config() if base == "two_link" else flexarm.Config().replace(**{"plant.kind": "single_link"})
    with pytest.raises(ConfigError) as info:
        cfg.replace(**{"time.integrator": "radau", **table})
    assert words in str(info.value)


def test_the_rotary_tips_blocks_may_be_named():
    cfg = paper_config().replace(**{"plant.tip_moment": "rotary", "time.integrator": "radau", "time.duration": 0.05,
                                    "time.atol_blocks": {"psi": 1e-5, "dpsi": 1e-4}})
    core, twin = flexarm.Simulator(cfg).run(), reference.Simulator(cfg).run()
    assert np.abs(core.theta - twin.theta).max() < 1e-9


def test_block_tolerances_under_a_fixed_step_are_reported_as_ignored():
    from flexarm.config import ignored_fields
    cfg = paper_config().replace(**{"time.atol_blocks": {"v1": 1e-3}})
    assert "time.atol_blocks" in ignored_fields(cfg)
    assert "time.atol_blocks" not in ignored_fields(cfg.replace(**{"time.integrator": "radau"}))
