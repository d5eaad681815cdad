"""DOP853, Dormand & Prince's explicit pair of order 8(5,3) (time.integrator = "dop853"; docs/model.md §6).

What is checked: the tableau's order conditions (every rooted tree to order 8 for the solution, to 5 and
3 for the embedded formulas, and not order 9), its stability interval on the imaginary axis (which limits
its steps on the beam modes), the dense output's order 7 and the method's order 8 on a scalar problem by
the NumPy twin, the global error of the core's fixed steps (order 8 until round-off), a global error within
100 x the tolerance at every tolerance from 1e-1 to 1e-10 on the smooth and on the stepped case, the
work counters, stiff gains (the steps follow the stability limit and the answer stays right), and the
core against the NumPy twin step for step. What every error-controlled scheme does (records on the grid,
dense output, steps stopping at samples, failures, interruption) is in test_adaptive.py.
"""
import math
from fractions import Fraction
from functools import lru_cache

import numpy as np
import pytest

import flexarm
from flexarm import reference
from flexarm.config import paper_config

D = reference.Dop853Integrator
A = np.zeros((D.STAGES, D.STAGES))
for _i, _row in enumerate(D.A):
    A[_i, :len(_row)] = _row
C = np.array(D.C)
B = A[D.MAIN, :D.MAIN]                                       # the eighth-order weights
A12 = A[:D.MAIN, :D.MAIN]

# records every 24 ms: a multiple of every fixed step tried below
SMOOTH = paper_config().replace(**{"target.profile": "quintic", "time.duration": 0.96, "time.integrator": "dop853",
                                   "time.record_every": 0.024})
STEPPED = SMOOTH.replace(**{"target.profile": "step"})


def error(r, ref):
    return max(np.abs(r.theta - ref.theta).max(), np.abs(r.tip - ref.tip).max())


@lru_cache(maxsize=None)
def trees(order):
    """The rooted trees with `order` nodes, each a sorted tuple of its root's subtrees."""
    if order == 1:
        return ((),)
    out = set()

    def forests(n, smallest):
        # multisets of trees with n nodes in all, in non-decreasing order (by (size, tree))
        if n == 0:
            yield ()
            return
        for size in range(1, n + 1):
            for t in trees(size):
                if (size, t) < smallest:
                    continue
                for rest in forests(n - size, (size, t)):
                    yield ((size, t),) + rest

    for f in forests(order - 1, (0, ())):
        out.add(tuple(sorted(f)))
    return tuple(sorted(out))


def size(tree):
    return 1 + sum(s for s, _ in tree)


def gamma(tree):
    return size(tree) * math.prod(gamma(t) for _, t in tree)


def weights(a, tree):
    """The elementary weights Phi_i(tree) of the stages (the product over the root's subtrees of A Phi)."""
    out = np.ones(a.shape[0])
    for _, t in tree:
        out = out * (a @ weights(a, t))
    return out


def defects(b, a, order):
    """The largest |b . Phi(t) - 1/gamma(t)| over the trees of each order 1 ... `order`."""
    return [max(abs(b @ weights(a, t) - 1.0 / gamma(t)) for t in trees(k)) for k in range(1, order + 1)]


def test_the_tree_enumeration_counts_the_rooted_trees():
    assert [len(trees(k)) for k in range(1, 10)] == [1, 1, 2, 4, 9, 20, 48, 115, 286]   # OEIS A000081
    assert gamma(trees(3)[0]) in (3, 6) and Fraction(1, gamma(((1, ()), (1, ())))) == Fraction(1, 3)


def test_the_tableau_has_order_eight_with_embedded_orders_five_and_three():
    assert np.allclose(A.sum(axis=1), C, atol=1e-14)        # every stage at its node, the three extra too
    assert max(defects(B, A12, 8)) < 1e-13                   # all 200 trees of orders 1 ... 8
    assert max(defects(B, A12, 9)[8:]) > 1e-6                # and not order 9
    b5 = B - np.array(D.E5)
    b3 = B - np.array(D.E3)
    assert max(defects(b5, A12, 5)) < 1e-13 and max(defects(b5, A12, 6)[5:]) > 1e-6
    assert max(defects(b3, A12, 3)) < 1e-13 and max(defects(b3, A12, 4)[3:]) > 1e-6
    assert np.count_nonzero(b3) == 3                         # on stages 1, 9 and 12 only


def stability(z):
    """R(z) of the eighth-order solution on y' = lambda y, z = h lambda."""
    return 1 + z * B @ np.linalg.solve(np.eye(D.MAIN) - z * A12, np.ones(D.MAIN))


def test_the_stability_interval_on_the_imaginary_axis_is_5_96():
    """The steps on the almost undamped beam modes are held to h omega <= 5.96 (docs/model.md §6; the
    value `flexarm check` uses, config_sections.DOP853_STABILITY)."""
    from flexarm.config_sections import DOP853_STABILITY

    assert all(abs(stability(1j * y)) <= 1 + 1e-12 for y in np.linspace(0.0, DOP853_STABILITY, 597))
    assert abs(stability(1j * (DOP853_STABILITY + 0.01))) > 1.0
    assert abs(stability(5.0j)) == pytest.approx(0.833, abs=1e-3)   # it damps what it barely resolves


def scalar(y, t):
    return np.array([y[0] * np.cos(t)])                    # y = exp(sin t) from y(0) = 1


def exact(t):
    return np.exp(np.sin(t))


def test_the_twins_steps_are_of_order_eight_and_its_dense_output_of_order_seven():
    """Fixed steps over [0, 3]: the global error falls as h^8 (2^8 per halving); the interpolant of one
    step from t = 0.3, at s = 0.37, is off by O(h^8), a seventh-order interpolant's local error."""
    glob = []
    for n in (6, 12, 24):
        h, y, t = 3.0 / n, np.array([1.0]), 0.0
        for _ in range(n):
            _, y = D.stages(scalar, t, y, h, scalar(y, t))
            t += h
        glob.append(abs(y[0] - exact(3.0)))
    t0 = 0.3
    y0 = np.array([exact(t0)])
    dense = []
    for h in (0.4, 0.2, 0.1):
        K, y1 = D.stages(scalar, t0, y0, h, scalar(y0, t0))
        K[D.MAIN] = scalar(y1, t0 + h)
        cont = D.dense(scalar, t0, y0, y1, h, K)
        dense.append(abs(D.evaluate(cont, 0.37)[0] - exact(t0 + 0.37 * h)))
        assert D.evaluate(cont, 0.0)[0] == y0[0] and D.evaluate(cont, 1.0)[0] == pytest.approx(y1[0], abs=1e-16)
    glob_orders = np.log2(np.array(glob[:-1]) / np.array(glob[1:]))
    dense_orders = np.log2(np.array(dense[:-1]) / np.array(dense[1:]))
    assert np.all(glob_orders > 7.4) and np.all(glob_orders < 8.8), (glob, glob_orders)
    assert np.all(dense_orders > 7.5) and np.all(dense_orders < 8.5), (dense, dense_orders)


@pytest.fixture(scope="module")
def converged():
    """The smooth case by Radau at rtol 1e-11 (test_radau.py checks it against the trapezoidal rule's
    Richardson extrapolation to 5e-10)."""
    return flexarm.Simulator(SMOOTH.replace(**{"time.integrator": "radau", "time.rtol": 1e-11,
                                               "time.atol": 1e-13})).run()


def test_the_error_control_finds_the_stability_limit_by_itself(converged):
    """The limit h <= 5.96 / |lambda|max (the fastest closed-loop mode, 4 660 rad/s: 1.28e-3 s). A largest
    step below it: every step of that size is accepted and the error is 1e-10. Above it (1.5 x): the
    error control rejects steps, and the accepted ones average below the limit (their error too
    is tol-bound; measured 9e-6 at rtol 0.1, atol 1)."""
    sim = flexarm.Simulator(SMOOTH)
    limit = 5.96 / np.abs(np.linalg.eigvals(np.asarray(sim.jacobian(sim.state)))).max()
    assert 1.2e-3 < limit < 1.35e-3
    loose = {"time.dt": 4e-4, "time.rtol": 0.1, "time.atol": 1.0}
    below = flexarm.Simulator(SMOOTH.replace(**{"time.max_step": 0.94 * limit, **loose}))
    r = below.run()
    st = below.newton_stats()
    assert st["rejected_steps"] == 0 and st["largest_step"] == pytest.approx(0.94 * limit)
    assert error(r, converged) < 1e-9
    above = flexarm.Simulator(SMOOTH.replace(**{"time.max_step": 1.5 * limit, **loose}))
    r = above.run()
    st = above.newton_stats()
    assert st["rejected_steps"] > 10
    assert SMOOTH.time.duration / st["accepted_steps"] < limit
    assert error(r, converged) < 1e-4


@pytest.mark.parametrize("case", ["smooth", "stepped"])
@pytest.mark.parametrize("tol", [1e-1, 1e-2, 1e-3, 1e-4, 1e-6, 1e-8, 1e-10])
def test_no_tolerance_returns_a_wrong_answer(converged, stepped_converged, case, tol):
    """rtol = atol = tol from 1e-1 to 1e-10, with the quintic reference and with the paper's set-point
    step at t = 0 (every beam mode excited): the global error of the joint angles and tips stays within
    100 x tol (or the run fails clearly; it does not here)."""
    cfg, ref = (SMOOTH, converged) if case == "smooth" else (STEPPED, stepped_converged)
    r = flexarm.Simulator(cfg.replace(**{"time.rtol": tol, "time.atol": tol})).run()
    assert error(r, ref) <= 100 * tol + 5e-10, error(r, ref)


@pytest.fixture(scope="module")
def stepped_converged():
    return flexarm.Simulator(STEPPED.replace(**{"time.integrator": "radau", "time.rtol": 1e-11,
                                                "time.atol": 1e-13})).run()


def test_the_global_error_falls_with_the_tolerance(stepped_converged):
    """Below the tolerances at which stability holds the steps (rtol <= 1e-4 here) the steps follow the
    error: the global error falls about as the tolerance (measured tol^0.94, 7.6e-10 to 1.0e-11), the
    number of steps as tol^(-1/8) (measured 0.125), the order of the error estimate."""
    errs, steps = [], []
    tols = (1e-4, 1e-6)
    for tol in tols:
        sim = flexarm.Simulator(STEPPED.replace(**{"time.rtol": tol, "time.atol": tol / 100}))
        errs.append(error(sim.run(), stepped_converged))
        steps.append(sim.newton_stats()["accepted_steps"])
    slope = math.log(errs[0] / errs[1]) / math.log(tols[0] / tols[1])
    assert slope > 0.7, (errs, slope)
    step_slope = math.log(steps[1] / steps[0]) / math.log(tols[0] / tols[1])
    assert 0.08 < step_slope < 0.2, steps


def test_the_counters_count_every_right_hand_side():
    """Twelve right-hand sides an accepted step (eleven stages and the new state's F), eleven a rejected
    one, one at the start of each segment, three for each step a record falls in (the interpolant's)."""
    sim = flexarm.Simulator(STEPPED.replace(**{"time.rtol": 1e-6, "time.atol": 1e-8}))
    r = sim.run()
    st = sim.newton_stats()
    assert st["newton_iterations"] == st["jacobian_updates"] == st["factorizations"] == 0
    rows = len(r.t) - 1
    base = 12 * st["accepted_steps"] + 11 * st["rejected_steps"]
    assert base + 1 + 3 * rows >= st["rhs_evaluations"] >= base + 1 + 3 * rows // 2
    assert "rhs_evaluations" not in flexarm.Simulator(STEPPED.replace(**{"time.integrator": "radau"})).newton_stats()


def test_stiff_gains_shorten_the_steps_and_keep_the_answer():
    """Stiff gains (k2 = k4 = k5 = k6 = 1e5, as in test_newton_scaled) raise the fastest closed-loop mode;
    the steps follow its stability limit (the error control finds it) and the answer agrees with Radau's."""
    stiff = STEPPED.replace(**{**{f"controller.k{i}": 1e5 for i in (2, 4, 5, 6)}, "time.rtol": 1e-6,
                               "time.atol": 1e-8})
    sim = flexarm.Simulator(stiff)
    r = sim.run()
    ref = flexarm.Simulator(stiff.replace(**{"time.integrator": "radau", "time.rtol": 1e-10, "time.atol": 1e-12})).run()
    nominal = flexarm.Simulator(STEPPED.replace(**{"time.rtol": 1e-6, "time.atol": 1e-8}))
    nominal.run()
    assert sim.newton_stats()["accepted_steps"] > 2 * nominal.newton_stats()["accepted_steps"]
    assert error(r, ref) < 1e-6


@pytest.mark.parametrize("case", ["plain", "payload", "disturbance"])
def test_the_core_and_the_numpy_twin_take_the_same_dop853_steps(case, twin_case):
    cfg = twin_case(case, "dop853")
    core = flexarm.Simulator(cfg)
    a = core.run()
    b = reference.Simulator(cfg).run()
    # no Jacobian and no Newton iteration: round-off alone, the same steps
    assert np.array_equal(a.t, b.t)
    assert np.abs(a.theta - b.theta).max() < 1e-13 and np.abs(a.tip - b.tip).max() < 1e-13
    assert core.newton_stats()["accepted_steps"] == b.diagnostics["accepted_steps"]
    assert core.newton_stats()["rejected_steps"] == b.diagnostics["rejected_steps"]
    assert core.newton_stats()["rhs_evaluations"] == b.diagnostics["rhs_evaluations"]


def test_dop853_runs_every_plant_and_law():
    """Every law of both plants, against the trapezoidal rule at dt / 16."""
    from flexarm.plants import PLANTS, get_plant

    for kind in PLANTS:
        for law in get_plant(kind).laws:
            if law == "linear":
                continue                                    # (needs its matrices: test_linear_law.py)
            cfg = flexarm.Config().replace(**{"plant.kind": kind, "controller.kind": law, "time.duration": 0.2})
            a = flexarm.Simulator(cfg.replace(**{"time.integrator": "dop853", "time.rtol": 1e-8,
                                                 "time.atol": 1e-10})).run()
            b = flexarm.Simulator(cfg.replace(**{"time.dt": cfg.time.dt / 16})).run()
            assert a.t.shape == b.t.shape
            assert np.abs(a.theta - b.theta).max() < 1e-6 and np.abs(a.tip - b.tip).max() < 1e-6, (kind, law)


def test_a_first_step_far_beyond_the_stability_limit_is_rejected_not_fatal():
    """Gains of 3e7 put the fastest mode near 6e7 1/s: the first trial step (time.dt = 5e-4 s) drives the
    stage states to 1e44, where the law's outputs overflow. That is the trial step's failure, rejected
    like any other (the steps fall to the limit), not the law's: the run agrees with Radau."""
    cfg = STEPPED.replace(**{**{f"controller.k{i}": 3e7 for i in (2, 4, 5, 6)}, "time.duration": 1e-3,
                             "time.record_every": 5e-4})
    sim = flexarm.Simulator(cfg)
    r = sim.run()
    ref = flexarm.Simulator(cfg.replace(**{"time.integrator": "radau", "time.rtol": 1e-10, "time.atol": 1e-12})).run()
    assert sim.newton_stats()["rejected_steps"] > 10 and error(r, ref) < 1e-10


def test_a_law_that_fails_at_a_sound_state_is_still_named():
    """A law that returns NaN where the state is fine is reported as the law's failure, as with every
    integrator (test_core.py), not retried as a rejected step."""
    from flexarm.controllers import Controller

    class BadAfter(Controller):
        def compute(self, m, x):                            # NaN once theta1 has moved (a law's bug)
            return ((float("nan") if m.theta1 > 1e-5 else 5.0), -3.0, 1.0, -2.0), 0.0, None

    sim = flexarm.Simulator(STEPPED, controller=BadAfter())
    with pytest.raises(flexarm.NumericalInstabilityError, match=r"returned tau1 = nan") as info:
        sim.run(0.05)
    assert info.value.component == "controller.tau1"
    assert sim.newton_stats()["rejected_steps"] == 0
