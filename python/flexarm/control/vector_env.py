"""The native vector environments: N flexible manipulators stepped by one call into the core.

:class:`FlexArmVectorEnv` is a ``gymnasium.vector.VectorEnv`` of N members, each the episode a
:class:`flexarm.envs.FlexArmEnv` with the same keywords would run (any plant;
:class:`flexarm.envs.SingleLinkVectorEnv`, in the plant's own module, is the single flexible link's).  One :meth:`~FlexArmVectorEnv.step` holds every member's action for a
control period and advances all members in the compiled core (:class:`flexarm._core.EnvBatch`) with
the GIL released, over a pool of ``num_threads`` threads, writing the observations, rewards, flags and
info entries into arrays allocated once::

    import gymnasium
    import flexarm.envs          # registers the environments and their vector entry points

    envs = gymnasium.make_vec("flexarm/TwoLinkFlexible-v0", num_envs=64,
                              vectorization_mode="vector_entry_point", num_threads=2)
    obs, info = envs.reset(seed=0)                    # member i is seeded 0 + i
    obs, rewards, terminated, truncated, info = envs.step(envs.action_space.sample())

Bit for bit
    Member i's episode is the single environment's with the same seed and actions, whatever the batch
    size and the thread count: both run the same core step (a single environment is a batch of one),
    and the members are independent (each its own simulator, law, state, held inputs and generator; a
    Python base law is copied for each member with ``copy.deepcopy``).
One caller at a time
    A second call while one is under way (another thread, a law calling back) is refused with a
    RuntimeError; Ctrl-C stops a step, ending the members whose control period it cut short.
Seeds
    ``reset(seed=s)`` seeds member i with s + i, as Gymnasium's own vector environments do; a list
    gives each member its seed; None leaves the generators as they are (fresh ones at the first reset).
Autoreset
    ``autoreset_mode`` (default ``AutoresetMode.NEXT_STEP``, Gymnasium 1.x's default): the step after a
    member's episode ended resets that member (its action is ignored, its reward is 0 and its flags are
    False).  ``SAME_STEP``: the ended member is reset in the same step; ``info["final_obs"]`` and
    ``info["final_info"]`` hold its last observation and info.  ``DISABLED``: stepping an ended
    member is an error; reset it with ``reset(options={"reset_mask": mask})``.
Failures
    A member whose simulation fails (a blow-up, a Newton step that does not converge) is terminated with
    reward ``-instability_penalty`` and ``info["error"]`` (masked by ``info["_error"]``) says why; the
    other members step on.  A Python base law that raises ends its member's episode and the exception
    is raised after every member has stepped.
Info
    The single environment's entries, batched: ``time``, ``steps``, ``inputs``, ``action``, ``cost``
    (``tracking``, ``vibration``, ``effort``; masked off for a failed member), each with its ``_key``
    mask, as ``gymnasium.vector`` defines it.
Threads
    ``num_threads`` (default: the cores this process may use, at most ``num_envs``) threads step the
    members, the calling thread one of them.  Members whose law is a Python one (a ``Controller`` base
    law) step on the calling thread alone, one after another (their law needs the GIL).
Variants
    ``configs=[...]`` gives each member its own configuration (a payload, a gain, a damping per member:
    domain randomisation); every member must have the same spaces and control period.
Rendering
    ``render()`` returns a tuple of the frames of the members in ``render_members`` (default ``(0,)``),
    drawn as the single environment draws them.
"""
from __future__ import annotations

from copy import deepcopy
import os
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Type, Union

import numpy as np

import gymnasium
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from .. import _core
from ..config import Config
from .controllers import Controller
from .gym_env import FlexArmEnv, _Outputs

__all__ = ["FlexArmVectorEnv", "default_threads"]

#: The most members one vector environment holds.
MAX_ENVS = 1 << 16


def default_threads() -> int:
    """The cores this process may run on (``os.sched_getaffinity`` where the system has it)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def _is_int(value: Any) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def _seed(name: str, value: Any) -> int:
    """A seed: an integer >= 0 (numpy integers too), else an error naming it."""
    if not _is_int(value):
        raise TypeError(f"{name} = {value!r} has the wrong type ({type(value).__name__}): expected None or an integer >= 0")
    if int(value) < 0:
        raise ValueError(f"{name} = {value!r} is out of range: expected None or an integer >= 0")
    return int(value)


def _count(name: str, value: Any, low: int, high: int) -> int:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{name} must be an integer, got {type(value).__name__}")
    if not low <= int(value) <= high:
        raise ValueError(f"{name} = {value!r} is out of range: expected {low} <= {name} <= {high}")
    return int(value)


class FlexArmVectorEnv(gymnasium.vector.VectorEnv):
    """N flexible manipulators as one Gymnasium vector environment, stepped in the core (see the
    module docstring).

    Parameters
    ----------
    num_envs : int
        Members (1 to 65536; default 1).
    config : flexarm.Config, optional
        Every member's configuration (the single environment's default if None).
    configs : sequence of flexarm.Config, optional
        One configuration per member instead (``config`` must then be None).
    num_threads : int, optional
        Threads that step the members (default :func:`default_threads`, at most ``num_envs``).
    autoreset_mode : gymnasium.vector.AutoresetMode or str
        ``NEXT_STEP`` (default), ``SAME_STEP`` or ``DISABLED``.
    render_members : sequence of int
        The members whose frames :meth:`render` returns (default ``(0,)``).
    copy : bool
        Return copies of the observations, rewards and flags (default True); False returns the arrays
        the core writes into, which the next ``step`` or ``reset`` overwrites (with same-step
        autoreset, a step in which members end returns its rewards and flags as copies: the resets
        write those rows).
    **kwargs
        The single environment's keywords (``residual``, ``control_period``, ``episode_length``,
        ``tau_max``, ``f_max``, ``w_e``, ``w_v``, ``w_u``, ``observe_oracle``, ``init_angle_noise``,
        ``instability_penalty``, ``render_mode``, ``law``), the same for every member.
    """

    #: The single environment of each member.
    env_class: Type[FlexArmEnv] = FlexArmEnv

    def __init__(self, num_envs: int = 1, config: Optional[Config] = None, *,
                 configs: Optional[Sequence[Config]] = None, num_threads: Optional[int] = None,
                 autoreset_mode: Union[AutoresetMode, str] = AutoresetMode.NEXT_STEP,
                 render_members: Sequence[int] = (0,), copy: bool = True, **kwargs: Any) -> None:
        self.num_envs = _count("num_envs", num_envs, 1, MAX_ENVS)
        n = self.num_envs
        members: List[Optional[Config]]
        if configs is not None:
            if config is not None:
                raise ValueError("give config (one for every member) or configs (one per member), not both")
            members = list(configs)
            if len(members) != n:
                raise ValueError(f"configs has {len(members)} entries: expected one per member, num_envs = {n}")
        else:
            members = [config] * n
        threads = default_threads() if num_threads is None else _count("num_threads", num_threads, 1, 1024)
        self.num_threads = min(threads, n)
        try:
            mode = AutoresetMode(autoreset_mode) if not isinstance(autoreset_mode, AutoresetMode) else autoreset_mode
        except ValueError:
            raise ValueError(f"autoreset_mode = {autoreset_mode!r} is not valid: expected one of "
                             f"{', '.join(repr(m.value) for m in AutoresetMode)} (gymnasium.vector.AutoresetMode)"
                             ) from None
        self.autoreset_mode = mode
        # the members are single environments: each checks its own arguments; a base law of your own is
        # copied for each, so that the members share nothing (each as a single environment would run it)
        law = kwargs.get("residual")
        if isinstance(law, Controller) and n > 1:
            try:
                laws = [deepcopy(law) for _ in range(n)]
            except Exception as err:
                raise TypeError(f"residual = {law!r}: the base law must copy (copy.deepcopy), one per member "
                                f"({type(err).__name__}: {err})") from err
            own: List[Dict[str, Any]] = [{**kwargs, "residual": laws[i]} for i in range(n)]
            self._members = [self.env_class(c, **own[i]) for i, c in enumerate(members)]
        else:
            self._members = [self.env_class(c, **kwargs) for c in members]
        first = self._members[0]
        spec = first._batch_spec()
        for i, env in enumerate(self._members[1:], 1):
            if env._batch_spec() != spec or env.observation_names != first.observation_names:
                raise ValueError(f"member {i}'s configuration gives another environment step than member 0's "
                                 f"({env!r} against {first!r}): every member needs the same spaces, control "
                                 "period and input scales")
        self.render_members = tuple(_count("render_members entry", i, 0, n - 1) for i in render_members)
        if not isinstance(copy, (bool, np.bool_)):
            raise TypeError(f"copy must be a bool, got {type(copy).__name__}")
        #: Whether step() and reset() return copies of the observations, rewards and flags (True, as
        #: Gymnasium's vector envs by default), or the arrays the core writes (overwritten by the next call).
        self.copy = bool(copy)

        self.metadata = {**first.metadata, "autoreset_mode": mode}
        self.render_mode = first.render_mode
        self.single_observation_space = first.observation_space
        self.single_action_space = first.action_space
        self.observation_space = batch_space(self.single_observation_space, n)
        self.action_space = batch_space(self.single_action_space, n)
        #: Names of the observation entries and of the action's inputs, in order.
        self.observation_names: Tuple[str, ...] = first.observation_names
        self.input_names: Tuple[str, ...] = first.input_names
        self.max_steps = first.max_steps
        self.control_period = first.control_period

        self._batch: Any = _core.EnvBatch(spec, n, self.num_threads)  # None once closed
        self._out = _Outputs(n, len(self.observation_names), len(self.input_names))
        self._out.bind(self._batch)
        self._actions = np.zeros((n, len(self.input_names)))
        self._ended = np.zeros(n, dtype=bool)    # the members whose episode has ended
        self._started = False
        self._all = np.ones(n, dtype=bool)

    # ------------------------------------------------------------------ helpers
    def _check_open(self, call: str) -> None:
        if self.closed:
            raise RuntimeError(f"{call} on a closed environment: {self!r} was closed by close(); make a new one")
        if self._batch.busy:
            raise RuntimeError(f"{call} while this environment is busy: another call (step, reset) is under way, "
                               "from another thread or from a law calling back into its own environment; use one "
                               "environment per thread")

    def _reset_member(self, i: int, seed: Optional[int]) -> None:
        env = self._members[i]
        env._start_episode(seed, None)
        self._batch.reset_member(i, env.simulator._core)
        self._ended[i] = False

    def _infos(self, rows: np.ndarray) -> Dict[str, Any]:
        """The batched info of the members in rows (a boolean mask), from the outputs' arrays."""
        out = self._out
        failed = rows & out.terminated
        ok = rows & ~failed
        cost = out.cost.T.copy()  # one mask per kind of entry, shared by its keys (a fresh one every call)
        info: Dict[str, Any] = {
            "time": out.time.copy(), "_time": rows, "steps": out.steps.copy(), "_steps": rows,
            "inputs": out.inputs.copy(), "_inputs": rows, "action": out.action.copy(), "_action": rows,
            "cost": {"tracking": cost[0], "_tracking": ok, "vibration": cost[1], "_vibration": ok,
                     "effort": cost[2], "_effort": ok},
            "_cost": ok}
        if failed.any():
            errors = np.full(self.num_envs, None, dtype=object)
            for i in np.flatnonzero(failed):
                errors[i] = self._batch.error(int(i))
            info["error"], info["_error"] = errors, failed
        return info

    # ------------------------------------------------------------------ gymnasium API
    def reset(self, *, seed: Union[int, Sequence[Optional[int]], None] = None,
              options: Optional[Dict[str, Any]] = None) -> Tuple[np.ndarray, Dict[str, Any]]:
        """Reset every member (or those of ``options["reset_mask"]``); ``seed=s`` seeds member i with
        s + i, a list gives one seed per member."""
        self._check_open("reset()")
        n = self.num_envs
        if seed is None:
            seeds: List[Optional[int]] = [None] * n
        elif _is_int(seed):
            seeds = [_seed("seed", seed) + i for i in range(n)]
        elif isinstance(seed, (list, tuple, np.ndarray)):
            if len(seed) != n:
                raise ValueError(f"seed is a list of {len(seed)} seeds: expected one per member, num_envs = {n}")
            seeds = [None if s is None else _seed(f"seed[{i}]", s) for i, s in enumerate(list(seed))]
        else:
            raise TypeError(f"seed must be None, an int or a list of {n} seeds, got {type(seed).__name__}")
        mask = self._all
        if options is not None:
            if not isinstance(options, Mapping):
                raise TypeError(f"options = {options!r} has the wrong type ({type(options).__name__}): "
                                "expected None or a mapping")
            options = dict(options)
            if "reset_mask" in options:
                mask = options.pop("reset_mask")
                if not (isinstance(mask, np.ndarray) and mask.dtype == np.bool_ and mask.shape == (n,)):
                    raise ValueError(f"options['reset_mask'] must be a numpy bool array of shape ({n},)")
                if not mask.any():
                    raise ValueError("options['reset_mask'] resets no member: expected at least one True")
            if options:
                raise ValueError(f"{type(self).__name__}.reset takes no options but reset_mask, got {sorted(options)}")
        if not self._started and not mask.all():
            raise ValueError("the first reset() resets every member: no reset_mask")
        for i in np.flatnonzero(mask):
            self._reset_member(int(i), seeds[i])
        self._started = True
        return (self._out.obs.copy() if self.copy else self._out.obs), self._infos(mask.copy())

    def step(self, actions: Any) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, Dict[str, Any]]:
        """Hold every member's action for one control period: (obs, rewards, terminated, truncated, info),
        each batched over the members."""
        self._check_open("step()")
        if not self._started:
            raise RuntimeError("call reset() before step()")
        n, ni = self.num_envs, len(self.input_names)
        if isinstance(actions, np.ma.MaskedArray) and np.ma.is_masked(actions):
            raise ValueError("actions is a masked array with masked entries: expected every member's action")
        a = np.asarray(actions)
        if a.dtype.kind not in "iuf":
            raise ValueError(f"actions of dtype {a.dtype} are not valid: expected real numbers, shape ({n}, {ni}) "
                             f"({', '.join(self.input_names)} of each member in [-1, 1])")
        if a.shape != (n, ni):
            raise ValueError(f"expected actions of shape ({n}, {ni}) ({', '.join(self.input_names)} of each member "
                             f"in [-1, 1]), got shape {a.shape}")
        self._actions[...] = a
        # checked before any member is reset (the core checks the members it steps, and ignores the rest)
        if not np.isfinite(self._actions).all():
            bad_rows = ~np.isfinite(self._actions).all(axis=1)
            if self.autoreset_mode == AutoresetMode.NEXT_STEP:
                bad_rows &= ~self._ended              # the action of a member being reset is ignored
            if bad_rows.any():
                bad = int(np.flatnonzero(bad_rows)[0])
                raise ValueError(f"the action of member {bad} must be finite, got {self._actions[bad].tolist()}")
        skip = None
        if self._ended.any():
            if self.autoreset_mode == AutoresetMode.NEXT_STEP:
                skip = self._ended.copy()
                for i in np.flatnonzero(skip):
                    self._reset_member(int(i), None)
            elif self.autoreset_mode == AutoresetMode.SAME_STEP:  # ended by a law that raised last time
                for i in np.flatnonzero(self._ended):
                    self._reset_member(int(i), None)
            else:
                raise RuntimeError(f"members {np.flatnonzero(self._ended).tolist()} have ended their episodes and "
                                   "autoreset_mode is DISABLED: reset them with reset(options={'reset_mask': mask})")
        out = self._out
        try:
            bad = self._batch.step(self._actions, skip)
        except BaseException:  # a law's exception ended its member's episode (the others have stepped)
            self._ended = np.array([self._batch.ended(i) for i in range(n)])
            raise
        if bad >= 0:  # pragma: no cover - refused above
            raise ValueError(f"the action of member {bad} must be finite, got {self._actions[bad].tolist()}")
        # every member's flags are this call's (a member reset above has them down)
        self._ended = out.terminated | out.truncated
        if self.copy:
            obs, rewards, terminated, truncated = out.obs.copy(), out.reward.copy(), out.terminated.copy(), out.truncated.copy()
        else:  # the core's own arrays: no allocation for them
            obs, rewards, terminated, truncated = out.obs, out.reward, out.terminated, out.truncated
        if not (self.autoreset_mode == AutoresetMode.SAME_STEP and self._ended.any()):
            return obs, rewards, terminated, truncated, self._infos(self._all.copy())
        # same-step autoreset: the ended members' last observation and info, then their reset (which
        # writes their rows: the step's rewards and flags are kept apart first)
        ended = self._ended.copy()
        if not self.copy:
            rewards, terminated, truncated = rewards.copy(), terminated.copy(), truncated.copy()
        final_obs = np.full(n, None, dtype=object)
        for i in np.flatnonzero(ended):
            final_obs[i] = obs[i].copy()
        final_info = self._infos(ended.copy())
        for i in np.flatnonzero(ended):
            self._reset_member(int(i), None)
        obs[ended] = out.obs[ended]
        info = self._infos(self._all.copy())
        info["final_obs"], info["_final_obs"] = final_obs, ended
        info["final_info"], info["_final_info"] = final_info, ended.copy()
        return obs, rewards, terminated, truncated, info

    def render(self) -> Optional[Tuple[np.ndarray, ...]]:
        """The frames of the members in ``render_members`` (render_mode "rgb_array"), else None."""
        self._check_open("render()")
        if self.render_mode != "rgb_array":
            return None
        frames = [self._members[i].render() for i in self.render_members]
        return tuple(f for f in frames if f is not None)

    def close_extras(self, **kwargs: Any) -> None:
        """Release the members' simulators and the batch (its threads)."""
        if self._batch is not None and self._batch.busy:
            raise RuntimeError("close() while this environment is busy: another call (step, reset) is under way "
                               "from another thread; close it when that call has returned")
        for env in self._members:
            env.close()
        self._members = []
        self._batch = None

    # ------------------------------------------------------------------ attributes of the members
    def get_attr(self, name: str) -> Tuple[Any, ...]:
        """The attribute ``name`` of every member (a :class:`flexarm.envs.FlexArmEnv`), as a tuple."""
        self._check_open("get_attr()")
        return tuple(getattr(env, name) for env in self._members)

    def member_simulator(self, i: int) -> Any:
        """Member i's simulator (:class:`flexarm.Simulator`; its state is a live view)."""
        self._check_open("member_simulator()")
        return self._members[_count("i", i, 0, self.num_envs - 1)].simulator

    def __getstate__(self) -> Dict[str, Any]:
        raise TypeError(f"{type(self).__name__} does not pickle (its members run in the core's threads); "
                        "pickle the single environments, or rebuild it from its arguments")

    def __repr__(self) -> str:
        return (f"{type(self).__name__}(num_envs = {self.num_envs}, num_threads = {self.num_threads}, "
                f"{self.autoreset_mode.name})")


#: Names this module held before each plant's part moved to its own module; :mod:`flexarm.envs` has them (old
#: imports and pickles of the environments find them here too).
_MOVED = ('SingleLinkVectorEnv',)


def __getattr__(name: str) -> Any:
    if name in _MOVED:   # the old path's alias, by name (flexarm.envs imports this module)
        import importlib

        return getattr(importlib.import_module("flexarm.envs"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
