"""The adaptive integrator (time.integrator = "adaptive", TR-BDF2 with error control; docs/model.md §6).

What is checked: the tableau's order conditions; the order of the method and of its error estimate;
the global error's proportionality to the tolerance; agreement with a converged fixed-step run; the
NumPy twin to round-off. What every error-controlled scheme must do is checked for "adaptive", "radau"
and "dop853" (the `scheme` parameter; their own properties are in test_radau.py and test_dop853.py): records exactly on the
requested grid (dense output); steps that stop at control samples, payload changes and disturbance
onsets; a failure that keeps what was recorded; the step history; an interrupted run that resumes.
"""
import math

import numpy as np
import pytest

import flexarm
from flexarm import reference
from flexarm.config import ConfigError, paper_config

# a smooth case (no torque step at t = 0: the quintic reference), short
SMOOTH = paper_config().replace(**{"target.profile": "quintic", "time.duration": 1.0,
                                   "time.integrator": "adaptive"})


def adaptive(cfg, **kw):
    return cfg.replace(**{"time.integrator": "adaptive", **kw})


SCHEMES = pytest.mark.parametrize("scheme", ["adaptive", "radau", "dop853"])


@pytest.fixture(scope="module")
def converged():
    """The smooth case by the trapezoidal rule at dt = 5e-4/32 (its error is below 1e-9 here)."""
    cfg = SMOOTH.replace(**{"time.integrator": "trapezoidal", "time.dt": 5e-4 / 32, "time.record_every": 5e-3})
    return flexarm.Simulator(cfg).run()


def error(r, ref):
    return max(np.abs(r.theta - ref.theta).max(), np.abs(r.tip - ref.tip).max())


def test_the_tableau_is_second_order_with_a_third_order_embedded_solution():
    A = reference.AdaptiveIntegrator
    d, w = A.D, A.W
    c = np.array([0.0, 2 * d, 1.0])
    a = np.array([[0, 0, 0], [d, d, 0], [w, w, d]])
    b, bh = np.array(A.B), np.array(A.B_HAT)
    assert np.allclose(a.sum(1), c, atol=1e-15)
    assert np.allclose(a[2], b, atol=1e-15)             # stiffly accurate: y_n+1 is the last stage
    assert b.sum() == pytest.approx(1, abs=1e-15) and b @ c == pytest.approx(0.5, abs=1e-15)
    assert b @ c ** 2 != pytest.approx(1 / 3, abs=1e-3)  # b is order 2 only
    for x, want in [(bh.sum(), 1), (bh @ c, 1 / 2), (bh @ c ** 2, 1 / 3), (bh @ (a @ c), 1 / 6)]:
        assert x == pytest.approx(want, abs=1e-15)
    # the diagonal is the same in both implicit stages: one matrix I - d h J per step size
    assert a[1, 1] == a[2, 2] == d


def test_the_method_converges_at_second_order(converged):
    """Fixed steps (max_step = h, tolerances so loose that every step is accepted): the error falls 4x
    per halving of h."""
    errs = []
    for h in (0.01, 0.005, 0.0025):
        sim = flexarm.Simulator(SMOOTH.replace(**{"time.max_step": h, "time.dt": 5e-4, "time.rtol": 0.1,
                                                  "time.atol": 1.0}))
        r = sim.run()
        assert sim.newton_stats()["rejected_steps"] == 0
        assert np.allclose(sim.step_history()[5:-5, 1], h)
        errs.append(error(r, converged))
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(orders > 1.8) and np.all(orders < 2.3), (errs, orders)


def test_the_error_estimate_is_third_order_and_tracks_the_true_local_error():
    """One step from a state of a run (t = 0.1 s, the arm moving; a coarse grid, so that every mode
    is resolved by these steps): the estimate falls 8x per halving of h, as the local error of the
    second-order solution does, and it is that error (measured against 64 substeps)."""
    cfg = paper_config().replace(**{"grid.dx": 0.12})
    sim = reference.Simulator(cfg)
    sim.step(200)
    y, t = sim.state.copy(), sim.time
    model = sim.model
    est, true = [], []
    for h in (1e-3, 5e-4, 2.5e-4):
        integ = reference.AdaptiveIntegrator(model, h, 1e-6, 1e-8, math.inf)
        integ._refresh_jacobian(y, t)
        _, err, y1, _ = integ._attempt(y, t, h, reference.rhs(model, y, t))
        w = 1.0 / (1e-8 + 1e-6 * np.maximum(np.abs(y), np.abs(y1)))
        fine = reference.AdaptiveIntegrator(model, h / 64, 1e-6, 1e-8, math.inf)
        yf = y.copy()
        for k in range(64):                                # error (h/64)^3 per substep
            fine.h = h / 64
            fine.advance(yf, t + k * h / 64, t + (k + 1) * h / 64)
        est.append(err)
        true.append(float(np.sqrt(np.mean(((y1 - yf) * w) ** 2))))
    est_order = np.log2(np.array(est[:-1]) / np.array(est[1:]))
    true_order = np.log2(np.array(true[:-1]) / np.array(true[1:]))
    assert np.all(est_order > 2.8) and np.all(est_order < 3.5), est
    assert np.all(true_order > 2.8) and np.all(true_order < 3.5), true
    assert all(0.7 < e / tr < 1.3 for e, tr in zip(est, true)), (est, true)


def test_the_global_error_falls_with_the_tolerance_as_the_order_predicts(converged):
    """Error per step controlled to tol: the global error of an order-2 method goes as tol^(2/3)."""
    errs, steps = [], []
    tols = (1e-4, 1e-6)
    for tol in tols:
        sim = flexarm.Simulator(SMOOTH.replace(**{"time.rtol": tol, "time.atol": tol * 1e-2}))
        errs.append(error(sim.run(), converged))
        steps.append(sim.newton_stats()["accepted_steps"])
    slope = math.log(errs[0] / errs[1]) / math.log(tols[0] / tols[1])
    assert 0.45 < slope < 0.9, (errs, slope)
    step_slope = math.log(steps[1] / steps[0]) / math.log(tols[0] / tols[1])
    assert 0.2 < step_slope < 0.45, steps       # steps grow as tol^(-1/3)


def test_a_tight_tolerance_agrees_with_a_converged_fixed_step_run(converged):
    r = flexarm.Simulator(SMOOTH.replace(**{"time.rtol": 1e-7, "time.atol": 1e-9})).run()
    assert error(r, converged) < 3e-7
    assert np.abs(r.f - converged.f).max() < 1e-3 * np.abs(converged.f).max()


@SCHEMES
def test_records_lie_exactly_on_the_grid_of_the_fixed_step_run(scheme):
    # records every dt: several fall in one step of every scheme (dop853's are held below 1.3e-3 s by its
    # stability on the beam modes)
    cfg = SMOOTH.replace(**{"time.rtol": 1e-3, "time.atol": 1e-3, "time.integrator": scheme,
                            "time.record_every": SMOOTH.time.dt})
    a = flexarm.Simulator(cfg).run()
    b = flexarm.Simulator(cfg.replace(**{"time.integrator": "trapezoidal"})).run()
    assert a.t.shape == b.t.shape and np.array_equal(a.t, b.t)
    sim = flexarm.Simulator(cfg)
    sim.run()
    h = sim.step_history()
    assert h[:, 1].max() > 2 * cfg.time.record_every   # steps longer than the record interval
    assert sim.time == pytest.approx(1.0, abs=1e-12) and sim.steps == 2000


@SCHEMES
def test_dense_output_is_the_state_the_integration_passes_through(scheme):
    """A record between step ends (Hermite; Radau: the collocation polynomial; DOP853: its seventh-order
    interpolant) against the same run stopped exactly there."""
    cfg = SMOOTH.replace(**{"time.rtol": 1e-6, "time.atol": 1e-8, "time.duration": 0.6, "time.integrator": scheme})
    r = flexarm.Simulator(cfg).run()
    for k in (37, 81, 119):                              # records at t = 5 ms k
        sim = flexarm.Simulator(cfg)
        sim.step(10 * k)                                 # lands exactly on t_k
        assert sim.time == pytest.approx(r.t[k], abs=1e-15)
        N1 = r.u1.shape[1] - 1
        assert np.abs(sim.state[:2] - r.theta[k]).max() < 1e-7
        assert np.abs(sim.state[2:2 + N1] - r.u1[k, 1:]).max() < 1e-7


@SCHEMES
@pytest.mark.parametrize("what", ["control", "payload", "disturbance"])
def test_steps_stop_at_samples_payload_changes_and_disturbance_onsets(what, scheme):
    kw = {"time.rtol": 1e-4, "time.atol": 1e-6, "time.integrator": scheme}
    if what == "control":
        kw.update({"control.period": 5e-4, "time.dt": 1e-4, "time.duration": 0.2})
        stops = np.arange(1, 400) * 5e-4
    elif what == "payload":
        kw.update({"plant.mt_schedule": [[0.4115, 1.0], [0.7, 2.5]]})
        stops = np.array([0.4115, 0.7])
    else:
        kw.update({"disturbance.f2_kind": "step", "disturbance.f2_amplitude": 0.5, "disturbance.f2_time": 0.33333,
                   "disturbance.tau1_kind": "sine", "disturbance.tau1_amplitude": 0.1,
                   "disturbance.tau1_frequency": 3.0, "disturbance.tau1_time": 0.61})
        stops = np.array([0.33333, 0.61])
    sim = flexarm.Simulator(SMOOTH.replace(**kw))
    sim.run()
    ends = sim.step_history()[:, 0]
    nearest = np.abs(ends[None, :] - stops[:, None]).min(axis=1)
    assert nearest.max() < 1e-12, nearest


@SCHEMES
def test_the_inputs_after_a_sample_are_those_of_the_fixed_step_run(scheme):
    """Sampled-data control: held inputs change only at the samples, which both schemes hit."""
    cfg = SMOOTH.replace(**{"control.period": 5e-4, "time.dt": 1e-4, "time.duration": 0.3,
                            "time.rtol": 1e-7, "time.atol": 1e-9, "time.integrator": scheme})
    a = flexarm.Simulator(cfg).run()
    b = flexarm.Simulator(cfg.replace(**{"time.integrator": "trapezoidal", "time.dt": 1e-4 / 8,
                                         "time.record_every": 5e-3})).run()
    assert np.abs(a.tau - b.tau).max() < 1e-3 * np.abs(b.tau).max()


@SCHEMES
def test_a_failure_keeps_what_was_recorded_and_the_time_of_the_last_accepted_step(scheme):
    # a control period far too long for these gains: the sampled loop is unstable (as with any scheme)
    cfg = SMOOTH.replace(**{"control.period": 0.01, "time.integrator": scheme})
    sim = flexarm.Simulator(cfg)
    with pytest.raises(flexarm.NumericalInstabilityError) as info:
        sim.run()
    err = info.value
    part = err.partial_results
    assert part is not None and len(part.t) > 1 and np.isfinite(part.theta).all()
    assert np.all(np.diff(part.t) > 0) and part.t[-1] <= err.time + 1e-12
    assert sim.time == pytest.approx(err.time, abs=1e-12)


@pytest.mark.parametrize("case", ["plain", "payload", "disturbance"])
def test_the_core_and_the_numpy_twin_take_the_same_adaptive_steps(case, twin_case):
    cfg = twin_case(case, "adaptive")
    core = flexarm.Simulator(cfg)
    a = core.run()
    twin = reference.Simulator(cfg)
    b = twin.run()
    # The two differ in round-off only (and in the Jacobian: coloured against column-by-column
    # differences, equal to about sqrt(eps) relative), which moves the Newton iterates within the
    # Newton tolerance; where a decision sits at its threshold (accept, keep h) the two then take
    # different steps, each within the tolerance. The runs agree to a small fraction of atol.
    assert np.array_equal(a.t, b.t)
    assert np.abs(a.theta - b.theta).max() < 1e-8
    assert np.abs(a.tip - b.tip).max() < 1e-7
    assert np.abs(a.f - b.f).max() < 1e-4 * np.abs(a.f).max()      # f reads the tip velocities
    same = np.abs(a.tip - b.tip).max(axis=1) < 1e-14
    assert same[:20].all()                    # round-off alone, until the first decision differs
    na, nb = core.newton_stats()["accepted_steps"], b.diagnostics["accepted_steps"]
    assert abs(na - nb) <= 0.05 * na


@pytest.mark.parametrize("field,value", [("time.rtol", 0.0), ("time.rtol", 0.5), ("time.rtol", float("nan")),
                                         ("time.atol", 0.0), ("time.atol", -1e-8), ("time.atol", 2.0),
                                         ("time.max_step", 0.0), ("time.max_step", -1.0)])
def test_bad_tolerances_are_refused_naming_the_field(field, value):
    with pytest.raises(ConfigError) as info:
        adaptive(paper_config(), **{field: value})
    assert field in str(info.value)


@SCHEMES
def test_the_diagnostics_hold_the_step_history(scheme):
    sim = flexarm.Simulator(SMOOTH.replace(**{"time.duration": 0.2, "time.integrator": scheme}))
    r = sim.run()
    d = r.diagnostics
    h = np.asarray(d["step_history"])
    assert h.shape == (d["accepted_steps"], 2) and d["rejected_steps"] >= 0
    assert h[-1, 0] == pytest.approx(0.2, abs=1e-12) and np.all(np.diff(h[:, 0]) > 0)
    assert h[:, 1].sum() == pytest.approx(0.2, abs=1e-12)
    assert d["smallest_step"] == h[:, 1].min() and d["largest_step"] == h[:, 1].max()
    assert flexarm.Simulator(paper_config()).step_history().shape == (0, 2)


def test_a_long_history_is_thinned_to_bounded_memory_and_still_covers_the_run():
    cfg = adaptive(paper_config(), **{"time.rtol": 1e-6, "time.atol": 1e-8, "time.duration": 0.5})
    sim = flexarm.Simulator(cfg)
    sim.run()
    n, stride, h = sim.newton_stats()["accepted_steps"], sim.history_stride(), sim.step_history()
    assert n > 16384 and stride >= 2 and stride & (stride - 1) == 0   # thinned, by powers of two
    assert len(h) == n // stride and len(h) <= 16384
    assert np.all(np.diff(h[:, 0]) > 0) and h[-1, 0] > 0.5 - stride * h[:, 1].max()
    # the kept steps are those numbered stride, 2 stride, ...: their ends agree with a full history's
    # times of the same steps, which a run that stops early (before any thinning) also records (up to
    # its last few steps, which it shortens to land on its end)
    short = flexarm.Simulator(cfg)
    short.step(50)
    full = short.step_history()
    k = len(full) // stride - 3
    assert np.array_equal(full[stride - 1::stride][:k], h[:k])


@SCHEMES
def test_the_record_at_a_payload_change_shows_the_new_payload(scheme):
    cfg = paper_config().replace(**{"time.duration": 0.25, "plant.mt_schedule": [[0.2, 1.0]], "time.integrator": scheme})
    a = flexarm.Simulator(cfg).run()
    b = flexarm.Simulator(cfg.replace(**{"time.integrator": "trapezoidal"})).run()
    k = int(np.flatnonzero(np.isclose(a.t, 0.2))[0])
    assert a.a[k] == pytest.approx(b.a[k], rel=1e-5) and a.a[k - 1] - a.a[k] > 0.03   # the 1 kg payload


@SCHEMES
def test_an_interrupted_run_stops_on_the_grid_and_resumes_as_if_uninterrupted(scheme):
    # long enough that the first progress poll (after 0.05 s of wall time) comes well before the end
    cfg = paper_config().replace(**{"time.duration": 2.0, "time.rtol": 1e-7, "time.atol": 1e-8,
                                    "time.integrator": scheme})
    if scheme == "dop853":  # (its 2 s take 30 ms: short steps for a run that outlasts the first poll)
        cfg = cfg.replace(**{"time.max_step": 5e-5})
    whole = flexarm.Simulator(cfg).run()
    sim = flexarm.Simulator(cfg)

    def stop(fraction):
        if fraction > 0:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt) as info:
        sim.run(progress=stop)
    part = info.value.partial_results
    assert sim.time == pytest.approx(sim.steps * cfg.time.dt, abs=1e-15) and 0 < sim.time < 2.0
    rest = sim.run()
    t = np.concatenate([part.t, rest.t])
    assert np.array_equal(t, whole.t) and sim.time == pytest.approx(2.0, abs=1e-15)
    theta = np.concatenate([part.theta, rest.theta])
    assert np.abs(theta - whole.theta).max() < 1e-6          # the same trajectory, to the tolerance


@SCHEMES
def test_a_max_step_too_small_for_the_run_is_refused_and_check_survives_an_unstable_pilot(tmp_path, scheme):
    with pytest.raises(ConfigError, match=r"time.max_step = 1e-09 is out of range: expected max_step >= duration"):
        paper_config().replace(**{"time.duration": 1e3, "time.max_step": 1e-9, "time.integrator": scheme})
    with pytest.raises(ValueError, match="time.max_step"):
        flexarm._core.validate_config({"time": {"integrator": scheme, "duration": 1e3, "max_step": 1e-9}})
    if scheme != "adaptive":
        return
    import subprocess
    import sys
    path = tmp_path / "unstable.toml"
    path.write_text('[time]\nintegrator = "adaptive"\nduration = 1.0\n[control]\nperiod = 0.01\n')
    proc = subprocess.run([sys.executable, "-m", "flexarm", "check", str(path)], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "steps: not estimated: the pilot run" in proc.stdout and "exploded" in proc.stdout


def test_the_smallest_and_largest_steps_are_those_of_every_step():
    base = adaptive(paper_config(), **{"time.max_step": 2e-5})
    short = flexarm.Simulator(base.replace(**{"time.duration": 0.3})).run().diagnostics
    long = flexarm.Simulator(base.replace(**{"time.duration": 0.7})).run().diagnostics
    assert long["step_history_stride"] > 1 and short["step_history_stride"] == 1
    assert long["smallest_step"] <= short["smallest_step"] == pytest.approx(np.min(np.asarray(short["step_history"])[:, 1]))
    assert long["largest_step"] == pytest.approx(2e-5)


@SCHEMES
def test_a_failure_names_the_step_count_at_its_time(scheme):
    """An error-controlled run that fails inside one long segment (no control period, no records on the
    way) names the intervals of dt passed at the failure, not the count at the segment's start."""
    cfg = paper_config().replace(**{"time.integrator": scheme, "time.duration": 0.2, "time.record_every": 0.2,
                                    "disturbance.f2_kind": "step", "disturbance.f2_amplitude": 1e12,
                                    "disturbance.f2_time": 0.05})
    with pytest.raises(flexarm.NumericalInstabilityError) as err:
        flexarm.Simulator(cfg).run()
    e = err.value
    assert e.step == int(e.time / cfg.time.dt + 1e-9) and e.step > 90 and f"(step {e.step})" in str(e)
