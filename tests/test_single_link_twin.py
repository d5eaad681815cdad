"""The single flexible link (plant.kind = "single_link"): the C++ core versus its NumPy twin
(flexarm/plants/single_link/{model,laws,twin}.py).

Tolerances (relative to the largest entry of the quantity compared)
-------------------------------------------------------------------
* right-hand side, measurements, Lyapunov function at random states: 1e-12 (in practice the right-hand
  side and the measurements agree bit for bit, V to a few ulps: the sums run in another order);
* whole 0.2 s runs, every record field: explicit 1e-13 (observed <= 6e-16: the same operations); trapezoidal
  with the core's default time.newton_tol = 1e-10: 2e-8 (observed up to 5e-9, on the disturbance power of
  the damped, disturbed adaptive case; angles and deflections to 3e-10 m or better: the core stops its
  Newton iteration at that tolerance, the twin solves each step to round-off); with time.newton_tol =
  1e-14: 1e-11 (observed <= 4e-13);
* the energy record E (and V, the powers, the whole record row) of the core's own states against the
  twin's discrete energy: 1e-13;
* the discrete power balance dE/dt = tau theta' + f ydot(L) - dissipation + disturbance power of the
  core's F (dE/dt by a central difference along F, exact for the quadratic E but for round-off): 1e-9,
  and 64 eps sqrt(E(y) E(F)) for the round-off of the energy exchanged inside the link.
"""
import importlib
import os
import sys
import types

import numpy as np
import pytest

from flexarm import _core


def _twin():
    """The twin's modules; by their folder when the package has no __init__ of its own (yet)."""
    try:
        return importlib.import_module("flexarm.plants.single_link.twin")
    except ImportError:  # pragma: no cover - depends on the package's files
        import flexarm.plants as plants

        name = "flexarm.plants.single_link"
        pkg = types.ModuleType(name)
        pkg.__path__ = [os.path.join(os.path.dirname(plants.__file__), "single_link")]
        sys.modules[name] = pkg
        return importlib.import_module(name + ".twin")


twin = _twin()
model_mod = importlib.import_module("flexarm.plants.single_link.model")


def config(**fields):
    """The validated single-link configuration with fields "section.name" set."""
    d = {"plant": {"kind": "single_link"}}
    for key, value in fields.items():
        section, name = key.split(".")
        d.setdefault(section, {})[name] = value
    return _core.validate_config(d)


def core(cfg):
    return _core.Simulator(cfg, True, "bordered", None)


def rel_err(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    assert a.shape == b.shape, (a.shape, b.shape)
    if a.size == 0:
        return 0.0
    scale = max(float(np.max(np.abs(a))), float(np.max(np.abs(b))))
    return float(np.max(np.abs(a - b))) / scale if scale > 0 else 0.0


def random_state(m, rng):
    """As the core's probe scales: angles and the hub rate ~1, deflections, psi and their rates ~0.01, the
    law's state ~0.1 (the adaptive estimate within its bounds)."""
    y = np.zeros(m.n_state)
    npos = m.npos
    y[0] = rng.uniform(-1.5, 1.5)
    y[npos] = rng.uniform(-1.0, 1.0)
    y[1:npos] = rng.normal(0.0, 1e-2, npos - 1)
    y[npos + 1:2 * npos] = rng.normal(0.0, 1e-2, npos - 1)
    if m.nc:
        y[2 * npos:] = rng.normal(0.0, 0.1, m.nc)
        y[2 * npos + 2] = rng.uniform(m.m_min, 2.0)
    return y


# ---------------------------------------------------------------------------------- configurations
DAMPING = {"undamped": {}, "kv": {"plant.kv": 2e-3}, "cv": {"plant.cv": 0.4},
           "kv+cv": {"plant.kv": 1e-3, "plant.cv": 0.3}}
TIPS = {"free": {}, "rotary": {"plant.Jt": 0.01}}
LAWS = ("classical", "pd", "adaptive", "none")

CASES = {f"{law}-{tip}-{damp}": {"controller.kind": law, **TIPS[tip], **DAMPING[damp]}
         for law in LAWS for tip in TIPS for damp in DAMPING}

COURSES = {
    "constant": {"kind": "constant", "amplitude": 0.7},
    "step": {"kind": "step", "amplitude": -0.4, "time": 0.05},
    "sine": {"kind": "sine", "amplitude": 0.5, "frequency": 7.0, "phase": 0.3, "time": 0.02},
    "noise": {"kind": "noise", "amplitude": 0.3, "frequency": 60.0, "time": 0.01, "seed": 7},
    "series": {"kind": "series", "amplitude": 1.5, "series": [[0.0, 0.0], [0.1, 1.0], [0.25, -0.5], [0.3, 0.2]]},
}
for channel in ("tau", "f", "q"):
    for kind, course in COURSES.items():
        CASES[f"{channel}-{kind}"] = {f"disturbance.{channel}_{k}": v for k, v in course.items()}
SHAPE = [[0.0, 0.0], [0.3, 1.0], [0.7, 0.5], [1.0, 2.0]]
CASES["q-sine-shaped-rotary-adaptive"] = {**CASES["q-sine"], "disturbance.q_shape": SHAPE, "plant.Jt": 0.02,
                                          "controller.kind": "adaptive"}
CASES["q-series-shaped-kv"] = {**CASES["q-series"], "disturbance.q_shape": [[0.2, 1.0], [0.9, -1.0]],
                               "plant.kv": 1e-3}
CASES["quintic-classical"] = {"target.profile": "quintic", "target.ramp_time": 0.2, "target.theta_d": 0.8}
CASES["quintic-adaptive-rotary"] = {"target.profile": "quintic", "target.ramp_time": 0.3,
                                    "controller.kind": "adaptive", "plant.Jt": 0.01}
CASES["fine-grid"] = {"grid.dx": 0.02, "plant.cv": 0.2}
CASES["coarse-grid-rotary"] = {"grid.dx": 0.15, "plant.Jt": 0.05, "plant.L": 0.6}


@pytest.fixture(params=sorted(CASES), ids=sorted(CASES), scope="module")
def pair(request):
    cfg = config(**CASES[request.param])
    return core(cfg), twin.build_model(cfg)


def test_schema_and_layout(pair):
    sim, m = pair
    assert sim.n_state == m.n_state
    assert {k: (v.start, v.stop) for k, v in sim.layout.items()} == \
           {k: (v.start, v.stop) for k, v in model_mod.state_layout(m).items()}
    np.testing.assert_array_equal(sim.state, model_mod.initial_state(m))
    schema = _core.plant_schema("single_link")
    assert tuple(r[0] for r in schema["records"]) == twin.RECORDS
    assert tuple(s[0] for s in schema["measurements"]) == model_mod.Signals._fields[:9]


TIMES = (0.0, 0.013, 0.05, 0.1234, 0.26, 0.5)


def test_rhs_measurements_lyapunov_at_random_states(pair, rng):
    sim, m = pair
    if m.disturbed:  # not vacuous: the disturbance acts at some of the times
        assert any(any(model_mod.loads(m, t)) for t in TIMES)
    for t in TIMES:
        y = random_state(m, rng)
        err = rel_err(sim.rhs(y, t), twin.rhs(m, y, t))
        assert err <= 1e-12, f"rhs differs by {err:.2e} at t = {t}"
        err = rel_err(sim.measurements(y, t), twin.measurements(m, y, t))
        assert err <= 1e-12, f"measurements differ by {err:.2e} at t = {t}"
        assert sim.lyapunov(y, t) == pytest.approx(twin.lyapunov(m, y, t), rel=1e-12)


def test_rhs_on_both_sides_of_a_payload_change(rng):
    cfg = config(**{"plant.mt_schedule": [[0.1, 1.5], [0.2, 0.1]], "controller.kind": "adaptive", "plant.Jt": 0.01})
    sim, m = core(cfg), twin.build_model(cfg)
    y = random_state(m, rng)
    for t, mt in ((0.0, 0.5), (0.1 - 1e-6, 0.5), (0.1, 1.5), (0.1 + 1e-6, 1.5), (0.2 - 1e-6, 1.5), (0.2, 0.1),
                  (1.0, 0.1)):
        assert twin.payload_at(m, t) == mt
        F = twin.rhs(m, y, t)
        assert rel_err(sim.rhs(y, t), F) <= 1e-12, t
        assert sim.lyapunov(y, t) == pytest.approx(twin.lyapunov(m, y, t), rel=1e-12)
    # the payload changes the tip's acceleration (and nothing that does not depend on it)
    assert not np.array_equal(twin.rhs(m, y, 0.1 - 1e-6), twin.rhs(m, y, 0.1))


def test_build_model_takes_an_object_with_to_dict():
    cfg = config(**{"plant.Jt": 0.01, "controller.kind": "adaptive"})

    class Cfg:
        def to_dict(self):
            return cfg

    m = twin.build_model(Cfg())
    assert m.rotary and m.N == 13 and m.n_state == 2 * 15 + 3
    with pytest.raises(ValueError, match="plant.kind"):
        twin.build_model({**cfg, "plant": {**cfg["plant"], "kind": "two_link"}})
    sampled = twin.build_model(config(**{"control.period": 1e-3}))
    with pytest.raises(ValueError, match="control.period"):
        twin.run(sampled, 0.01)


# ------------------------------------------------------------------------------------- whole runs
RUNS = {
    "classical-free": {},
    "adaptive-rotary-damped-scheduled-disturbed": {
        "controller.kind": "adaptive", "plant.Jt": 0.01, "plant.kv": 1e-3, "plant.cv": 0.2,
        "plant.mt_schedule": [[0.1, 1.0]], "disturbance.f_kind": "noise", "disturbance.f_amplitude": 0.3,
        "disturbance.f_frequency": 40.0, "disturbance.f_seed": 3, "disturbance.q_kind": "sine",
        "disturbance.q_amplitude": 0.5, "disturbance.q_frequency": 5.0, "disturbance.q_shape": SHAPE},
    "pd-quintic-tau-step": {"controller.kind": "pd", "target.profile": "quintic", "target.ramp_time": 0.15,
                            "disturbance.tau_kind": "step", "disturbance.tau_amplitude": 0.5,
                            "disturbance.tau_time": 0.05},
}


@pytest.mark.parametrize("integrator,newton_tol,tol", [("explicit", 1e-10, 1e-13), ("trapezoidal", 1e-10, 2e-8),
                                                       ("trapezoidal", 1e-14, 1e-11)],
                         ids=["explicit", "trapezoidal-default-tol", "trapezoidal-tol-1e-14"])
@pytest.mark.parametrize("case", sorted(RUNS))
def test_whole_run_records_agree(case, integrator, newton_tol, tol):
    dt = 5e-5 if integrator == "explicit" else 5e-4
    cfg = config(**RUNS[case], **{"time.integrator": integrator, "time.dt": dt, "time.record_every": 0.005,
                                  "time.newton_tol": newton_tol})
    sim, m = core(cfg), twin.build_model(cfg)
    a, b = sim.run(0.2, None), twin.run(m, 0.2)
    assert set(twin.RECORDS) <= set(a) and len(a["t"]) == len(b["t"]) == 41
    errors = {k: rel_err(a[k], b[k]) for k in twin.RECORDS}
    worst = max(errors, key=errors.get)
    assert errors[worst] <= tol, f"{worst} differs by {errors[worst]:.2e} (relative)"
    assert np.any(a["dissipation"] != 0.0) == m.damped
    assert np.any(a["disturbance_power"] != 0.0) == m.disturbed


@pytest.mark.parametrize("case", sorted(RUNS))
def test_energy_record_is_the_discrete_energy_of_the_cores_state(case):
    cfg = config(**RUNS[case], **{"time.record_every": 0.01})
    sim, m = core(cfg), twin.build_model(cfg)
    for k in range(10):
        rec = sim.run(0.01, None)
        t, y = sim.time, np.array(sim.state)
        assert rec["t"][-1] == t
        row = twin.record_row(m, y, t)
        assert rec["E"][-1] == pytest.approx(twin.energy(m, y, twin.payload_at(m, t)), rel=1e-13, abs=1e-300)
        for name in twin.RECORDS:
            assert rel_err(rec[name][-1], row[name]) <= 1e-13, name


@pytest.mark.parametrize("case", ["classical-rotary-kv+cv", "adaptive-free-kv", "none-rotary-cv",
                                  "q-sine-shaped-rotary-adaptive", "f-noise", "tau-sine"])
def test_power_balance_of_the_cores_rhs(case, rng):
    """dE/dt along the core's F equals the law's power minus the dissipation plus the disturbances'."""
    cfg = config(**CASES[case])
    sim, m = core(cfg), twin.build_model(cfg)
    npos = m.npos
    for t in (0.03, 0.11, 0.29):
        y = random_state(m, rng)
        mt = twin.payload_at(m, t)
        F = sim.rhs(y, t)
        # E is a quadratic form in y: its derivative along F is the central difference, for any step s
        # (s = sqrt(E(y) / E(F)) balances the round-off of the two evaluations)
        E, EF = twin.energy(m, y, mt), twin.energy(m, F, mt)
        s = float(np.sqrt(E / EF))
        dE = (twin.energy(m, y + s * F, mt) - twin.energy(m, y - s * F, mt)) / (2 * s)
        law = twin.inputs(m, y, t)
        yL_dot = m.L * y[npos] + y[npos + m.N]
        terms = (law.tau * y[npos], law.f * yL_dot, -twin.dissipation(m, y), twin.disturbance_power(m, y, t))
        # round-off: that of the energy exchanged between the link's kinetic and strain parts, ~ sqrt(E E(F))
        tol = 1e-9 * (sum(abs(x) for x in terms) + abs(dE)) + 64 * twin.EPS * np.sqrt(E * EF)
        assert abs(dE - sum(terms)) <= tol, (dE, terms)
