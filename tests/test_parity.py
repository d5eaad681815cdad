"""C++ core versus the NumPy twin: stage by stage on random states, one step, whole runs.

Tolerances
----------
* right-hand side, inputs, Lyapunov function, RBF basis: 1e-12 relative to the largest entry;
* one step from a random state: explicit 1e-12, trapezoidal 1e-9 relative (both Newton iterations
  stop at max|Δy| <= 1e-10 (1 + max|y|); what is left is the last increment times the contraction);
* whole 15 s nominal runs: angles to 1e-7 rad, tip deflections to 1e-7 m, f2 to 1e-5 N and â to
  1e-7 kg (round-off differences grow through the lightly damped flexible modes; the Newton
  tolerance bounds each step's difference).
"""
import numpy as np
import pytest

import flexarm
from flexarm import _core, reference
from flexarm.config import comparison_config, paper_config

CASES = {
    "rbf-free": paper_config(),
    "rbf-rotary": paper_config().replace(**{"plant.tip_moment": "rotary"}),
    "boundary-free": paper_config().replace(**{"controller.kind": "boundary"}),
    "boundary-comparison": comparison_config().replace(**{"controller.kind": "boundary"}),
    "rbf-comparison-rotary": comparison_config().replace(**{"plant.tip_moment": "rotary"}),
    "adaptive": paper_config().replace(**{"controller.kind": "adaptive"}),
    "adaptive-payload-comparison-rotary": comparison_config().replace(**{
        "controller.kind": "adaptive", "controller.adapt": "payload", "plant.tip_moment": "rotary"}),
    "identifier": paper_config().replace(**{"controller.kind": "identifier"}),
    "identifier-comparison-rotary": comparison_config().replace(**{
        "controller.kind": "identifier", "controller.id_forget": 0.5, "plant.tip_moment": "rotary"}),
    "pd": paper_config().replace(**{"controller.kind": "pd"}),
    "none-rotary": paper_config().replace(**{"controller.kind": "none", "plant.tip_moment": "rotary"}),
    "fine-grid": paper_config().replace(**{"grid.dx": 0.02}),
    # structural damping (docs/model.md §3): Kelvin-Voigt and viscous, on both links and tip conditions
    "damped": paper_config().replace(**{"plant.kv1": 2e-3, "plant.kv2": 1e-3, "plant.cv1": 0.3, "plant.cv2": 0.5}),
    "damped-identifier-rotary": comparison_config().replace(**{
        "controller.kind": "identifier", "plant.tip_moment": "rotary", "plant.kv1": 1e-3, "plant.cv2": 0.4}),
}


def random_state(sim, rng):
    """A state of plausible magnitudes: angles ~1 rad, deflections ~1 cm, rates ~0.1, W ~ W0."""
    y = np.zeros(sim.n_state)
    lay = sim.layout
    y[lay["theta"]] = rng.uniform(-1.5, 1.5, 2)
    y[lay["dtheta"]] = rng.uniform(-1, 1, 2)
    for name in ("u1", "u2"):
        y[lay[name]] = rng.normal(0, 1e-2, len(range(*lay[name].indices(sim.n_state))))
    for name in ("v1", "v2"):
        y[lay[name]] = rng.normal(0, 1e-1, len(range(*lay[name].indices(sim.n_state))))
    if "psi" in lay:
        y[lay["psi"]] = rng.normal(0, 1e-2, 2)
        y[lay["dpsi"]] = rng.normal(0, 1e-1, 2)
    y[lay["I"]] = rng.normal(0, 1e-2, 2)
    y[lay["W"]] = 0.05 + rng.normal(0, 0.1, len(range(*lay["W"].indices(sim.n_state))))
    return y


def close(a, b, rel):
    a, b = np.asarray(a, float), np.asarray(b, float)
    scale = max(np.max(np.abs(a)), np.max(np.abs(b)), 1e-300)
    return float(np.max(np.abs(a - b)) / scale) <= rel, float(np.max(np.abs(a - b)) / scale)


@pytest.fixture(params=sorted(CASES), ids=sorted(CASES))
def pair(request):
    cfg = CASES[request.param]
    return flexarm.Simulator(cfg), reference.Simulator(cfg)


def test_same_layout(pair):
    cpp, ref = pair
    assert cpp.n_state == ref.n_state
    assert {k: (v.start, v.stop) for k, v in cpp.layout.items() if k in ref.layout} == \
           {k: (v.start, v.stop) for k, v in ref.layout.items() if k in cpp.layout}
    np.testing.assert_array_equal(cpp.state, ref.state)


def test_rhs_inputs_and_lyapunov_agree_on_random_states(pair, rng):
    cpp, ref = pair
    for _ in range(20):
        y = random_state(cpp, rng)
        ok, err = close(cpp.rhs(y), ref.rhs(y), 1e-12)
        assert ok, f"rhs differs by {err:.2e} (relative)"
        ci, ri = cpp.inputs(y), ref.inputs(y)
        for key in ("tau1", "tau2", "f1", "f2", "a", "a_hat", "z1E_dot", "z2E_dot"):
            assert ci[key] == pytest.approx(ri[key], rel=1e-12, abs=1e-12 * (1 + abs(ri[key]))), key
        assert cpp.lyapunov(y) == pytest.approx(ref.lyapunov(y), rel=1e-12)


def test_rbf_basis_agrees(rng):
    K, d = 7, 4
    centers = rng.normal(size=(K, d))
    sigma = rng.uniform(0.5, 3.0, K)
    for _ in range(10):
        p = rng.normal(size=d)
        np.testing.assert_allclose(_core.rbf_basis(centers.tolist(), sigma.tolist(), p.tolist()),
                                   reference.rbf_phi(p, centers, sigma), rtol=1e-14, atol=0)
        expected = np.exp(-np.sum((p - centers) ** 2, axis=1) / (2 * sigma ** 2))
        np.testing.assert_allclose(reference.rbf_phi(p, centers, sigma), expected, rtol=1e-14)


def test_plant_plus_controller_is_the_papers_closed_loop(rng):
    """(44)-(50): substituting the law (31)-(34) into the plant (9)-(15) gives the closed loop."""
    for cfg in (CASES["rbf-free"], CASES["boundary-free"], CASES["boundary-comparison"]):
        cpp = flexarm.Simulator(cfg)
        lay = cpp.layout
        for _ in range(10):
            y = random_state(cpp, rng)
            acc = cpp.rhs(y)[lay["rates"]]
            ok, err = close(acc, reference.closed_loop_accelerations(cfg, y), 1e-10)
            assert ok, f"closed loop differs by {err:.2e}"


@pytest.mark.parametrize("integrator", ["explicit", "trapezoidal"])
def test_one_step_agrees(pair, rng, integrator):
    cpp0, _ = pair
    cfg = cpp0.config.replace(**{"time.integrator": integrator, "time.dt": 1e-5 if integrator == "explicit" else 5e-4,
                                 "time.record_every": 1e-5 if integrator == "explicit" else 5e-4})
    cpp, ref = flexarm.Simulator(cfg, check_stability=False), reference.Simulator(cfg, check_stability=False)
    y = random_state(cpp, rng)
    cpp.set_state(y)
    ref.set_state(y)
    cpp.step()
    ref.step()
    ok, err = close(cpp.state - y, ref.state - y, 1e-12 if integrator == "explicit" else 1e-9)
    assert ok, f"{integrator} step differs by {err:.2e} (relative to the increment)"


def test_stability_limits_agree():
    for cfg in (paper_config(), comparison_config()):
        assert flexarm.Simulator(cfg).stability_limit() == pytest.approx(
            reference.Simulator(cfg).stability_limit(), rel=1e-5)


@pytest.mark.slow
@pytest.mark.parametrize("integrator,tip", [("trapezoidal", "free"), ("trapezoidal", "rotary"),
                                            ("explicit", "free"), ("explicit", "rotary")])
def test_whole_nominal_run_agrees(integrator, tip):
    cfg = paper_config().replace(**{"plant.tip_moment": tip, "time.integrator": integrator})
    if integrator == "explicit":
        cfg = cfg.replace(**{"time.dt": 4e-4, "time.record_every": 4e-3})
    cpp = flexarm.Simulator(cfg).run()
    ref = reference.Simulator(cfg).run()
    np.testing.assert_array_equal(cpp.t, ref.t)
    np.testing.assert_allclose(cpp.theta, ref.theta, rtol=0, atol=1e-7)
    np.testing.assert_allclose(cpp.tip, ref.tip, rtol=0, atol=1e-7)
    np.testing.assert_allclose(cpp.f[:, 1], ref.f[:, 1], rtol=0, atol=1e-5)
    np.testing.assert_allclose(cpp.a_hat, ref.a_hat, rtol=0, atol=1e-7)
    # and the physics both agree on: convergence to the targets
    np.testing.assert_allclose(cpp.theta[-1], [0.5, 1.0], atol=1e-3)


@pytest.mark.parametrize("name", ["rbf-free", "rbf-rotary", "damped-identifier-rotary"])
def test_the_moment_and_rotation_records_agree(name):
    """The records the energy balance reads beside the state (root and tip moments, Kelvin-Voigt parts
    included; the tips' rotation rates, from dpsi or the free tip's ghost) are the twin's on a short run."""
    cfg = CASES[name].replace(**{"time.duration": 0.05, "time.record_every": 5e-4})
    cpp, ref = flexarm.Simulator(cfg).run(), reference.Simulator(cfg).run()
    for field in ("root_moment", "tip_moment", "tip_rotation_rate"):
        a, b = getattr(cpp, field), getattr(ref, field)
        assert np.all(np.isfinite(a)), field
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-8 * (1 + np.abs(b).max()), err_msg=field)
    assert np.abs(cpp.tip_rotation_rate).max() > 0.01 and np.abs(cpp.root_moment).max() > 0.01
    if "free" in name:   # κ_N = 0 at a free tip, to round-off
        assert np.abs(cpp.tip_moment).max() < 1e-12 * np.abs(cpp.root_moment).max()
    else:
        assert np.abs(cpp.tip_moment).max() > 0.01 * np.abs(cpp.root_moment).max()
