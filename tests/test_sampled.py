"""Sampled-data control: zero-order hold, measurement noise, backward differences, saturation, and the
quintic reference (the simulator's features beyond the paper's continuous-time law)."""
import math

import numpy as np
import pytest

import flexarm
from flexarm import _core, reference
from flexarm.config import ConfigError, paper_config

SHORT = {"time.duration": 0.2, "time.record_every": 5e-4}


def run(**changes):
    return flexarm.Simulator(paper_config().replace(**changes)).run()


def test_zero_order_hold_holds_between_samples():
    res = run(**{"time.duration": 0.1, "time.dt": 1e-4, "time.record_every": 1e-4,
                 "control.period": 5e-4})                      # 5 steps per sample, a record every step
    stride = 5
    for arr in (res.tau, res.f, res.a_hat[:, None]):
        blocks = arr[: (len(res) - 1) // stride * stride].reshape(-1, stride, arr.shape[1])
        assert np.all(blocks == blocks[:, :1, :])             # constant within each period
        assert np.any(blocks[1:, 0, :] != blocks[:-1, 0, :])  # and it does change at the samples
    W = res.W[: (len(res) - 1) // stride * stride].reshape(-1, stride, res.W.shape[1])
    assert np.all(W == W[:, :1, :])                           # the RBF weights move at the samples only


def test_fast_sampling_approaches_continuous_control():
    cont = run(**{"time.duration": 3.0})
    fast = run(**{"time.duration": 3.0, "control.period": 5e-4})
    err = np.max(np.abs(fast.theta - cont.theta))
    assert 0 < err < 5e-3
    np.testing.assert_allclose(fast.theta[-1], cont.theta[-1], atol=2e-3)


def test_slow_sampling_destabilises_the_papers_gains():
    """Sampled derivative feedback with rate c = k4 (Jt1 + Jm2) / (Jt1 Jm2) = 3467 1/s is unstable for
    T > 2/c = 0.58 ms: the paper's gains need a control rate above about 1.7 kHz."""
    with pytest.raises(flexarm.NumericalInstabilityError):
        run(**{"time.duration": 0.5, "control.period": 1e-3})


def test_saturation_clips_the_held_inputs():
    res = run(**SHORT, **{"control.period": 5e-4, "control.tau_max": 40.0, "control.f_max": 3.0})
    assert np.max(np.abs(res.tau)) == 40.0 and np.max(np.abs(res.f)) <= 3.0
    free = run(**SHORT, **{"control.period": 5e-4})
    assert np.max(np.abs(free.tau)) == pytest.approx(600.0)   # the t = 0 step the limit removes


NOISE = {"control.period": 5e-4, "control.noise_angle": 1e-4, "control.noise_rate": 1e-3,
         "control.noise_deflection": 1e-4, "control.noise_velocity": 1e-3, "control.noise_curvature": 1e-3,
         "control.noise_shear": 1e-2}


def test_noise_is_reproducible_under_a_seed():
    a = run(**SHORT, **NOISE, **{"control.seed": 7})
    b = run(**SHORT, **NOISE, **{"control.seed": 7})
    c = run(**SHORT, **NOISE, **{"control.seed": 8})
    clean = run(**SHORT, **{"control.period": 5e-4})
    np.testing.assert_array_equal(a.tau, b.tau)
    assert np.any(a.tau != c.tau) and np.any(a.tau != clean.tau)
    # the noise enters through the measurements: its effect on tau1 is about k1 sigma_theta + k2 sigma_rate
    late = a.t > 0.1
    assert 0.01 < np.std(a.tau[late, 0] - clean.tau[late, 0]) < 2.0


def test_backward_differences_track_and_amplify_noise():
    exact = run(**{"time.duration": 4.0, "control.period": 5e-4})
    bd = run(**{"time.duration": 4.0, "control.period": 5e-4, "control.velocity": "backward"})
    np.testing.assert_allclose(bd.theta[-1], exact.theta[-1], atol=1e-3)
    noisy = run(**{"time.duration": 1.0, "control.period": 5e-4, "control.velocity": "backward",
                   "control.noise_angle": 1e-4, "control.seed": 1})
    quiet = run(**{"time.duration": 1.0, "control.period": 5e-4, "control.velocity": "backward"})
    late = noisy.t > 0.5
    # rate noise ~ sqrt(2) sigma / T = 0.28 rad/s, times k2 = 350: tens of N m on tau1
    assert np.std(noisy.tau[late, 0] - quiet.tau[late, 0]) > 10.0


def test_quintic_reference_removes_the_torque_step():
    step = run(**{"time.duration": 1.0})
    quintic = run(**{"time.duration": 8.0, "target.profile": "quintic", "target.ramp_time": 2.0})
    assert np.max(np.abs(step.tau)) == pytest.approx(600.0)
    assert np.max(np.abs(quintic.tau)) < 20.0
    np.testing.assert_allclose(quintic.theta[-1], [0.5, 1.0], atol=1e-4)
    k = np.searchsorted(quintic.t, 1.0)                       # the middle of the ramp: half way
    assert 0.3 < quintic.theta[k, 0] / 0.5 < 0.7


def test_control_fields_are_validated_in_python_and_in_the_core():
    cases = [({"control.period": 7.5e-4}, "control.period"),
             ({"control.period": -1e-3}, "control.period"),
             ({"control.noise_angle": 1e-4}, "control.noise_angle"),
             ({"control.period": 5e-4, "control.noise_angle": -1.0}, "control.noise_angle"),
             ({"control.velocity": "backward"}, "control.velocity"),
             ({"control.velocity": "central", "control.period": 5e-4}, "control.velocity"),
             ({"control.tau_max": 10.0}, "control.tau_max"),
             ({"control.period": 5e-4, "control.f_max": 0.0}, "control.f_max"),
             ({"control.seed": -1}, "control.seed"),
             ({"control.seed": 1.5}, "control.seed"),
             ({"target.profile": "cubic"}, "target.profile"),
             ({"target.ramp_time": 0.0}, "target.ramp_time")]
    for changes, field in cases:
        with pytest.raises(ConfigError, match=field.replace(".", r"\.")):
            paper_config().replace(**changes)
        d = {}
        for dotted, value in changes.items():
            section, name = dotted.split(".")
            d.setdefault(section, {})[name] = value
        with pytest.raises(ValueError, match=field.replace(".", r"\.")):
            _core.validate_config(d)
    ok = paper_config().replace(**{"control.period": 5e-4, "control.tau_max": 50.0, "control.seed": 3})
    assert flexarm.Config.from_toml(ok.to_toml()) == ok
    assert _core.validate_config(ok.to_dict()) == ok.to_dict()
    assert paper_config().control.tau_max == math.inf


def test_the_numpy_reference_refuses_what_it_does_not_implement():
    with pytest.raises(ValueError, match="continuous-time law"):
        reference.Simulator(paper_config().replace(**{"control.period": 5e-4}))
    with pytest.raises(ValueError, match="continuous-time law"):
        reference.Simulator(paper_config().replace(**{"target.profile": "quintic"}))
