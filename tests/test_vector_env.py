"""The native vector environments (flexarm.envs.FlexArmVectorEnv, SingleLinkVectorEnv): every member's
episode is the single environment's, bit for bit, whatever the batch size and the thread count; the
autoreset modes, seeds, failures, wrappers and bad input."""
import os

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

from gymnasium.vector import AutoresetMode  # noqa: E402

import flexarm  # noqa: E402
from flexarm.config import paper_config  # noqa: E402
from flexarm.controllers import Controller  # noqa: E402
from flexarm.envs import (ENV_ID, SINGLE_LINK_ENV_ID, FlexArmEnv, FlexArmVectorEnv, SingleLinkEnv,  # noqa: E402
                          SingleLinkVectorEnv)

SHORT = dict(episode_length=0.02, init_angle_noise=0.01)  # 4 periods: episodes end inside the runs below


def single_runs(env_factory, n, seed, actions):
    """Each member's course as the single environment runs it, with next-step autoreset: per step
    (obs, reward, terminated, truncated)."""
    runs = []
    for i in range(n):
        env = env_factory()
        first, _ = env.reset(seed=seed + i)
        course, pending = [first], False
        for a in actions[:, i]:
            if pending:
                o, _ = env.reset()
                step = (o, 0.0, False, False)
            else:
                o, r, te, tr, _ = env.step(a)
                step = (o, r, te, tr)
            pending = step[2] or step[3]
            course.append(step)
        runs.append(course)
    return runs


def vector_run(envs, seed, actions):
    first, _ = envs.reset(seed=seed)
    course = [first]
    for a in actions:
        o, r, te, tr, _ = envs.step(a)
        course.append((o, r, te, tr))
    return course


def assert_members_equal(runs, course):
    for i, run in enumerate(runs):
        np.testing.assert_array_equal(course[0][i], run[0])
        for k, (o, r, te, tr) in enumerate(run[1:], 1):
            vo, vr, vte, vtr = course[k]
            assert np.array_equal(vo[i], o), (i, k)
            assert vr[i] == r and vte[i] == te and vtr[i] == tr, (i, k, vr[i], r)


@pytest.mark.parametrize("n, threads", [(1, 1), (3, 1), (3, 2), (5, 2)])
def test_every_member_is_the_single_environment_bit_for_bit(n, threads):
    actions = np.random.default_rng(n + 10 * threads).uniform(-1.2, 1.2, (11, n, 4))  # some clipped
    runs = single_runs(lambda: FlexArmEnv(**SHORT), n, 7, actions)
    envs = FlexArmVectorEnv(n, num_threads=threads, **SHORT)
    assert envs.num_threads == threads
    assert_members_equal(runs, vector_run(envs, 7, actions))
    # the truncations fell at the episode's end, then next-step autoreset started a new one
    truncs = [k for k, step in enumerate(vector_run(envs, 7, actions)[1:], 1) if step[3].any()]
    assert truncs == [4, 9]


def test_residual_members_and_the_single_link_bit_for_bit():
    actions = np.random.default_rng(3).uniform(-1, 1, (6, 2, 4))
    kw = dict(residual=True, **SHORT)
    assert_members_equal(single_runs(lambda: FlexArmEnv(**kw), 2, 0, actions),
                         vector_run(FlexArmVectorEnv(2, num_threads=2, **kw), 0, actions))
    actions = np.random.default_rng(4).uniform(-1, 1, (6, 3, 2))
    assert_members_equal(single_runs(lambda: SingleLinkEnv(**SHORT), 3, 11, actions),
                         vector_run(SingleLinkVectorEnv(3, num_threads=2, **SHORT), 11, actions))


def test_members_with_their_own_configuration_and_a_python_base_law():
    masses = [0.1, 0.5, 2.0]
    configs = [paper_config().replace(**{"plant.mt": m}) for m in masses]
    actions = np.random.default_rng(5).uniform(-1, 1, (5, 3, 4))
    envs = FlexArmVectorEnv(3, configs=configs, num_threads=2, **SHORT)
    course = vector_run(envs, 2, actions)
    for i, cfg in enumerate(configs):
        run = single_runs(lambda: FlexArmEnv(cfg, **SHORT), 1, 2 + i, actions[:, i:i + 1])
        member = [course[0][i:i + 1]] + [tuple(x[i:i + 1] for x in step) for step in course[1:]]
        assert_members_equal(run, member)
    # the payload acts: the members differ
    assert not np.array_equal(course[3][0][0], course[3][0][2])

    class Zero(Controller):  # a Python base law: the members step on the calling thread, one by one
        def compute(self, m, x):
            return (0.0, 0.0, 0.0, 0.0), 0.0, None

    law = Zero()
    assert_members_equal(single_runs(lambda: FlexArmEnv(residual=law, **SHORT), 2, 0, actions[:, :2]),
                         vector_run(FlexArmVectorEnv(2, residual=law, num_threads=2, **SHORT), 0, actions[:, :2]))


def test_a_failing_member_is_terminated_alone():
    cfg = paper_config()
    kw = dict(tau_max=1e12, f_max=1e12, instability_penalty=500.0, episode_length=0.02)
    envs = FlexArmVectorEnv(3, cfg, num_threads=2, **kw)
    obs0, _ = envs.reset(seed=0)
    actions = np.zeros((3, 4))
    actions[1] = 1.0                                      # 1e12 N m on member 1: the Newton step fails
    obs, rewards, terminated, truncated, info = envs.step(actions)
    assert terminated.tolist() == [False, True, False] and not truncated.any()
    assert rewards[1] == -500.0 and np.all(rewards[[0, 2]] < 0) and np.all(rewards[[0, 2]] > -1)
    np.testing.assert_array_equal(obs[1], obs0[1])        # the last completed step's observation
    assert info["_error"].tolist() == [False, True, False] and "did not converge" in info["error"][1]
    assert info["_cost"].tolist() == [True, False, True]
    single = FlexArmEnv(cfg, **kw)
    single.reset(seed=0)
    o, r, *_ = single.step(actions[0])
    assert np.array_equal(obs[0], o) and rewards[0] == r
    # next step: member 1 is reset (reward 0, flags down), the others step on
    obs, rewards, terminated, truncated, info = envs.step(np.zeros((3, 4)))
    assert rewards[1] == 0.0 and not terminated.any() and info["steps"][1] == 0
    assert info["steps"][0] == info["steps"][2] == 20


def test_same_step_autoreset_gives_the_final_observation():
    actions = np.random.default_rng(8).uniform(-1, 1, (5, 2, 4))
    nxt = FlexArmVectorEnv(2, num_threads=1, **SHORT)
    same = FlexArmVectorEnv(2, num_threads=2, autoreset_mode="SameStep", **SHORT)
    assert same.metadata["autoreset_mode"] is AutoresetMode.SAME_STEP
    nxt.reset(seed=1)
    same.reset(seed=1)
    for k in range(4):
        o_n, r_n, te_n, tr_n, _ = nxt.step(actions[k])
        o_s, r_s, te_s, tr_s, info = same.step(actions[k])
        np.testing.assert_array_equal(r_n, r_s)
        np.testing.assert_array_equal(tr_n, tr_s)
    assert tr_s.all()                                      # the 4th period ends both episodes
    assert info["_final_obs"].all()
    for i in range(2):
        np.testing.assert_array_equal(info["final_obs"][i], o_n[i])
    assert info["final_info"]["steps"].tolist() == [40, 40] and info["steps"].tolist() == [0, 0]
    reset_obs, _ = nxt.step(actions[4])[0], None           # next-step mode resets now
    np.testing.assert_array_equal(o_s, reset_obs)


def test_disabled_autoreset_and_the_reset_mask():
    envs = FlexArmVectorEnv(2, autoreset_mode=AutoresetMode.DISABLED, num_threads=1, **SHORT)
    obs0, _ = envs.reset(seed=3)
    for _ in range(4):
        obs, _, _, truncated, _ = envs.step(np.zeros((2, 4)))
    assert truncated.all()
    with pytest.raises(RuntimeError, match=r"members \[0, 1\] have ended.*reset_mask"):
        envs.step(np.zeros((2, 4)))
    obs, info = envs.reset(seed=3, options={"reset_mask": np.array([False, True])})
    np.testing.assert_array_equal(obs[1], obs0[1])         # seed 3 + 1 again
    assert info["_steps"].tolist() == [False, True]
    with pytest.raises(RuntimeError, match=r"members \[0\] have ended"):
        envs.step(np.zeros((2, 4)))
    with pytest.raises(ValueError, match="resets no member"):
        envs.reset(options={"reset_mask": np.array([False, False])})


def test_make_vec_and_the_vector_wrappers():
    envs = gymnasium.make_vec(ENV_ID, num_envs=3, vectorization_mode="vector_entry_point", num_threads=2,
                              episode_length=0.02)
    assert isinstance(envs.unwrapped, FlexArmVectorEnv) and envs.num_threads == 2
    assert envs.single_action_space.shape == (4,) and envs.action_space.shape == (3, 4)
    assert envs.observation_space.shape == (3, 23)
    wrapped = gymnasium.wrappers.vector.RecordEpisodeStatistics(envs)
    wrapped = gymnasium.wrappers.vector.NormalizeObservation(wrapped)
    wrapped = gymnasium.wrappers.vector.NormalizeReward(wrapped)
    wrapped.reset(seed=0)
    envs.action_space.seed(0)
    for k in range(4):
        obs, rewards, terminated, truncated, info = wrapped.step(envs.action_space.sample())
        assert obs.shape == (3, 23) and np.all(np.isfinite(obs)) and np.all(np.isfinite(rewards))
    assert truncated.all() and info["_episode"].all() and info["episode"]["l"].tolist() == [4, 4, 4]
    single = gymnasium.make_vec(SINGLE_LINK_ENV_ID, num_envs=2, vectorization_mode="vector_entry_point")
    assert isinstance(single.unwrapped, SingleLinkVectorEnv) and single.action_space.shape == (2, 2)
    wrapped.close()
    single.close()


def test_render_of_the_chosen_members():
    envs = FlexArmVectorEnv(3, render_mode="rgb_array", render_members=(2,), num_threads=1, **SHORT)
    envs.reset(seed=0)
    envs.step(np.zeros((3, 4)))
    frames = envs.render()
    single = FlexArmEnv(render_mode="rgb_array", **SHORT)
    single.reset(seed=2)
    single.step(np.zeros(4))
    assert len(frames) == 1 and np.array_equal(frames[0], single.render())
    assert FlexArmVectorEnv(2, num_threads=1).render() is None


def test_bad_input_is_refused_with_the_parameter_named():
    with pytest.raises(ValueError, match="num_envs = 0 is out of range: expected 1 <= num_envs <= 65536"):
        FlexArmVectorEnv(0)
    with pytest.raises(TypeError, match="num_envs must be an integer, got float"):
        FlexArmVectorEnv(2.0)
    with pytest.raises(ValueError, match="num_threads = 0 is out of range"):
        FlexArmVectorEnv(2, num_threads=0)
    with pytest.raises(ValueError, match="autoreset_mode = 'later' is not valid: expected one of 'NextStep'"):
        FlexArmVectorEnv(2, autoreset_mode="later")
    with pytest.raises(ValueError, match="configs has 1 entries: expected one per member, num_envs = 2"):
        FlexArmVectorEnv(2, configs=[paper_config()])
    with pytest.raises(ValueError, match="config .* or configs .*, not both"):
        FlexArmVectorEnv(1, paper_config(), configs=[paper_config()])
    fine = paper_config().replace(**{"time.dt": 2.5e-4})
    with pytest.raises(ValueError, match="member 1's configuration gives another environment step"):
        FlexArmVectorEnv(2, configs=[paper_config(), fine])
    with pytest.raises(ValueError, match="control_period = 0.0 is out of range"):  # the single env's own check
        FlexArmVectorEnv(2, control_period=0.0)
    envs = FlexArmVectorEnv(2, num_threads=2, **SHORT)
    with pytest.raises(RuntimeError, match=r"call reset\(\) before step\(\)"):
        envs.step(np.zeros((2, 4)))
    obs0, _ = envs.reset(seed=0)
    with pytest.raises(ValueError, match=r"expected actions of shape \(2, 4\).*got shape \(4,\)"):
        envs.step(np.zeros(4))
    with pytest.raises(ValueError, match="actions of dtype <U1 are not valid"):
        envs.step(np.full((2, 4), "a"))
    bad = np.zeros((2, 4))
    bad[1, 2] = np.nan
    with pytest.raises(ValueError, match=r"the action of member 1 must be finite, got \[0.0, 0.0, nan, 0.0\]"):
        envs.step(bad)
    obs, *_ = envs.step(np.zeros((2, 4)))                # nothing was stepped by the refused calls
    assert envs.get_attr("max_steps") == (4, 4)
    with pytest.raises(ValueError, match="seed is a list of 1 seeds: expected one per member"):
        envs.reset(seed=[1])
    with pytest.raises(ValueError, match=r"takes no options but reset_mask, got \['theta'\]"):
        envs.reset(options={"theta": 1})
    with pytest.raises(TypeError, match="does not pickle"):
        import pickle
        pickle.dumps(envs)
    envs.close()
    with pytest.raises(RuntimeError, match=r"step\(\) on a closed environment"):
        envs.step(np.zeros((2, 4)))
    envs.close()                                           # closing again does nothing


def test_the_core_batch_refuses_what_would_corrupt_it():
    env = FlexArmEnv(episode_length=0.01)
    batch = flexarm._core.EnvBatch(env._batch_spec(), 2, 2)
    with pytest.raises(ValueError, match="set_outputs"):
        batch.step(np.zeros((2, 4)))
    with pytest.raises(ValueError, match="n = 0 is out of range"):
        flexarm._core.EnvBatch(env._batch_spec(), 0, 1)
    with pytest.raises(ValueError, match="threads = 0 is out of range"):
        flexarm._core.EnvBatch(env._batch_spec(), 1, 0)
    from flexarm.control.gym_env import _Outputs
    out = _Outputs(2, 23, 4)
    with pytest.raises(TypeError, match="output obs has dtype float32"):
        batch.set_outputs(out.obs.astype(np.float32), out.reward, out.terminated, out.truncated, out.inputs,
                          out.action, out.cost, out.time, out.steps)
    out.bind(batch)
    with pytest.raises(RuntimeError, match="member 0 has no episode"):
        batch.step(np.zeros((2, 4)))
    sim = flexarm.Simulator(flexarm.Config(plant={"kind": "single_link"}))
    with pytest.raises(ValueError, match="its plant has 2 inputs, the batch's action 4"):
        batch.reset_member(0, sim._core)
    with pytest.raises(IndexError, match="member 5 is out of range"):
        batch.reset_member(5, env.simulator._core)


def test_the_guide_snippets_run(capsys, doc_snippets):
    snippets = doc_snippets("envs.md")
    assert len(snippets) == 3
    exec(compile(snippets[0], "envs.md[make_vec]", "exec"), {})
    assert capsys.readouterr().out.strip() == "(64, 23) True (64,)"
    scope = {}
    exec(compile(snippets[1], "envs.md[variants]", "exec"), scope)
    assert capsys.readouterr().out.strip() == "(8, 23) 1000"
    tip = scope["final"][:, scope["envs"].observation_names.index("u2E")]
    assert np.all(np.diff(np.abs(tip)) > 0)                 # the heavier the payload, the larger the deflection


class _StandInVecEnv:
    """What the adapter of docs/envs.md uses of Stable-Baselines3's VecEnv (2.x): the constructor's
    attributes, seed(), _reset_seeds(), _get_indices() and step()."""

    def __init__(self, num_envs, observation_space, action_space):
        self.num_envs, self.observation_space, self.action_space = num_envs, observation_space, action_space
        self.reset_infos = [{} for _ in range(num_envs)]
        self._seeds = [None] * num_envs
        self._options = [{} for _ in range(num_envs)]
        self.render_mode = self.get_attr("render_mode")[0]

    def _reset_seeds(self):
        self._seeds = [None] * self.num_envs

    def seed(self, seed=None):
        self._seeds = [seed + i for i in range(self.num_envs)]
        return self._seeds

    def _get_indices(self, indices):
        return range(self.num_envs) if indices is None else [indices] if isinstance(indices, int) else indices

    def step(self, actions):
        self.step_async(actions)
        return self.step_wait()


def test_the_stable_baselines3_adapter(monkeypatch, doc_snippets):
    import importlib.util
    import sys
    import types

    if importlib.util.find_spec("stable_baselines3") is None:  # a stand-in of its VecEnv base class
        vec_env = types.ModuleType("stable_baselines3.common.vec_env")
        vec_env.VecEnv = _StandInVecEnv
        for name, module in (("stable_baselines3", types.ModuleType("stable_baselines3")),
                             ("stable_baselines3.common", types.ModuleType("stable_baselines3.common")),
                             ("stable_baselines3.common.vec_env", vec_env)):
            monkeypatch.setitem(sys.modules, name, module)
    scope = {}
    exec(compile(doc_snippets("envs.md")[2], "envs.md[sb3]", "exec"), scope)
    kw = dict(residual=True, episode_length=0.01)
    sb3 = scope["FlexArmSB3"](FlexArmVectorEnv(2, autoreset_mode="SameStep", **kw))
    reference = FlexArmVectorEnv(2, **kw)                    # next-step autoreset: the final step, then the reset
    sb3.seed(4)
    obs = sb3.reset()
    np.testing.assert_array_equal(obs, reference.reset(seed=4)[0])
    actions = np.array([[0.1, 0.0, 0.0, 0.0], [0.0, -0.1, 0.0, 0.0]])
    obs, rewards, dones, infos = sb3.step(actions)
    ref_obs, ref_rewards, *_ = reference.step(actions)
    assert not dones.any() and rewards.dtype == np.float32 and np.allclose(rewards, ref_rewards, rtol=1e-6)
    obs, rewards, dones, infos = sb3.step(actions)           # 0.01 s: the episode's second and last period
    ref_obs, *_ = reference.step(actions)
    assert dones.all() and all(info["TimeLimit.truncated"] for info in infos)
    for i in range(2):
        np.testing.assert_array_equal(infos[i]["terminal_observation"], ref_obs[i])
    np.testing.assert_array_equal(obs, reference.step(actions)[0])   # the next episode's first observation
    assert sb3.get_attr("max_steps") == [2, 2] and sb3.env_is_wrapped(object) == [False, False]
    sb3.close()


# ------------------------------------------------------------------ robustness (a hostile user's battery)
def test_a_law_calling_back_into_its_environment_is_refused_not_a_crash():
    holder = {}

    class Reenters(Controller):
        def compute(self, m, x):
            env = holder.pop("env", None)                 # once, inside the next step
            if env is not None:
                try:
                    env.reset()
                except RuntimeError as err:
                    holder["error"] = str(err)
            return (0.0, 0.0, 0.0, 0.0), 0.0, None

    law = Reenters()
    envs = FlexArmVectorEnv(1, residual=law, episode_length=0.01)
    envs.reset(seed=0)
    holder["env"] = envs                                  # the members' copies see the same dict
    envs.step(np.zeros((1, 4)))
    assert "while this environment is busy" in holder.pop("error")
    single = FlexArmEnv(residual=law, episode_length=0.01)
    single.reset(seed=0)
    holder["env"] = single
    single.step(np.zeros(4))
    assert "while this environment is busy" in holder.pop("error")
    single.step(np.zeros(4))                              # the episode went on


def test_an_environment_in_a_cycle_with_its_law_is_collected_with_its_threads():
    """The collector sees through the core's batch (its members' simulators and their laws): the batch is
    collected, and its destructor joins its worker threads."""
    import gc
    import weakref

    class Holds(Controller):
        def compute(self, m, x):
            return (0.0, 0.0, 0.0, 0.0), 0.0, None

    batches = []
    for _ in range(5):
        envs = FlexArmVectorEnv(3, num_threads=3, residual=Holds(), episode_length=0.01)
        for member in envs._members:
            member.controller.env = envs                  # each member's law refers back to the environment
        envs.reset(seed=0)
        envs.step(np.zeros((3, 4)))
        batches.append(weakref.ref(envs._batch))
        del envs, member
    gc.collect()
    assert all(ref() is None for ref in batches)


def test_seeds_are_checked_before_any_member_is_reset():
    envs = FlexArmVectorEnv(3, num_threads=1, **SHORT)
    envs.reset(seed=np.array([1, 2, 3]))                   # an array of seeds, numpy integers
    envs.step(np.zeros((3, 4)))
    for bad, error, match in (([10, -1, 12], ValueError, r"seed\[1\] = -1 is out of range: expected None or an integer >= 0"),
                              ([1, True, 2], TypeError, r"seed\[1\] = True has the wrong type"),
                              (-3, ValueError, "seed = -3 is out of range")):
        with pytest.raises(error, match=match):
            envs.reset(seed=bad)
        assert envs.get_attr("simulator")[0].time == pytest.approx(0.005)   # nobody was reset


def test_a_law_that_raised_ends_its_member_and_every_autoreset_mode_recovers():
    class Flaky(Controller):
        raise_now = False

        def compute(self, m, x):
            if Flaky.raise_now:
                raise ValueError("transient")
            return (0.0, 0.0, 0.0, 0.0), 0.0, None

    for mode in ("NextStep", "SameStep"):
        envs = FlexArmVectorEnv(2, residual=Flaky(), autoreset_mode=mode, num_threads=1, episode_length=1.0)
        envs.reset(seed=0)
        Flaky.raise_now = True
        with pytest.raises(ValueError, match="transient"):
            envs.step(np.zeros((2, 4)))
        Flaky.raise_now = False
        _, rewards, terminated, truncated, info = envs.step(np.zeros((2, 4)))
        assert not terminated.any() and not truncated.any(), mode


def test_same_step_final_info_is_masked_to_the_members_that_ended():
    envs = FlexArmVectorEnv(3, tau_max=1e12, episode_length=1.0, autoreset_mode="SameStep", num_threads=1)
    envs.reset(seed=0)
    actions = np.zeros((3, 4))
    actions[1] = 1.0                                      # member 1 blows up
    _, _, terminated, _, info = envs.step(actions)
    assert terminated.tolist() == [False, True, False]
    final = info["final_info"]
    assert info["_final_info"].tolist() == final["_time"].tolist() == [False, True, False]
    assert final["_cost"].tolist() == [False, False, False]    # the failed member has no cost
    assert final["_error"].tolist() == [False, True, False] and "did not converge" in final["error"][1]


def test_the_action_of_a_member_being_reset_is_ignored_even_if_not_finite():
    envs = FlexArmVectorEnv(2, num_threads=1, episode_length=0.005)
    envs.reset(seed=0)
    _, _, _, truncated, _ = envs.step(np.zeros((2, 4)))
    assert truncated.all()
    obs, rewards, *_ = envs.step(np.full((2, 4), np.nan))     # both are reset: their actions are ignored
    assert np.all(rewards == 0.0) and np.all(np.isfinite(obs))
    with pytest.raises(ValueError, match="the action of member 0 must be finite"):
        envs.step(np.full((2, 4), np.nan))


def test_members_get_their_own_copy_of_a_python_law_with_state():
    class Counts(Controller):
        def __init__(self):
            self.calls = 0

        def compute(self, m, x):
            self.calls += 1                                # state outside the state vector
            return (1e-6 * self.calls, 0.0, 0.0, 0.0), 0.0, None

    actions = np.zeros((4, 3, 4))
    course = vector_run(FlexArmVectorEnv(3, residual=Counts(), num_threads=1, episode_length=0.02), 0, actions)
    run = single_runs(lambda: FlexArmEnv(residual=Counts(), episode_length=0.02), 1, 0, actions[:, :1])
    assert_members_equal(run, [course[0][:1]] + [tuple(x[:1] for x in step) for step in course[1:]])


def test_absurd_episode_and_period_lengths_are_refused_by_name():
    with pytest.raises(ValueError, match="episode_length = 1e\\+17 s is out of range: expected at most 1e\\+12"):
        FlexArmVectorEnv(2, episode_length=1e17)
    with pytest.raises(ValueError, match="control_period = 1e\\+16 s is out of range: expected at most 1e\\+09"):
        FlexArmEnv(control_period=1e16, episode_length=1e16)


def test_ctrl_c_stops_a_long_step_and_ends_the_members_it_cut_short(sigint_handled):
    import signal
    import threading

    envs = FlexArmVectorEnv(64, num_threads=2, control_period=20.0, episode_length=40.0, residual=True)
    envs.reset(seed=0)
    timer = threading.Timer(0.2, lambda: os.kill(os.getpid(), signal.SIGINT))
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            envs.step(np.zeros((64, 4)))
    finally:
        timer.cancel()
    errors = [envs._batch.error(i) for i in range(64)]
    assert "interrupted" in errors                         # a batch of 64 x 20 s stopped early
    ended = envs._ended.copy()
    assert ended.any()
    _, rewards, terminated, truncated, info = envs.step(np.zeros((64, 4)))  # next step: they start anew
    assert np.all(info["steps"][ended] == 0) and np.all(rewards[ended] == 0.0)


def test_close_while_another_thread_steps_is_refused():
    import threading

    envs = FlexArmVectorEnv(32, num_threads=1, control_period=0.5, episode_length=10.0, residual=True)
    envs.reset(seed=0)
    worker = threading.Thread(target=lambda: envs.step(np.zeros((32, 4))))
    worker.start()
    while not envs._batch.busy and worker.is_alive():
        pass
    if worker.is_alive():
        with pytest.raises(RuntimeError, match="close\\(\\) while this environment is busy"):
            envs.close()
    worker.join()
    envs.close()
    assert envs.closed


def test_copy_false_returns_the_cores_own_arrays():
    actions = np.random.default_rng(9).uniform(-1, 1, (6, 2, 4))
    views = FlexArmVectorEnv(2, copy=False, num_threads=1, **SHORT)
    first, _ = views.reset(seed=3)
    course = [first.copy()]
    for a in actions:
        o, r, te, tr, _ = views.step(a)
        assert o is views._out.obs and r is views._out.reward          # no copies
        course.append((o.copy(), r.copy(), te.copy(), tr.copy()))
    assert_members_equal(single_runs(lambda: FlexArmEnv(**SHORT), 2, 3, actions), course)
    with pytest.raises(TypeError, match="copy must be a bool"):
        FlexArmVectorEnv(1, copy="no")
    same = FlexArmVectorEnv(2, copy=False, autoreset_mode="SameStep", num_threads=1, **SHORT)
    same.reset(seed=3)
    for a in actions[:4]:
        o, r, te, tr, info = same.step(a)
    assert tr.all() and np.all(r < 0) and info["_final_obs"].all()   # the resets did not overwrite them
    assert o is same._out.obs and np.array_equal(o, same._out.obs)


def test_the_batch_call_names_a_bad_skip_mask():
    """EnvBatch.step's skip mask: bools of one per member; another dtype or shape is refused naming it, and
    a mask of bools in any layout (a list, strided) is read as given."""
    env = FlexArmVectorEnv(4, num_threads=1)
    env.reset(seed=0)
    batch, actions = env._batch, np.zeros((4, 4))
    for bad in (np.zeros(4, np.uint8), np.zeros(4), np.array(["a"] * 4), np.zeros(3, bool)):
        with pytest.raises(ValueError, match=r"skip must be an array of bools of shape \(4,\)"):
            batch.step(actions, bad)
    steps = env._out.steps.copy()
    assert batch.step(actions, [False, True, False, True]) == -1
    assert batch.step(actions, np.array([True, True, False, False, True, True, False, False])[::2]) == -1
    # the list skips members 1 and 3, the strided view [T, F, T, F] members 0 and 2: one period each
    np.testing.assert_array_equal(env._out.steps - steps, [10, 10, 10, 10])
    np.testing.assert_allclose(env._out.time, 0.005)
    env.close()
