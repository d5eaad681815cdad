"""The built-in linear law, controller.kind = "linear" (the [linear] section; docs/linear.md), continuous or
discrete (linear.dt = control.period), and the way back from a design (flexarm.control.linear_law).

The checks: the paper's joint PD and the single link's classical law written as linear laws reproduce the
built-in runs bit for bit; a dynamic linear law agrees with the NumPy twin to round-off in its
right-hand side and its runs; the loop closed with a linear law, linearised, is exactly the plant's
linear model closed with the controller's matrices; an LQG designed on the model reaches the target on
the nonlinear arm; bad sections name the field, the allowed shape or names and the value.
"""
from __future__ import annotations

import numpy as np
import pytest

import flexarm
from flexarm import reference
from flexarm.analysis import linearize
from flexarm.config import ConfigError
from flexarm.control import linear_law, save_linear_law

DYNAMIC = {"linear.measurements": ["e1", "de2", "u2E", "z2E_dot"],
           "linear.A": [[-5.0, 1.0], [0.0, -2.0]],
           "linear.B": [[1.0, 0.0, 3.0, 0.0], [0.0, 0.5, 0.0, -0.2]],
           "linear.C": [[-40.0, 0.0], [0.0, 10.0], [0.0, 0.0], [5.0, -3.0]],
           "linear.D": [[-200.0, 0.0, 0.0, 0.0], [0.0, -100.0, 0.0, 0.0], [0.0, 0.0, 0.0, -10.0],
                        [0.0, 0.0, 0.0, -8.0]],
           "linear.x0": [0.1, -0.2], "linear.m_op": [0.0, 0.0, 1e-3, 0.0], "linear.u_op": [0.5, -0.3, 0.0, 0.1]}


def paper(**fields):
    return flexarm.paper_config().replace(**fields)


def pd_as_linear(cfg):
    c = cfg.controller
    return {"controller.kind": "linear", "linear.measurements": ["e1", "de1", "e2", "de2"],
            "linear.D": [[-c.k1, -c.k2, 0, 0], [0, 0, -c.k3, -c.k4], [0] * 4, [0] * 4]}


@pytest.mark.parametrize("integrator", ["trapezoidal", "explicit", "adaptive"])
def test_the_joint_pd_as_a_linear_law_is_the_built_in_pd_bit_for_bit(integrator):
    dt = 2e-5 if integrator == "explicit" else 5e-4
    base = paper(**{"controller.kind": "pd", "time.duration": 0.4, "time.integrator": integrator, "time.dt": dt,
                    "time.record_every": 0.01})
    a = flexarm.Simulator(base).run()
    b = flexarm.Simulator(base.replace(**pd_as_linear(base))).run()
    for name in ("theta", "tip", "tau", "f", "u2"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


def test_the_classical_single_link_law_as_a_linear_law_is_bit_for_bit():
    base = paper(**{"plant.kind": "single_link", "time.duration": 1.0})
    c = base.controller
    lin = base.replace(**{"controller.kind": "linear", "linear.measurements": ["e", "de", "yL_dot"],
                          "linear.D": [[-c.kp, -c.kd, 0.0], [0.0, 0.0, -c.ks]]})
    a, b = flexarm.Simulator(base).run(), flexarm.Simulator(lin).run()
    for name in ("theta", "tip", "tau", "f", "w"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


def test_under_sampled_control_with_noise_too():
    base = paper(**{"plant.kind": "single_link", "controller.kind": "classical", "control.period": 2e-3,
                    "control.noise_angle": 1e-3, "control.velocity": "backward", "time.duration": 0.5})
    c = base.controller
    lin = base.replace(**{"controller.kind": "linear", "linear.measurements": ["e", "de", "yL_dot"],
                          "linear.D": [[-c.kp, -c.kd, 0.0], [0.0, 0.0, -c.ks]]})
    a, b = flexarm.Simulator(base).run(), flexarm.Simulator(lin).run()
    np.testing.assert_array_equal(a.theta, b.theta)
    assert flexarm.Simulator(lin).thread_safe


def test_the_docs_page_runs(tmp_path, monkeypatch, capsys):
    """docs/linear.md: its Python snippets in order, in one scope; its TOML block is the pd law."""
    import os
    import re

    pytest.importorskip("control")
    pytest.importorskip("xarray")
    import matplotlib

    matplotlib.use("Agg")
    path = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "docs", "linear.md")
    with open(path, encoding="utf-8") as fh:
        text = fh.read()
    monkeypatch.chdir(tmp_path)
    scope: dict = {}
    for k, code in enumerate(re.findall(r"```python\n(.*?)```", text, flags=re.S)):
        exec(compile(code, f"linear.md[{k}]", "exec"), scope)
    assert (tmp_path / "bode_tau1.png").stat().st_size > 10_000
    assert "largest difference from the built-in pd: 0.0" in capsys.readouterr().out
    (toml,) = re.findall(r"```toml\n(.*?)```", text, flags=re.S)
    cfg = flexarm.Config.from_toml(toml)
    assert cfg.replace(**{"time.duration": 0.2}).linear == paper(**pd_as_linear(paper())).linear


def test_a_dynamic_linear_law_agrees_with_the_twin(rng):
    cfg = paper(**{"controller.kind": "linear", "time.duration": 0.3, **DYNAMIC})
    cpp, twin = flexarm.Simulator(cfg), reference.Simulator(cfg)
    assert cpp.n_state == twin.n_state and cpp.layout["W"].stop - cpp.layout["W"].start == 2
    np.testing.assert_array_equal(cpp.state, twin.state)
    for _ in range(5):
        y = cpp.state.copy()
        y[: cpp.layout["I"].stop] = rng.normal(0, 1e-2, cpp.layout["I"].stop)
        y[cpp.layout["theta"]] = rng.uniform(-1.5, 1.5, 2)
        y[cpp.layout["W"]] = rng.normal(0, 0.1, 2)
        f, g = cpp.rhs(y, 0.0), twin.rhs(y, 0.0)
        assert np.max(np.abs(f - g)) <= 1e-12 * np.max(np.abs(g))
    a, b = cpp.run(), twin.run()
    assert np.max(np.abs(a.theta - b.theta)) < 1e-11 and np.max(np.abs(a.W - b.W)) < 1e-11
    assert np.max(np.abs(a.tau - b.tau)) < 1e-8 * np.max(np.abs(a.tau))
    # the law's state moved, as its own dynamics say
    assert a.W.shape == (a.t.size, 2) and np.array_equal(a.W[0], [0.1, -0.2]) and abs(a.W[-1, 0] - 0.1) > 1e-3


def test_a_dynamic_linear_law_on_the_single_link_agrees_with_its_twin(rng):
    from flexarm.plants.single_link import twin

    cfg = paper(**{"plant.kind": "single_link", "controller.kind": "linear", "plant.Jt": 0.01,
                   "linear.measurements": ["e", "wL", "wpppL"], "linear.A": [[-3.0]], "linear.B": [[1.0, 2.0, 0.0]],
                   "linear.C": [[-5.0], [1.0]], "linear.D": [[-20.0, 0.0, 0.0], [0.0, 0.0, 0.05]],
                   "linear.x0": [0.2], "linear.u_op": [0.1, 0.0]})
    core = flexarm.Simulator(cfg)
    model = twin.build_model(cfg)
    assert model.n_state == core.n_state
    for _ in range(5):
        y = core.state.copy()
        y[: core.layout["W"].start] = rng.normal(0, 1e-2, core.layout["W"].start)
        y[core.layout["W"]] = rng.normal(0, 0.1, 1)
        f, g = core.rhs(y, 0.2), twin.rhs(model, y, 0.2)
        assert np.max(np.abs(f - g)) <= 1e-12 * np.max(np.abs(g))


def test_the_linearised_loop_is_the_plant_closed_with_the_controller():
    """Closed with a dynamic linear law, the loop's linear model is [[A + B D C, B Cc], [Bc C, Ac]] of the
    plant's open-loop model (A, B, C on the law's measurements, at the inputs u_op the law applies) and the
    controller's matrices: to the Jacobians' 1e-9."""
    cfg = paper(**{"controller.kind": "linear", **DYNAMIC})
    L = cfg.linear
    names = list(L.measurements)
    # the plant at the inputs the law applies there (they enter through the joint angles' geometry)
    plant = linearize(cfg, outputs=names, disturbances=False, u=L.u_op).select(["tau1", "tau2", "f1", "f2"])
    Ac, Bc, Cc, Dc = (np.array(getattr(L, k)) for k in ("A", "B", "C", "D"))
    top = np.hstack([plant.A + plant.B @ Dc @ plant.C, plant.B @ Cc])
    bottom = np.hstack([Bc @ plant.C, Ac])
    expected = np.vstack([top, bottom])
    x0 = np.concatenate([plant.x0, np.zeros(2)])
    closed = linearize(cfg, at=x0, law="linear", disturbances=False)
    # the operating point: u_op and m_op shift it, but the Jacobian of this law is the same everywhere
    assert np.max(np.abs(closed.A - expected)) <= 1e-9 * np.max(np.abs(expected))


def test_an_lqg_design_comes_back_and_reaches_the_target(import_example):
    """examples/linear_design.py: the LQG compensator designed on the 14-state reduction; the nonlinear
    arm, from rest, within 0.1 mrad of its targets after 6 s with the tip of link 2 below 25 mm
    (measured: 0.013 mrad, 22 mm; the paper's law: 1.1 mrad, 374 mm)."""
    pytest.importorskip("control")
    ex = import_example("linear_design")
    cfg = paper(**{"time.duration": 6.0})
    law, info = ex.design(cfg)
    assert info["states"] == 14 and np.all(info["design_poles"].real < 0)
    closed = linearize(cfg.replace(**law), law="linear", disturbances=False).remove_states(["I1", "I2"])
    assert np.max(closed.poles().real) < 0
    res = flexarm.Simulator(cfg.replace(**law)).run()
    err = np.abs(res.theta[-1] - [cfg.target.theta1d, cfg.target.theta2d])
    assert np.max(err) < 1e-4 and np.max(np.abs(res.tip[:, 1])) < 0.025


def test_linear_law_from_python_control_names_and_npz(tmp_path):
    control = pytest.importorskip("control")
    cfg = paper()
    k = cfg.controller
    pd = control.ss([], [], [], [[-k.k1, -k.k2, 0, 0], [0, 0, -k.k3, -k.k4]], inputs=["e1", "de1", "e2", "de2"],
                    outputs=["tau1", "tau2"])
    law = linear_law(pd)
    assert law == {**pd_as_linear(cfg), "linear.A": [], "linear.B": [], "linear.C": [], "linear.x0": [],
                   "linear.m_op": [0.0] * 4, "linear.u_op": [0.0] * 4, "linear.dt": 0.0,
                   "linear.D": [[-k.k1, -k.k2, 0.0, 0.0], [0.0, 0.0, -k.k3, -k.k4], [0.0] * 4, [0.0] * 4]}
    # outputs in another order, and only some of the plant's inputs
    swapped = control.ss([[-1.0]], [[1.0, 0.0]], [[2.0], [3.0]], [[0.0, -5.0], [-7.0, 0.0]], inputs=["u2E", "e1"],
                         outputs=["f2", "tau1"])
    law2 = linear_law(swapped)
    assert law2["linear.C"] == [[3.0], [0.0], [0.0], [2.0]] and law2["linear.D"][3] == [0.0, -5.0]
    save_linear_law(str(tmp_path / "law.npz"), law2)
    assert linear_law(str(tmp_path / "law.npz")) == law2
    cfg2 = cfg.replace(**law2)
    assert cfg2.controller.kind == "linear" and cfg2.linear.C[0] == (3.0,)
    # the TOML round trip keeps the law
    back = flexarm.Config.from_toml(cfg2.to_toml())
    assert back.linear == cfg2.linear
    # a LinearModel gives the operating point
    at = linearize(cfg, outputs=["theta1", "u2E"])
    law3 = linear_law(D=[[-1.0, 0.0]], measurements=["theta1", "u2E"], inputs=["tau1"], at=at)
    assert law3["linear.m_op"] == [cfg.target.theta1d, 0.0]


@pytest.mark.parametrize("fields,match", [
    ({}, r"linear.measurements = \[\] is out of range: expected a list of 1 or more of the plant's measurements"),
    ({"linear.measurements": ["e1", "a"], "linear.D": [[0.0, 0.0]] * 4},
     r"linear.measurements\[1\] = 'a' is out of range: expected one of the measurements of plant.kind = 'two_link'"),
    ({"linear.measurements": ["e1", "e1"]}, r"linear.measurements\[1\] = 'e1' appears twice"),
    ({"linear.measurements": ["e1"], "linear.D": [[1.0], [2.0]]}, r"linear.D has 2 rows: expected 4 x 1 \(4 inputs \(tau1, tau2, f1, f2\)"),
    ({"linear.measurements": ["e1"], "linear.D": [[1.0], [2.0, 3.0]]}, r"linear.D\[1\] = \[2.0, 3.0\] has 2 entries"),
    ({"linear.measurements": ["e1"], "linear.D": [[float("nan")]] * 4}, r"linear.D\[0\]\[0\]"),
    ({"linear.measurements": ["e1"], "linear.A": [[1.0, 0.0]], "linear.B": [[1.0]], "linear.C": [[1.0]] * 4},
     r"linear.A"),
    ({"linear.measurements": ["e1"], "linear.A": [[-1.0]], "linear.C": [[1.0]] * 4}, r"linear.B has 0 rows: expected 1 x 1"),
    ({"linear.measurements": ["e1"], "linear.D": [[1.0]] * 4, "linear.u_op": [1.0]}, r"linear.u_op has 1 entries: expected 4"),
    ({"linear.measurements": "e1"}, r"linear.measurements = 'e1' has the wrong type"),
])
def test_bad_linear_sections_name_the_field(fields, match):
    with pytest.raises(ConfigError, match=match) as err:
        paper(**{"controller.kind": "linear", **fields})
    assert err.value.field.startswith("linear.")


def test_the_section_is_ignored_by_other_laws_and_refused_by_the_single_link_when_wrong():
    cfg = paper(**{"linear.measurements": ["nonsense"]})  # controller.kind = 'rbf': not checked
    assert cfg.linear.measurements == ("nonsense",)
    with pytest.raises(ConfigError, match="plant.kind = 'single_link'.*theta, dtheta, e, de, wL"):
        paper(**{"plant.kind": "single_link", "controller.kind": "linear", "linear.measurements": ["e1"],
                 "linear.D": [[1.0], [1.0]]})


def test_linear_law_helper_errors():
    control = pytest.importorskip("control")
    with pytest.raises(ValueError, match="the system's inputs have no names"):
        linear_law(control.ss([], [], [], [[1.0]]))
    with pytest.raises(ValueError, match="system.dt = True: a discrete-time system of unspecified sample time"):
        linear_law(control.ss([[0.5]], [[1.0]], [[1.0]], [[0.0]], dt=True, inputs=["e1"], outputs=["tau1"]))
    with pytest.raises(ValueError, match=r"dt = -0.1 is out of range"):
        linear_law({"A": [[0.5]], "B": [[1.0]], "C": [[1.0]], "dt": -0.1}, measurements=["e1"], inputs=["tau1"])
    with pytest.raises(ValueError, match="inputs 'tau3' are not inputs of plant.kind = 'two_link'"):
        linear_law(D=[[1.0]], measurements=["e1"], inputs=["tau3"])
    with pytest.raises(ValueError, match=r"D has shape \(2,\): expected 4 x 1"):
        linear_law(D=[1.0, 2.0], measurements=["e1"])
    with pytest.raises(TypeError, match="unexpected keyword 'K'"):
        linear_law(K=[[1.0]], measurements=["e1"])
    with pytest.raises(TypeError, match="expected a python-control or scipy.signal StateSpace"):
        linear_law(3.0)


def test_linear_law_never_reshapes_a_matrix_and_refuses_doubles(tmp_path):
    with pytest.raises(ValueError, match=r"D has shape \(3, 2\): expected 2 x 3"):
        linear_law(D=[[1, 2], [3, 4], [5, 6]], measurements=["e1", "e2", "de1"], inputs=["tau1", "tau2"])
    with pytest.raises(ValueError, match="'tau1' given twice"):
        linear_law(D=[[1.0], [2.0]], measurements=["e1"], inputs=["tau1", "tau1"])
    assert linear_law(D=[[-1.0]], measurements="e1", inputs="tau1")["linear.measurements"] == ["e1"]
    with pytest.raises(ValueError, match="A is given without B and C"):
        linear_law(A=[[-1.0]], measurements=["e1"])
    with pytest.raises(ValueError, match="neither A nor D given"):
        linear_law(measurements=["e1"])
    with pytest.raises(ValueError, match=r"D = \[\['a'\]\] is not valid: expected real numbers"):
        linear_law(D=[["a"]], measurements=["e1"], inputs=["tau1"])
    with pytest.raises(ValueError, match="u_op holds non-finite entries"):
        linear_law(D=[[1.0]], measurements=["e1"], inputs=["tau1"], u_op=[float("nan")])
    with pytest.raises(TypeError, match="at has the wrong type"):
        linear_law(D=[[1.0]], measurements=["e1"], inputs=["tau1"], at=5)
    with pytest.raises(ValueError, match="unknown entries 'E'"):
        linear_law({"D": [[1.0]], "E": 1, "measurements": ["e1"], "inputs": ["tau1"]})
    with pytest.raises(ValueError, match="A has 1001 states: expected at most 1000"):
        linear_law(A=np.eye(1001), B=np.zeros((1001, 1)), C=np.zeros((4, 1001)), measurements=["e1"])
    bad = tmp_path / "garbage.npz"
    bad.write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="garbage.npz: not a linear law's .npz file"):
        linear_law(str(bad))


def test_save_linear_law_knows_the_plant_by_its_inputs(tmp_path):
    law = linear_law(D=[[-20.0, -5.0], [0.0, 0.0]], measurements=["e", "de"], plant="single_link")
    path = str(tmp_path / "sl.npz")
    save_linear_law(path, law)  # two input rows: the single link's
    assert linear_law(path) == law
    cfg = paper(**{"plant.kind": "single_link", **linear_law(path)})
    assert cfg.linear.D == ((-20.0, -5.0), (0.0, 0.0))
    with pytest.raises(ValueError, match="the law has 2 input rows: plant.kind = 'two_link' has 4 inputs"):
        save_linear_law(path, law, plant="two_link")
    with pytest.raises(ValueError, match="law lacks linear.A"):
        save_linear_law(path, {"linear.D": []})


def test_a_linear_law_of_more_than_1000_states_is_refused():
    n = 1001
    with pytest.raises(ConfigError, match="linear.A has 1001 rows: expected at most 1000 states"):
        paper(**{"controller.kind": "linear", "linear.measurements": ["e1"], "linear.A": np.eye(n).tolist()})


# ------------------------------------------------------------------------ discrete-time laws
T_C = 5e-4  # the control period of the discrete laws below (one step of the default dt)


def _discrete_pi(base, ki=50.0):
    """A discrete PI on joint 1 beside the paper's joint PD: xc[k+1] = xc[k] + T e1[k], tau1 = -ki xc - k1 e1
    - k2 de1 (joint 2: its PD)."""
    c = base.controller
    return {"controller.kind": "linear", "linear.measurements": ["e1", "e2", "de1", "de2"],
            "linear.A": [[1.0]], "linear.B": [[T_C, 0.0, 0.0, 0.0]], "linear.C": [[-ki], [0.0], [0.0], [0.0]],
            "linear.D": [[-c.k1, 0, -c.k2, 0], [0, -c.k3, 0, -c.k4], [0] * 4, [0] * 4], "linear.dt": T_C}


def test_a_discrete_law_runs_its_difference_equation_at_the_samples():
    """xc[k+1] = xc[k] + T e1[k] at every control instant, and tau1[k] = -ki xc[k] - k1 e1[k] - k2 de1[k]
    from the state before the sample's update: the records (one per instant, taken after the sample) hold
    u[k] and xc[k+1]."""
    base = paper(**{"time.duration": 0.5, "control.period": T_C, "time.record_every": T_C})
    res = flexarm.Simulator(base.replace(**_discrete_pi(base))).run()
    e1 = res.theta[:, 0] - base.target.theta1d
    x_next = np.cumsum(T_C * e1)                         # xc[k+1] = sum over j <= k of T e1[j], xc[0] = 0
    np.testing.assert_allclose(res.W[:, 0], x_next, rtol=1e-12, atol=1e-16)
    x_k = np.concatenate([[0.0], x_next[:-1]])
    c = base.controller
    np.testing.assert_allclose(res.tau[:, 0], -50.0 * x_k - c.k1 * e1 - c.k2 * res.dtheta[:, 0], rtol=1e-12, atol=1e-9)
    assert abs(res.W[-1, 0]) > 0.1                       # the integral moved (a test that can fail)


def test_a_discrete_law_moves_once_per_sample_even_off_the_instants():
    """A sample forced between instants (a law released from held inputs) moves a discrete law's state by one
    whole step of its difference equation (a continuous law's by the part of the period left)."""
    base = paper(**{"time.duration": 0.1, "control.period": 2e-3, "control.tau_max": float("inf"),
                    "control.f_max": float("inf")})
    law = _discrete_pi(base)
    law.update({"linear.B": [[2e-3, 0.0, 0.0, 0.0]], "linear.dt": 2e-3})
    sim = flexarm.Simulator(base.replace(**law))
    sim.hold((0.0, 0.0, 0.0, 0.0))
    sim.step(5)                                          # 1.25 periods: between two instants
    x, e1 = sim.W[0], sim.theta[0] - base.target.theta1d
    sim.release()
    sim.step(1)                                          # sampled at the step's start
    assert sim.W[0] == pytest.approx(x + 2e-3 * e1, rel=1e-14, abs=1e-18)


def test_discrete_laws_from_python_control_and_their_errors(tmp_path):
    control = pytest.importorskip("control")
    base = paper(**{"time.duration": 0.05, "control.period": T_C})
    sysd = control.ss([[1.0]], [[T_C]], [[-50.0]], [[-600.0]], dt=T_C, inputs=["e1"], outputs=["tau1"])
    law = linear_law(sysd)
    assert law["linear.dt"] == T_C
    cfg = base.replace(**law)
    assert cfg.linear.dt == T_C and flexarm.Simulator(cfg).run().W.shape[1] == 1
    save_linear_law(tmp_path / "d.npz", law)
    assert linear_law(tmp_path / "d.npz")["linear.dt"] == T_C
    assert linear_law(control.ss([[0.0]], [[1.0]], [[1.0]], [[0.0]], inputs=["e1"], outputs=["tau1"]))["linear.dt"] == 0.0
    with pytest.raises(ConfigError, match=r"linear.dt = 0.001 is out of range: expected control.period = 0.0005 s"):
        base.replace(**{**law, "linear.dt": 1e-3})
    with pytest.raises(ConfigError, match=r"linear.dt = 0.0005 is out of range: expected control.period = 0 s"):
        paper(**law)
    with pytest.raises(ConfigError, match=r"linear.dt = -1.0 is out of range"):
        base.replace(**{**law, "linear.dt": -1.0})


def test_the_linear_law_is_checked_against_the_whole_time_section():
    """A linear law with dt = 2 ms and records every 20 ms is valid: its check reads the configuration's
    own record interval (it was checked against the default 5 ms, which 2 ms does not divide)."""
    c = flexarm.paper_config().controller
    cfg = flexarm.paper_config().replace(**{
        "controller.kind": "linear", "linear.measurements": ["e1", "de1", "e2", "de2"],
        "linear.D": [[-c.k1, -c.k2, 0, 0], [0, 0, -c.k3, -c.k4], [0] * 4, [0] * 4],
        "time.dt": 0.002, "time.record_every": 0.02})
    assert cfg.time.dt == 0.002 and cfg.controller.kind == "linear"
