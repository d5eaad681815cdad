"""The Gymnasium environment of the single flexible link: flexarm.envs.SingleLinkEnv,
"flexarm/SingleLinkFlexible-v0"."""
import pickle
import warnings

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

import flexarm  # noqa: E402
from flexarm import _core  # noqa: E402
from flexarm.config import paper_config  # noqa: E402
from flexarm.controllers import Controller  # noqa: E402
from flexarm.envs import ENV_ID, SINGLE_LINK_ENV_ID, FlexArmEnv, SingleLinkEnv, measurement_vector  # noqa: E402
from gymnasium.utils.env_checker import check_env  # noqa: E402

NAMES = ("theta", "dtheta", "e", "de", "wL", "yL_dot", "wpp0", "wppL", "wpppL")
SCALE = np.array([5.0, 2.0])           # the default (tau_max, f_max)


def single_link(**sections):
    return flexarm.Config.from_dict({"plant": {"kind": "single_link", **sections.pop("plant", {})}, **sections})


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


def unbounded_box_warnings_only():
    """check_env remarks on the unbounded observation Box (the measurements have no physical bounds);
    only that is tolerated."""
    warnings.filterwarnings("ignore", category=UserWarning,
                            message=r".*A Box observation space (minimum|maximum) value is -?infinity")


def test_gymnasium_make_works():
    assert SINGLE_LINK_ENV_ID == "flexarm/SingleLinkFlexible-v0" and SINGLE_LINK_ENV_ID in gymnasium.registry
    env = gymnasium.make(SINGLE_LINK_ENV_ID, control_period=0.01, episode_length=0.03)
    assert env.spec.id == SINGLE_LINK_ENV_ID and isinstance(env.unwrapped, SingleLinkEnv)
    assert env.spec.max_episode_steps == 3
    assert env.observation_space.shape == (9,) and env.action_space.shape == (2,)
    assert env.observation_space.dtype == np.float64 and env.action_space.dtype == np.float64
    obs, info = env.reset(seed=1)
    assert obs.shape == (9,) and info["time"] == 0.0 and info["steps"] == 0
    done, steps = False, 0
    while not done:
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        done, steps = terminated or truncated, steps + 1
    assert steps == 3 and truncated and not terminated and np.isfinite(reward)
    assert info["steps"] == 60 and set(info) == {"time", "steps", "inputs", "action", "cost"}
    assert set(info["cost"]) == {"tracking", "vibration", "effort"}
    env.close()
    default = gymnasium.make(SINGLE_LINK_ENV_ID)              # 5 s of 5 ms actions, as the two-link arm's
    assert default.spec.max_episode_steps == 1000 == default.unwrapped.max_steps
    # the two-link registration is untouched
    assert isinstance(gymnasium.make(ENV_ID).unwrapped, FlexArmEnv)
    assert not isinstance(gymnasium.make(ENV_ID).unwrapped, SingleLinkEnv)


@pytest.mark.parametrize("kwargs", [{}, {"residual": True, "init_angle_noise": 0.05},
                                    {"residual": True, "law": "adaptive"}],
                         ids=["direct", "residual", "adaptive"])
def test_check_env_passes(kwargs):
    env = gymnasium.make(SINGLE_LINK_ENV_ID, episode_length=0.05, **kwargs)
    with warnings.catch_warnings():
        unbounded_box_warnings_only()
        check_env(env.unwrapped)
    env.close()


def test_spaces_names_and_the_initial_observation():
    env = SingleLinkEnv()
    assert env.plant_kind == "single_link"
    assert env.observation_names == NAMES == tuple(m[0] for m in _core.PLANTS["single_link"]["measurements"])
    assert env.input_names == ("tau", "f")
    assert env.tau_max == 5.0 and env.f_max == 2.0
    assert SingleLinkEnv(observe_oracle=True).observation_names == NAMES   # the plant has no oracle entry
    obs, info = env.reset(seed=0)
    m = dict(zip(NAMES, obs))
    assert m["theta"] == 0.0 and m["e"] == 0.0                 # θ(0) = 0 = θd(0): the quintic move starts there
    np.testing.assert_array_equal(info["inputs"], [0.0, 0.0])
    assert info["cost"] == {"tracking": 0.0, "vibration": 0.0, "effort": 0.0}
    obs, info = SingleLinkEnv(single_link(target={"profile": "step", "theta_d": 1.0})).reset(seed=0)
    assert dict(zip(NAMES, obs))["e"] == -1.0 and info["cost"]["tracking"] == 1.0   # a set-point of 1 rad


def test_reset_with_a_seed_is_reproducible():
    actions = np.random.default_rng(7).uniform(-1, 1, (20, 2))
    kw = dict(episode_length=0.1, init_angle_noise=0.05)
    o1, r1 = run_episode(SingleLinkEnv(**kw), actions, seed=123)
    o2, r2 = run_episode(SingleLinkEnv(**kw), actions, seed=123)
    np.testing.assert_array_equal(o1, o2)
    np.testing.assert_array_equal(r1, r2)
    assert len(r1) == 20
    o3, _ = run_episode(SingleLinkEnv(**kw), actions[:1], seed=124)
    assert o1[0, 0] != o3[0, 0] and abs(o1[0, 0]) <= 0.05       # another seed, another hub angle
    env = SingleLinkEnv(**kw)                                  # the same env reset with the same seed
    o4, r4 = run_episode(env, actions, seed=123)
    o5, r5 = run_episode(env, actions, seed=123)
    np.testing.assert_array_equal(o4, o5)
    np.testing.assert_array_equal(r4, r5)
    np.testing.assert_array_equal(o1, o4)
    obs, _ = SingleLinkEnv().reset(seed=3)                     # no perturbation by default
    assert obs[0] == 0.0
    starts = np.array([SingleLinkEnv(init_angle_noise=0.1).reset(seed=s)[0][0] for s in range(10)])
    assert np.all(np.abs(starts) <= 0.1) and np.std(starts) > 0.01


def test_the_classical_law_as_residual_tracks_theta_d_as_the_simulator_does():
    cfg = single_link(time={"duration": 4.0, "record_every": 0.005})
    ref = flexarm.Simulator(cfg).run()                          # the classical law, the plant's default
    env = SingleLinkEnv(cfg, residual=True, episode_length=4.0)
    assert env.simulator.config.controller.kind == "classical"
    obs, _ = env.reset(seed=0)
    got, times, truncated = [obs], [0.0], False
    while not truncated:
        obs, _, terminated, truncated, info = env.step(np.zeros(2))
        assert not terminated
        got.append(obs)
        times.append(info["time"])
    got = np.array(got)
    np.testing.assert_allclose(times, ref.t, rtol=0, atol=1e-12)
    np.testing.assert_allclose(got[:, 0], ref.theta, rtol=0, atol=1e-10)
    np.testing.assert_allclose(got[:, 4], ref.tip, rtol=0, atol=1e-10)
    assert abs(got[-1, 2]) < 1e-3 and abs(got[-1, 0] - 0.5) < 1e-3   # e -> 0: θ reaches θd = 0.5 rad
    assert np.max(np.abs(got[:, 4])) > 0.02                         # and the link did bend on the way
    np.testing.assert_allclose(info["inputs"], [ref.tau[-1], ref.f[-1]], rtol=0, atol=1e-10)


def test_the_classical_law_as_the_agent_tracks_theta_d():
    """Direct mode, the agent being the classical law sampled every control period: τ = -kp e - kd ė,
    F = -ks ẏ(L), from the observation."""
    env = SingleLinkEnv(control_period=0.005, episode_length=4.0)
    assert env.simulator.config.controller.kind == "none"
    obs, _ = env.reset(seed=0)
    truncated, rewards = False, []
    while not truncated:
        m = dict(zip(env.observation_names, obs))
        u = np.array([-20.0 * m["e"] - 5.0 * m["de"], -2.0 * m["yL_dot"]])
        obs, reward, terminated, truncated, info = env.step(u / SCALE)
        assert not terminated
        rewards.append(reward)
    m = dict(zip(env.observation_names, obs))
    assert abs(m["e"]) < 5e-3 and abs(m["wL"]) < 1e-3 and abs(m["dtheta"]) < 1e-2
    assert min(rewards) < -1e-5 and rewards[-1] > 1e-6 * min(rewards)   # the cost rises in the move, falls as it settles


def test_a_python_classical_law_as_the_base_law_is_the_built_in_one():
    class Classical(Controller):
        plants = ("single_link",)
        reads = ("e", "de", "yL_dot")

        def compute(self, m, x):
            return (-20.0 * m.e - 5.0 * m.de, -2.0 * m.yL_dot), 0.0, None

    kw = dict(control_period=0.005, episode_length=0.1)
    ours = run_episode(SingleLinkEnv(residual=Classical(), **kw), np.full((20, 2), 0.1), 0)
    builtin = run_episode(SingleLinkEnv(residual=True, **kw), np.full((20, 2), 0.1), 0)
    np.testing.assert_allclose(ours[0], builtin[0], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(ours[1], builtin[1], rtol=1e-10, atol=1e-15)


def test_the_observation_is_the_simulators_measurements():
    env = SingleLinkEnv(residual=True, control_period=0.0025, episode_length=0.05)
    obs, _ = env.reset(seed=0)
    np.testing.assert_array_equal(obs, env.simulator.measurements())
    for a in np.random.default_rng(2).uniform(-1, 1, (20, 2)):
        obs, _, _, _, _ = env.step(a)
        np.testing.assert_array_equal(obs, env.simulator.measurements())
        np.testing.assert_array_equal(obs, measurement_vector(env.simulator))
        assert obs.dtype == np.float64 and env.observation_space.contains(obs)


@pytest.mark.parametrize("residual", [False, True], ids=["direct", "residual"])
def test_an_episode_is_its_held_inputs_run_through_a_simulator(residual):
    """The environment's episode equals, bit for bit, the same held inputs applied to a
    flexarm.Simulator directly: observations, inputs, time and state."""
    cfg = single_link(plant={"Jt": 0.01})                       # with the tip slope among the states
    actions = np.random.default_rng(3).uniform(-1, 1, (12, 2))
    env = SingleLinkEnv(cfg, residual=residual, control_period=0.0025, episode_length=0.03)
    obs, _ = env.reset(seed=0)
    observations, inputs = [obs], []
    for a in actions:
        obs, _, terminated, truncated, info = env.step(a)
        observations.append(obs)
        inputs.append(info["inputs"])
        assert not terminated
    assert truncated
    mode = "add" if residual else "replace"
    sim = flexarm.Simulator(cfg.replace(**{"controller.kind": "classical" if residual else "none"}))
    direct, direct_inputs = [sim.measurements()], []
    for a in actions:
        sim.hold(a * SCALE, mode)
        sim.step(env.substeps)
        direct.append(sim.measurements())
        signals = sim.inputs(sim.state)
        direct_inputs.append([signals["tau"], signals["f"]])
    np.testing.assert_array_equal(np.array(observations), np.array(direct))
    np.testing.assert_array_equal(np.array(inputs), np.array(direct_inputs))
    np.testing.assert_array_equal(env.simulator.state, sim.state)
    assert env.simulator.time == sim.time and env.simulator.steps == sim.steps == 12 * 5
    if not residual:
        np.testing.assert_array_equal(np.array(inputs), actions * SCALE)


def test_action_scaling_clipping_and_the_reward():
    env = SingleLinkEnv(tau_max=10.0, f_max=4.0, w_e=0.0, w_v=0.0, w_u=1.0, control_period=0.001)
    env.reset(seed=0)
    _, reward, _, _, info = env.step(np.array([2.0, -0.25]))
    np.testing.assert_array_equal(info["action"], [1.0, -0.25])
    np.testing.assert_array_equal(info["inputs"], [10.0, -1.0])
    assert env.simulator.held == ((10.0, -1.0), "replace")
    assert reward == pytest.approx(-(1 + 0.0625) * 0.001, rel=1e-15)
    env = SingleLinkEnv(control_period=0.002, w_e=2.0, w_v=30.0, w_u=0.5)
    env.reset(seed=0)
    obs, reward, _, _, info = env.step(np.array([0.3, -0.4]))
    m = dict(zip(env.observation_names, obs))
    cost = 2.0 * m["e"] ** 2 + 30.0 * m["wL"] ** 2 + 0.5 * 0.25
    assert reward == pytest.approx(-cost * 0.002, rel=1e-14)
    assert info["cost"]["tracking"] == 2.0 * m["e"] ** 2 and info["cost"]["vibration"] == 30.0 * m["wL"] ** 2


def test_flexarmenv_given_a_single_link_config_is_the_single_link_env():
    cfg = single_link()
    actions = np.random.default_rng(5).uniform(-1, 1, (10, 2))
    a = run_episode(FlexArmEnv(cfg, episode_length=0.05), actions, 0)
    b = run_episode(SingleLinkEnv(episode_length=0.05), actions, 0)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    assert repr(FlexArmEnv(cfg)).startswith("FlexArmEnv(single_link, direct, ")
    assert repr(SingleLinkEnv()) == ("SingleLinkEnv(direct, control_period = 0.005 s (10 x dt), "
                                     "episode_length = 5 s, tau_max = 5 N m, f_max = 2 N)")


def test_terminates_on_blow_up():
    cfg = single_link(time={"integrator": "explicit", "dt": 1e-5})
    env = SingleLinkEnv(cfg, tau_max=1e14, f_max=1e14, instability_penalty=500.0, control_period=0.001)
    obs0, _ = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(np.ones(2))
    assert terminated and not truncated and reward == -500.0
    assert "error" in info and np.all(np.isfinite(obs))
    np.testing.assert_array_equal(obs, obs0)
    with pytest.raises(RuntimeError, match="episode has ended.*reset"):
        env.step(np.zeros(2))
    env.reset(seed=0)
    env.step(np.zeros(2))


def test_a_pickled_env_goes_on_where_it_was():
    env = SingleLinkEnv(residual=True, init_angle_noise=0.05, episode_length=0.1)
    env.reset(seed=5)
    actions = np.random.default_rng(1).uniform(-1, 1, (12, 2))
    for a in actions[:7]:
        env.step(a)
    other = pickle.loads(pickle.dumps(env))
    assert isinstance(other, SingleLinkEnv) and repr(other) == repr(env)
    np.testing.assert_array_equal(other.simulator.state, env.simulator.state)
    for a in actions[7:]:
        o1, r1, _, t1, _ = env.step(a)
        o2, r2, _, t2, _ = other.step(a)
        np.testing.assert_array_equal(o2, o1)
        assert (r2, t2) == (r1, t1)


def test_rgb_array_frames_of_the_link():
    env = gymnasium.make(SINGLE_LINK_ENV_ID, render_mode="rgb_array", episode_length=0.5, residual=True)
    env.reset(seed=0)
    first = env.render()
    assert first.ndim == 3 and first.shape[2] == 3 and first.dtype == np.uint8
    for _ in range(40):
        env.step(np.zeros(2))
    moved = env.render()
    assert moved.shape == first.shape and np.any(moved != first)   # one frame size, a new pose
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        check_env(SingleLinkEnv(render_mode="rgb_array", episode_length=0.05), skip_render_check=False)
    assert SingleLinkEnv().render() is None


@pytest.mark.parametrize("kwargs, error, match", [
    ({"control_period": 0.0012}, ValueError, r"control_period = 0.0012 s is not a multiple of time.dt = 0.0005 s"),
    ({"control_period": -0.005}, ValueError, r"control_period = -0.005 is out of range: expected a finite "
                                             r"control_period > 0"),
    ({"control_period": "5ms"}, TypeError, r"control_period must be a real number, got str"),
    ({"episode_length": 0.001}, ValueError, r"episode_length = 0.001 s is out of range: expected "
                                            r"episode_length >= control_period = 0.005 s"),
    ({"tau_max": 0.0}, ValueError, r"tau_max = 0.0 is out of range: expected a finite tau_max > 0 \(N m\)"),
    ({"f_max": float("inf")}, ValueError, r"f_max = inf is out of range: expected a finite f_max > 0 \(N\)"),
    ({"w_e": -1.0}, ValueError, r"w_e = -1.0 is out of range: expected a finite w_e >= 0"),
    ({"w_u": float("nan")}, ValueError, r"w_u = nan is out of range: expected a finite w_u >= 0"),
    ({"init_angle_noise": -0.1}, ValueError, r"init_angle_noise = -0.1 is out of range: expected a finite "
                                             r"init_angle_noise >= 0"),
    ({"instability_penalty": -1}, ValueError, r"instability_penalty = -1 is out of range"),
    ({"residual": "classical"}, TypeError, r"residual must be a bool or a flexarm.controllers.Controller, got str"),
    ({"residual": True, "law": "rbf"}, ValueError, r"law = 'rbf' is not a law of plant 'single_link': expected "
                                                   r"one of 'classical', 'pd', 'adaptive'"),
    ({"law": "pd"}, ValueError, r"law = 'pd' is the base law of residual=True; got residual = False"),
    ({"residual": True, "law": 1}, TypeError, r"law must be None or a str"),
    ({"observe_oracle": "no"}, TypeError, r"observe_oracle must be a bool, got str"),
    ({"render_mode": "human"}, ValueError, r"render_mode = 'human' is not supported: expected None or 'rgb_array'"),
    ({"config": {"plant": {"kind": "single_link"}}}, TypeError, r"config must be a flexarm.Config, got dict"),
    ({"config": paper_config()}, ValueError, r"config.plant.kind = 'two_link' is not a plant SingleLinkEnv serves: "
                                             r"expected one of 'single_link' \(FlexArmEnv\(config\) serves "
                                             r"'two_link'\)"),
])
def test_bad_arguments_give_clear_errors(kwargs, error, match):
    with pytest.raises(error, match=match):
        SingleLinkEnv(**kwargs)
    if not {"config", "render_mode"} & set(kwargs):     # and through gymnasium.make (which wraps "human")
        with pytest.raises(error, match=match):
            gymnasium.make(SINGLE_LINK_ENV_ID, **kwargs)


def test_bad_calls_give_clear_errors():
    env = SingleLinkEnv(episode_length=0.01)
    with pytest.raises(RuntimeError, match=r"call reset\(\) before step\(\)"):
        env.step(np.zeros(2))
    with pytest.raises(ValueError, match=r"SingleLinkEnv.reset takes no options, got \['theta'\]"):
        env.reset(options={"theta": 0.1})
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"expected an action of shape \(2,\) \(tau, f in \[-1, 1\]\), got shape \(4,\)"):
        env.step(np.zeros(4))
    with pytest.raises(ValueError, match=r"action = \['1', '0'\] is not valid: expected 2 real numbers \(tau, f"):
        env.step(["1", "0"])
    with pytest.raises(ValueError, match="must be finite"):
        env.step(np.array([np.inf, 0.0]))
    env.step(np.zeros(2))
    assert env.step(np.zeros(2))[3]                            # 2 periods: truncated
    with pytest.raises(RuntimeError, match="episode has ended \\(truncated"):
        env.step(np.zeros(2))
    env.close()
    with pytest.raises(RuntimeError, match=r"step\(\) on a closed environment: SingleLinkEnv\(direct, .*\) was "
                                           r"closed by close\(\); make a new one \(SingleLinkEnv\(...\)"):
        env.step(np.zeros(2))
    explicit = single_link(time={"integrator": "explicit", "dt": 5e-4})      # above the stability limit
    with pytest.raises(ValueError, match="stability limit"):
        SingleLinkEnv(explicit)
