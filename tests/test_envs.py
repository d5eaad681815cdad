"""The Gymnasium environment flexarm.envs.FlexArmEnv."""
import pickle
import subprocess
import sys
import warnings

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

import flexarm  # noqa: E402
from flexarm.config import paper_config  # noqa: E402
from flexarm.controllers import MEASUREMENTS, PythonRBFController  # noqa: E402
from flexarm.envs import ENV_ID, FlexArmEnv, measurement_vector  # noqa: E402
from gymnasium.utils.env_checker import check_env  # noqa: E402


def run_episode(env, actions, seed):
    obs, _ = env.reset(seed=seed)
    observations, rewards = [obs], []
    for a in actions:
        obs, reward, terminated, truncated, _ = env.step(a)
        observations.append(obs)
        rewards.append(reward)
        if terminated or truncated:
            break
    return np.array(observations), np.array(rewards)


@pytest.mark.parametrize("kwargs", [{}, {"residual": True, "init_angle_noise": 0.05, "observe_oracle": True}],
                         ids=["direct", "residual"])
def test_check_env_passes(kwargs):
    env = gymnasium.make(ENV_ID, episode_length=0.05, **kwargs)
    with warnings.catch_warnings():
        # The measurements (angles, rates, curvatures, ...) have no physical bounds, so the observation
        # Box is unbounded on purpose; check_env warns about exactly that, and only that is tolerated.
        warnings.filterwarnings("ignore", category=UserWarning,
                                message=r".*A Box observation space (minimum|maximum) value is -?infinity")
        check_env(env.unwrapped)
    env.close()


def test_spaces_and_observation_names():
    env = FlexArmEnv()
    assert env.observation_space.dtype == np.float64 and env.action_space.dtype == np.float64
    assert env.observation_names == tuple(n for n in MEASUREMENTS if n not in ("a", "a_dot"))
    assert env.observation_space.shape == (len(MEASUREMENTS) - 2,)
    oracle = FlexArmEnv(observe_oracle=True)
    assert oracle.observation_names == MEASUREMENTS
    obs, info = oracle.reset(seed=0)
    assert obs[MEASUREMENTS.index("a")] == pytest.approx(paper_config().plant.m2)  # a(0) = m2 at θ2 = 0
    np.testing.assert_array_equal(obs[MEASUREMENTS.index("e1")], -paper_config().target.theta1d)
    assert info["time"] == 0.0 and info["steps"] == 0


def test_deterministic_under_a_seed():
    actions = np.random.default_rng(7).uniform(-1, 1, (20, 4))
    kw = dict(episode_length=0.1, init_angle_noise=0.05)
    o1, r1 = run_episode(FlexArmEnv(**kw), actions, seed=123)
    o2, r2 = run_episode(FlexArmEnv(**kw), actions, seed=123)
    np.testing.assert_array_equal(o1, o2)
    np.testing.assert_array_equal(r1, r2)
    assert len(r1) == 20
    o3, _ = run_episode(FlexArmEnv(**kw), actions[:1], seed=124)
    assert not np.array_equal(o1[0], o3[0])                    # another seed, another start
    # and the same env reset with the same seed repeats itself
    env = FlexArmEnv(**kw)
    o4, r4 = run_episode(env, actions, seed=123)
    o5, r5 = run_episode(env, actions, seed=123)
    np.testing.assert_array_equal(o4, o5)
    np.testing.assert_array_equal(r4, r5)
    np.testing.assert_array_equal(o1, o4)


def test_initial_angle_perturbation_is_bounded_and_off_by_default():
    theta = [MEASUREMENTS.index("theta1"), MEASUREMENTS.index("theta2")]
    obs, _ = FlexArmEnv().reset(seed=3)
    np.testing.assert_array_equal(obs[theta], 0.0)
    env = FlexArmEnv(init_angle_noise=0.1)
    starts = np.array([env.reset(seed=s)[0][theta] for s in range(20)])
    assert np.all(np.abs(starts) <= 0.1) and np.std(starts) > 0.01


def test_the_hold_holds():
    env = FlexArmEnv(control_period=0.005, episode_length=0.1)
    env.reset(seed=0)
    sim = env.simulator
    assert sim.config.controller.kind == "none"                # direct mode: the action is the input
    for k, action in enumerate(([0.2, -0.4, 0.6, -0.8], [-1.0, 1.0, 0.0, 0.5]), 1):
        _, _, _, _, info = env.step(np.array(action))
        expected = np.array(action) * [50.0, 50.0, 20.0, 20.0]
        assert sim.held == (tuple(expected), "replace")
        np.testing.assert_array_equal(info["inputs"], expected)
        assert info["steps"] == k * env.substeps and info["time"] == pytest.approx(k * 0.005, rel=1e-12)
    assert env.simulator.steps == 2 * env.substeps == 20


@pytest.mark.parametrize("residual", [False, True], ids=["direct", "residual"])
def test_an_episode_is_its_held_inputs_run_through_the_core(residual):
    """A piecewise-constant action sequence through the environment equals the same held inputs
    applied to a Simulator directly, and every step after an action change equals a fresh solve."""
    cfg = paper_config().replace(**{"time.newton_tol": 1e-14})
    actions = np.random.default_rng(3).uniform(-1, 1, (8, 4))
    env = FlexArmEnv(cfg, residual=residual, control_period=0.0025, episode_length=0.02, observe_oracle=True)
    observations, _ = run_episode(env, actions, seed=0)
    scale = np.array([50.0, 50.0, 20.0, 20.0])
    mode = "add" if residual else "replace"
    sim = flexarm.Simulator(cfg.replace(**{"controller.kind": "rbf" if residual else "none"}))
    direct, worst = [sim.measurements()], 0.0
    for a in actions:
        y, t = sim.state.copy(), sim.time
        sim.hold(a * scale, mode)
        fresh = flexarm.Simulator(sim.config)
        fresh.set_state(y, time=t)
        fresh.hold(a * scale, mode)
        fresh.step(1)
        sim.step(1)
        worst = max(worst, float(np.max(np.abs(sim.state - fresh.state)) / (1 + np.max(np.abs(y)))))
        sim.step(env.substeps - 1)
        direct.append(sim.measurements())
    np.testing.assert_array_equal(observations, np.array(direct))
    assert worst <= 1e-12


def test_action_scaling_and_clipping():
    env = FlexArmEnv(tau_max=10.0, f_max=4.0, w_e=0.0, w_v=0.0, w_u=1.0, control_period=0.001)
    env.reset(seed=0)
    _, reward, _, _, info = env.step(np.array([2.0, -3.0, 0.5, -0.25]))
    np.testing.assert_array_equal(info["action"], [1.0, -1.0, 0.5, -0.25])
    np.testing.assert_array_equal(info["inputs"], [10.0, -10.0, 2.0, -1.0])
    assert reward == pytest.approx(-(1 + 1 + 0.25 + 0.0625) * 0.001, rel=1e-15)
    assert env.action_space.contains(info["action"])
    with pytest.raises(ValueError, match="expected an action of shape \\(4,\\)"):
        env.step(np.zeros(3))
    with pytest.raises(ValueError, match="must be finite"):
        env.step(np.array([0.0, np.nan, 0.0, 0.0]))


def test_reward_is_the_documented_cost():
    env = FlexArmEnv(control_period=0.002, w_e=2.0, w_v=30.0, w_u=0.5)
    env.reset(seed=0)
    obs, reward, _, _, info = env.step(np.array([0.1, 0.2, -0.3, 0.4]))
    m = dict(zip(env.observation_names, obs))
    cost = 2.0 * (m["e1"] ** 2 + m["e2"] ** 2) + 30.0 * (m["u1E"] ** 2 + m["u2E"] ** 2) + 0.5 * 0.3
    assert reward == pytest.approx(-cost * 0.002, rel=1e-14)
    assert sum(info["cost"].values()) == pytest.approx(cost, rel=1e-14)


def test_residual_with_zero_action_is_the_paper_law():
    cfg = paper_config().replace(**{"time.duration": 0.5, "time.record_every": 0.005})
    ref = flexarm.Simulator(cfg).run()
    env = FlexArmEnv(cfg, residual=True, control_period=0.005, episode_length=0.5, observe_oracle=True)
    obs, _ = env.reset(seed=0)
    theta = [MEASUREMENTS.index("theta1"), MEASUREMENTS.index("theta2")]
    got, times, truncated = [obs[theta]], [0.0], False
    while not truncated:
        obs, _, terminated, truncated, info = env.step(np.zeros(4))
        assert not terminated
        got.append(obs[theta])
        times.append(info["time"])
    np.testing.assert_allclose(times, ref.t, rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.array(got), ref.theta, rtol=0, atol=1e-10)
    assert np.ptp(ref.theta[:, 1]) > 0.1                        # the arm really moved
    # the observation is the measurement vector the controller sees
    np.testing.assert_array_equal(obs, measurement_vector(env.simulator))
    # a base controller given explicitly behaves like residual=True
    other = FlexArmEnv(cfg, residual=PythonRBFController(cfg), control_period=0.005, episode_length=0.05)
    first = FlexArmEnv(cfg, residual=True, control_period=0.005, episode_length=0.05)
    np.testing.assert_allclose(run_episode(other, np.zeros((10, 4)), 0)[0],      # Python law vs built-in:
                               run_episode(first, np.zeros((10, 4)), 0)[0], rtol=1e-12, atol=1e-12)  # round-off


def test_residual_is_added_to_the_law():
    cfg = paper_config()
    env = FlexArmEnv(cfg, residual=True, control_period=0.001)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([0.5, 0.0, 0.0, -0.5]))
    sim = env.simulator
    sim.release()
    base = sim.inputs(sim.state)
    np.testing.assert_allclose(info["inputs"], [base["tau1"] + 25.0, base["tau2"], base["f1"], base["f2"] - 10.0],
                               rtol=1e-14, atol=1e-12)


@pytest.mark.parametrize("integrator, dt, message", [("trapezoidal", 5e-4, "did not converge"),
                                                     ("explicit", 2.5e-4, "state exploded")])
def test_terminates_on_blow_up(integrator, dt, message):
    cfg = paper_config().replace(**{"time.integrator": integrator, "time.dt": dt})
    env = FlexArmEnv(cfg, tau_max=1e12, f_max=1e12, instability_penalty=500.0)
    obs0, _ = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(np.ones(4))
    assert terminated and not truncated
    assert reward == -500.0
    assert np.all(np.isfinite(obs)) and env.observation_space.contains(obs)
    np.testing.assert_array_equal(obs, obs0)                    # the last completed step's observation
    assert message in info["error"] and info["time"] < env.control_period
    with pytest.raises(RuntimeError, match="episode has ended.*reset"):
        env.step(np.zeros(4))
    env.reset(seed=0)                                         # usable again
    env.step(np.zeros(4))


def test_truncates_at_the_episode_length():
    env = FlexArmEnv(control_period=0.01, episode_length=0.035)   # rounded up to 4 periods
    env.reset()
    flags = [env.step(np.zeros(4))[3] for _ in range(4)]
    assert flags == [False, False, False, True] and env.max_steps == 4
    with pytest.raises(RuntimeError, match="truncated"):
        env.step(np.zeros(4))


@pytest.mark.parametrize("kwargs, error, match", [
    ({"control_period": 0.0012}, ValueError, r"control_period = 0.0012 s is not a multiple of time.dt = 0.0005 s"),
    ({"control_period": 0.0002}, ValueError, r"not a multiple of time.dt.*e.g. 0.0005 s"),
    ({"control_period": 0.0}, ValueError, r"control_period = 0.0 is out of range: expected a finite control_period > 0"),
    ({"control_period": float("inf")}, ValueError, r"control_period = inf is out of range"),
    ({"control_period": "1ms"}, TypeError, r"control_period must be a real number, got str"),
    ({"episode_length": 0.001}, ValueError, r"episode_length = 0.001 s is out of range: expected "
                                            r"episode_length >= control_period = 0.005 s"),
    ({"tau_max": -1.0}, ValueError, r"tau_max = -1.0 is out of range"),
    ({"f_max": 0}, ValueError, r"f_max = 0 is out of range"),
    ({"w_v": float("nan")}, ValueError, r"w_v = nan is out of range: expected a finite w_v >= 0"),
    ({"init_angle_noise": -0.1}, ValueError, r"init_angle_noise = -0.1 is out of range"),
    ({"residual": "yes"}, TypeError, r"residual must be a bool or a flexarm.controllers.Controller, got str"),
    ({"observe_oracle": 1}, TypeError, r"observe_oracle must be a bool"),
    ({"render_mode": "human"}, ValueError, r"render_mode = 'human' is not supported"),
    ({"config": {"time": {}}}, TypeError, r"config must be a flexarm.Config, got dict"),
])
def test_bad_arguments_give_clear_errors(kwargs, error, match):
    with pytest.raises(error, match=match):
        FlexArmEnv(**kwargs)


def test_bad_calls_give_clear_errors():
    env = FlexArmEnv()
    with pytest.raises(RuntimeError, match="call reset\\(\\) before step\\(\\)"):
        env.step(np.zeros(4))
    with pytest.raises(ValueError, match="takes no options, got \\['theta'\\]"):
        env.reset(options={"theta": 0.1})
    with pytest.raises(TypeError, match=r"options = 'str' has the wrong type \(str\): expected None or a mapping"):
        env.reset(options="str")
    explicit = paper_config().replace(**{"time.integrator": "explicit"})   # dt above the stability limit
    with pytest.raises(ValueError, match="stability limit"):
        FlexArmEnv(explicit)


def test_gymnasium_make_works():
    env = gymnasium.make(ENV_ID, control_period=0.01, episode_length=0.03)
    assert env.spec.id == ENV_ID and isinstance(env.unwrapped, FlexArmEnv)
    obs, _ = env.reset(seed=1)
    assert obs.shape == env.observation_space.shape
    done, steps = False, 0
    while not done:
        obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
        done, steps = terminated or truncated, steps + 1
    assert steps == 3 and truncated and np.isfinite(reward)
    env.close()


def test_import_flexarm_does_not_import_gymnasium():
    code = ("import sys, flexarm, flexarm.controllers, flexarm.plot, flexarm.summary; "
            "flexarm.Simulator; assert 'gymnasium' not in sys.modules, 'gymnasium imported'; "
            "import flexarm.envs; assert 'gymnasium' in sys.modules; "
            "import gymnasium; gymnasium.make('flexarm/TwoLinkFlexible-v0').reset(seed=0)")
    subprocess.run([sys.executable, "-W", "error", "-c", code], check=True, capture_output=True)


def test_actions_must_be_numbers_and_a_raising_base_law_ends_the_episode():
    env = FlexArmEnv(episode_length=0.05)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action = \['0.5', '0.5', '0.5', '0.5'\] is not valid: expected 4 real"):
        env.step(["0.5"] * 4)
    from flexarm.controllers import Controller

    class Raises(Controller):
        armed = False

        def compute(self, m, x):
            if self.armed:
                raise ZeroDivisionError("base law bug")
            return (0.0, 0.0, 0.0, 0.0), 0.0, None

    law = Raises()
    env = FlexArmEnv(residual=law, episode_length=0.05)
    env.reset(seed=0)
    law.armed = True
    with pytest.raises(ZeroDivisionError, match="base law bug"):
        env.step(np.zeros(4))
    with pytest.raises(RuntimeError, match=r"the episode has ended \(ended by ZeroDivisionError: base law bug\)"):
        env.step(np.zeros(4))
    law.armed = False
    env.reset(seed=0)
    env.step(np.zeros(4))


def test_the_explicit_integrator_terminates_on_a_nan_law_instead_of_raising():
    from flexarm.controllers import Controller

    class NanLater(Controller):
        def compute(self, m, x):
            return (float("nan") if m.theta1 > 1e-3 else 0.0, 0.0, 0.0, 0.0), 0.0, None

    cfg = paper_config().replace(**{"time.integrator": "explicit", "time.dt": 2.5e-4})
    env = FlexArmEnv(cfg, residual=NanLater(), episode_length=1.0)
    env.reset(seed=0)
    terminated = False
    for _ in range(200):
        _, reward, terminated, _, info = env.step(np.ones(4))
        if terminated:
            break
    assert terminated and "returned tau1 = nan" in info["error"]
    assert np.all(np.isnan(info["inputs"]))                    # the law gives no inputs there


def test_rgb_array_frames_come_from_the_animation_drawer():
    """render_mode="rgb_array": an RGB frame of the arm at the current state, drawn by flexarm animate's
    drawer; it changes as the arm moves; "human" is refused with a hint."""
    env = gymnasium.make(ENV_ID, render_mode="rgb_array", episode_length=0.1, residual=True)
    assert env.spec.max_episode_steps == 20
    env.reset(seed=0)
    first = env.render()
    assert first.ndim == 3 and first.shape[2] == 3 and first.dtype == np.uint8
    for _ in range(10):
        env.step(np.zeros(4))
    moved = env.render()
    assert moved.shape == first.shape and np.any(moved != first)
    # one frame size for a whole episode, however far the arm swings (the view is its whole reach)
    swing = FlexArmEnv(render_mode="rgb_array", control_period=0.05, episode_length=0.5)
    swing.reset(seed=0)
    shapes = {swing.render().shape}
    for _ in range(10):
        swing.step(np.array([1.0, 1.0, 0.0, 0.0]))
    shapes.add(swing.render().shape)
    theta = [swing.observation_names.index("theta1"), swing.observation_names.index("theta2")]
    assert np.all(np.abs(swing._obs[theta]) > 0.5)              # it did swing
    assert shapes == {first.shape}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)   # gymnasium's notes on unbounded Box spaces
        check_env(FlexArmEnv(render_mode="rgb_array", episode_length=0.05), skip_render_check=False)
    with pytest.raises(ValueError, match="render_mode = 'human' is not supported: expected None or 'rgb_array'"):
        FlexArmEnv(render_mode="human")
    assert FlexArmEnv().render() is None


def test_record_video_writes_an_episode(tmp_path):
    """gymnasium.wrappers.RecordVideo over the rgb_array frames (moviepy is in the test extra): an
    episode in which the arm swings far, so that frames sized by the pose would differ."""
    pytest.importorskip("moviepy")
    from gymnasium.wrappers import RecordVideo

    env = RecordVideo(gymnasium.make(ENV_ID, render_mode="rgb_array", control_period=0.05, episode_length=0.5),
                      str(tmp_path / "videos"), episode_trigger=lambda k: True, disable_logger=True)
    env.reset(seed=0)
    done, steps = False, 0
    while not done:
        _, _, terminated, truncated, _ = env.step(np.array([1.0, 1.0, 0.0, 0.0]))
        done, steps = terminated or truncated, steps + 1
    env.close()
    assert steps == 10 and truncated
    videos = list((tmp_path / "videos").glob("*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 0


@pytest.mark.parametrize("make", [False, True], ids=["FlexArmEnv", "gymnasium.make"])
def test_episode_length_sets_the_episode_however_the_env_is_made(make):
    """episode_length = 10 s of 5 ms periods is 2000 steps, through gymnasium.make too (whose
    registration once cut every episode at 1000 steps, 5 s)."""
    def steps_to_truncation(env):
        env.reset(seed=0)
        for k in range(1, 5000):
            _, _, terminated, truncated, _ = env.step(np.zeros(4))
            assert not terminated
            if truncated:
                return k
        raise AssertionError("never truncated")

    kw = dict(control_period=0.005, episode_length=10.0)
    env = gymnasium.make(ENV_ID, **kw) if make else FlexArmEnv(**kw)
    assert steps_to_truncation(env) == 2000 == env.unwrapped.max_steps
    if make:
        assert env.spec.max_episode_steps == 2000
        default = gymnasium.make(ENV_ID)                        # the defaults as before: 5 s, 1000 steps
        assert steps_to_truncation(default) == 1000 and default.spec.max_episode_steps == 1000
        shorter = gymnasium.make(ENV_ID, max_episode_steps=7, **kw)   # a TimeLimit asked for still cuts
        assert steps_to_truncation(shorter) == 7 and shorter.spec.max_episode_steps == 7
    else:
        assert env.spec is None


@pytest.mark.parametrize("make", [False, True], ids=["FlexArmEnv", "gymnasium.make"])
def test_a_closed_env_says_so(make):
    env = gymnasium.make(ENV_ID, episode_length=0.05) if make else FlexArmEnv(episode_length=0.05)
    env.reset(seed=0)
    env.step(np.zeros(4))
    env.close()
    env.close()                                               # closing again does nothing
    with pytest.raises(RuntimeError, match=r"step\(\) on a closed environment: FlexArmEnv\(direct, .*\) "
                                           r"was closed by close\(\); make a new one"):
        env.step(np.zeros(4))
    with pytest.raises(RuntimeError, match=r"reset\(\) on a closed environment: FlexArmEnv"):
        env.reset(seed=0)
    with pytest.raises(RuntimeError, match=r"render\(\) on a closed environment"):
        env.unwrapped.render()
    with pytest.raises(RuntimeError, match=r"env.simulator on a closed environment"):
        env.unwrapped.simulator
    made = rf" \(made as {ENV_ID}\)" if make else ""                # and how it was made
    with pytest.raises(RuntimeError, match=rf"f_max = 20 N\){made} was closed by close\(\)"):
        env.step(np.zeros(4))


def _roundtrip(env):
    return pickle.loads(pickle.dumps(env))


@pytest.mark.parametrize("kwargs", [{}, {"residual": True, "init_angle_noise": 0.05, "observe_oracle": True}],
                         ids=["direct", "residual"])
def test_a_pickled_env_goes_on_where_it_was(kwargs):
    """Unpickled mid-episode, the environment takes the next steps the original takes, bit for bit
    (the trapezoidal rule's reused Jacobian included: the episode is replayed), and its random
    generator goes on the same way at the next reset."""
    env = FlexArmEnv(episode_length=0.1, **kwargs)
    env.reset(seed=5)
    actions = np.random.default_rng(1).uniform(-1, 1, (12, 4))
    for a in actions[:7]:
        env.step(a)
    copy = _roundtrip(env)
    assert isinstance(copy, FlexArmEnv) and repr(copy) == repr(env)
    np.testing.assert_array_equal(copy.simulator.state, env.simulator.state)
    assert copy.simulator.time == env.simulator.time and copy.simulator.steps == env.simulator.steps
    for a in actions[7:]:
        o1, r1, term1, trunc1, i1 = env.step(a)
        o2, r2, term2, trunc2, i2 = copy.step(a)
        np.testing.assert_array_equal(o2, o1)
        assert (r2, term2, trunc2, i2["time"], i2["steps"]) == (r1, term1, trunc1, i1["time"], i1["steps"])
        np.testing.assert_array_equal(i2["inputs"], i1["inputs"])
    np.testing.assert_array_equal(copy.reset()[0], env.reset()[0])   # the generator is pickled too
    np.testing.assert_array_equal(_roundtrip(env).step(actions[0])[0], env.step(actions[0])[0])


def test_pickles_of_fresh_ended_closed_and_made_envs():
    fresh = _roundtrip(FlexArmEnv(control_period=0.01, episode_length=0.02))
    with pytest.raises(RuntimeError, match="call reset\\(\\) before step\\(\\)"):
        fresh.step(np.zeros(4))
    np.testing.assert_array_equal(fresh.reset(seed=0)[0], FlexArmEnv().reset(seed=0)[0])
    fresh.step(np.zeros(4))
    assert fresh.step(np.zeros(4))[3]
    with pytest.raises(RuntimeError, match="episode has ended \\(truncated"):
        _roundtrip(fresh).step(np.zeros(4))
    # a failed episode stays failed, at the last completed step's state
    cfg = paper_config().replace(**{"time.integrator": "explicit", "time.dt": 2.5e-4})
    failed = FlexArmEnv(cfg, tau_max=1e12, f_max=1e12)
    obs0, _ = failed.reset(seed=0)
    assert failed.step(np.ones(4))[2]
    again = _roundtrip(failed)
    with pytest.raises(RuntimeError, match="episode has ended \\(terminated"):
        again.step(np.zeros(4))
    np.testing.assert_array_equal(again.simulator.state, failed.simulator.state)
    np.testing.assert_array_equal(again.reset(seed=0)[0], obs0)
    # closed stays closed
    closed = FlexArmEnv()
    closed.close()
    with pytest.raises(RuntimeError, match="closed environment"):
        _roundtrip(closed).reset()
    # through gymnasium.make's wrappers, the specification and a Python base law included
    made = gymnasium.make(ENV_ID, episode_length=0.02, control_period=0.01, residual=PythonRBFController(paper_config()))
    made.reset(seed=0)
    made.step(np.zeros(4))
    other = _roundtrip(made)
    assert other.spec.id == ENV_ID and other.spec.kwargs.keys() == made.spec.kwargs.keys()
    assert other.spec.max_episode_steps == 2 and other.unwrapped.spec.kwargs["residual"] is other.unwrapped.controller
    np.testing.assert_array_equal(other.step(np.zeros(4))[0], made.step(np.zeros(4))[0])


def _constant_law(m, x, p, u, dx):
    u[0] = 0.0


def test_a_compiled_base_law_pickles_and_a_base_law_that_cannot_is_refused_clearly():
    pytest.importorskip("numba")
    from flexarm.controllers import CompiledController, Controller

    env = FlexArmEnv(residual=CompiledController(_constant_law, params=[1.0]), episode_length=0.05)
    env.reset(seed=0)
    env.step(np.zeros(4))
    copy = _roundtrip(env)   # the law's function by reference, its parameters; compiled again on use
    np.testing.assert_array_equal(copy.step(np.full(4, 0.1))[0], env.step(np.full(4, 0.1))[0])

    class Holder(Controller):
        def __init__(self):
            self.gain = lambda e: -e   # a lambda does not pickle

        def compute(self, m, x):
            return (self.gain(m.e1), 0.0, 0.0, 0.0), 0.0, None

    env = FlexArmEnv(residual=Holder(), episode_length=0.05)
    env.reset(seed=0)
    with pytest.raises(TypeError, match=r"cannot pickle FlexArmEnv\(residual, .*\): its base law .*Holder.* does not "
                                        r"pickle"):
        pickle.dumps(env)


def test_the_action_scale_defaults_to_the_configurations_actuator_limits():
    cfg = paper_config().replace(**{"control.tau_max": 30.0, "control.f_max": 8.0, "control.period": 0.001})
    env = FlexArmEnv(cfg)
    assert (env.tau_max, env.f_max) == (30.0, 8.0)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([1.0, -1.0, 1.0, -1.0]))
    np.testing.assert_array_equal(info["inputs"], [30.0, -30.0, 8.0, -8.0])   # full scale is the actuator's
    assert (FlexArmEnv(cfg, tau_max=10.0).tau_max, FlexArmEnv().tau_max, FlexArmEnv().f_max) == (10.0, 50.0, 20.0)
