"""The single Gymnasium environments of the flexible manipulators: :class:`FlexArmEnv`, the two-link arm
and any plant given by its configuration.  What is a plant's own (its id, the measurements its reward
reads, its input scales, its default configuration, its frames) is its module ``flexarm.plants.<kind>.env``
(:class:`PlantEnv`); :class:`flexarm.envs.SingleLinkEnv`, the single flexible link, is defined there.

They are used through :mod:`flexarm.envs`, which registers them (and the vector environments of
:mod:`flexarm.control.vector_env`)::

    import gymnasium
    import flexarm.envs          # registers "flexarm/TwoLinkFlexible-v0" and "flexarm/SingleLinkFlexible-v0"

    env = gymnasium.make("flexarm/TwoLinkFlexible-v0", control_period=0.005, episode_length=5.0)
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

Gymnasium is an optional dependency (``pip install gymnasium``, or the project's ``gym`` extra):
``import flexarm`` does not import this module.

Every environment step is one call into the core's batch of environments
(:class:`flexarm._core.EnvBatch`, here a batch of one): it holds the action, steps the plant, and
computes the observation, the reward and the info's inputs and cost in compiled code, once.

The plant, the grid and the integrator are those of ``flexarm.Simulator``; the agent's inputs are
held constant over each control period (zero-order hold, :meth:`flexarm.Simulator.hold`), while the
plant integrates at ``time.dt`` in between.  An episode is therefore exactly the same sequence of
held inputs run through the core directly (a test checks this).

The environment is that of the configuration's plant (``config.plant.kind``); its measurements and
inputs are the plant's (``flexarm._core.PLANTS[kind]``).  What follows is written for the two-link arm;
the single flexible link (``plant.kind = "single_link"``, docs/plants.md) is described after it.

Observation
    The measurement vector of :data:`flexarm.controllers.MEASUREMENTS` at the end of the control
    period, as a float64 Box, unbounded (the measurements have no physical bounds; ``check_env``
    remarks on that with a warning).  By default without the oracle entries ``a`` and
    ``a_dot`` (the true a(t) of (17) and its rate, which no real sensor gives): 23 entries,
    ``observe_oracle=True`` gives all 25.  :attr:`FlexArmEnv.observation_names` lists them in order.
    Units: rad, rad/s, m, m/s, 1/m, 1/m², as documented in :class:`flexarm.controllers.Measurements`.
Action
    Four numbers in [-1, 1] (a float64 Box; values outside are clipped), scaled to the inputs
    (τ1, τ2, f1, f2) = action · (tau_max, tau_max, f_max, f_max), in N m and N, which replace the
    law (the plant runs open loop between actions; ``controller.kind`` is set to ``"none"``).  With
    ``residual=True`` the scaled action is added to the paper's law (31)-(41) (the built-in ``"rbf"``
    controller with the gains of ``config.controller``), which keeps running continuously at every
    plant step; only the residual is held.  ``residual`` may also be any
    :class:`flexarm.controllers.Controller` (Python or compiled) to use as the base law instead.
Reward
    ``-(w_e (e1² + e2²) + w_v (u1E² + u2E²) + w_u ‖action‖²) · control_period`` at the end of each
    control period, with e = θ - θd (rad), u_iE the tip deflections (m) and the clipped, dimensionless
    action; the return approximates the time integral of the cost, whatever the control period.
    Defaults: ``w_e = 1`` (1/(rad² s)), ``w_v = 10`` (1/(m² s)), ``w_u = 0.01`` (1/s).
Episode
    ``episode_length`` seconds (rounded up to whole control periods): ``truncated`` is True at its
    end.  ``terminated`` is True only when the simulation fails
    (:class:`flexarm.NumericalInstabilityError`: a non-finite or exploding state, or a Newton step of
    the trapezoidal rule that does not converge); that step's reward is ``-instability_penalty``
    (default 1000) and its observation is the one of the last completed plant step.  Stepping an
    ended episode raises ``RuntimeError``; call ``reset()``.  ``gymnasium.make`` honours
    ``episode_length`` too: the environment is registered without a ``TimeLimit`` (it truncates by
    itself), and ``env.spec.max_episode_steps`` is :attr:`FlexArmEnv.max_steps`, 1000 by default.
Reset
    ``reset(seed=...)`` builds a fresh simulator at the configuration's initial state (that of
    ``flexarm.Simulator(config)`` at t = 0), so that equal seeds and equal actions give identical
    episodes.  With ``init_angle_noise = δ > 0`` each initial joint angle is perturbed by a uniform
    draw from [-δ, δ] rad taken from the seeded ``np_random``.
Info
    ``time`` (s), ``steps`` (plant steps so far), ``inputs`` (τ1, τ2, f1, f2 applied at the end of the
    step: the held action in direct mode, base law + residual in residual mode), ``action`` (the
    clipped action), ``cost`` (the three weighted terms of the reward, before the sign and the
    control period) and, after a failure, ``error`` (the exception's message).
Rendering
    ``render_mode="rgb_array"``: every frame shows the whole reach of the arm (a square of half-side
    L1 + L2 around the base), so all frames have one size and ``gymnasium.wrappers.RecordVideo`` can
    write them (it needs moviepy).
Close
    ``close()`` releases the simulator; ``step()``, ``reset()`` and ``render()`` raise ``RuntimeError``
    after it, naming the environment.
Pickling
    An environment pickles (and copies with ``copy.deepcopy``) at the same state: the pickle holds its
    constructor's arguments, its random generator, its ``spec`` and the episode so far (the initial
    state and the actions), and unpickling rebuilds it and replays the episode, so that the next steps
    are those the original would take, bit for bit (replaying costs what the episode so far cost).  A
    base law of your own must pickle (a compiled one does, its function by reference; one that does
    not is refused with a TypeError) and keep its state in its state vector; if the replay does not reproduce the state (a law with a
    state outside it) the state itself is set, and the next steps agree to round-off only.

The single flexible link, ``"flexarm/SingleLinkFlexible-v0"`` (:class:`flexarm.envs.SingleLinkEnv`, or
:class:`FlexArmEnv` given a single-link configuration): the same keywords and the same conventions, with
the plant's own measurements, inputs and law.

Observation
    Its 9 measurements (none is an oracle): theta, dtheta (rad, rad/s), e = θ - θd(t), de (rad, rad/s),
    wL the tip deflection w(L) (m), yL_dot the absolute tip velocity (m/s), wpp0, wppL the curvatures
    at the root and the tip (1/m), wpppL the tip shear over EI (1/m²).
Action
    Two numbers in [-1, 1], (τ, F) = action · (tau_max, f_max): the hub torque (N m) and the tip force
    (N).  Defaults ``tau_max = 5`` N m (about four times the classical law's largest torque on the
    default move, 1.2 N m) and ``f_max = 2`` N (about twice its largest tip force, 1.1 N).  ``residual=True`` adds the action to the
    classical law τ = -kp e - kd ė, F = -ks ẏ(L) (the plant's default law; ``law=`` picks another of
    its laws, ``"pd"`` or ``"adaptive"``).
Reward
    ``-(w_e e² + w_v wL² + w_u ‖action‖²) · control_period``, with the same defaults.
Reset, Episode, Info, Close, Pickling
    As above; ``init_angle_noise`` perturbs the hub angle; ``info["inputs"]`` is (τ, F).
Rendering
    ``render_mode="rgb_array"``: the link drawn in the plane at true scale, from the hub, turned by θ
    and deflected by w normal to it, with the payload at its tip and the target angle dashed; every
    frame shows the square of half-side L around the hub (one frame size for an episode).

Longer than 600 lines because one class serves every plant: its contract (observation, action, reward,
episode, pickling) is written once here for both plants, and the single link's frames are drawn here
(the animation module draws the two-link arm only).
"""
from __future__ import annotations

import copy
import math
import numbers
import pickle
from typing import Any, Callable, Dict, List, Mapping, Optional, Tuple, Union

import numpy as np

try:
    import gymnasium
    from gymnasium import spaces
    from gymnasium.envs.registration import EnvSpec
except ModuleNotFoundError as err:  # pragma: no cover - depends on the installation
    raise ModuleNotFoundError(f"flexarm.envs needs gymnasium ({err}); install it with "
                              "pip install \"gymnasium>=1.0\" (or the project's gym extra)",
                              name=err.name) from err

from .. import _core
from ..config import Config
from ..plants import DEFAULT_PLANT, PLANTS, get_plant
from .controllers import Controller
from ..simulator import Simulator

__all__ = ["FlexArmEnv", "PlantEnv", "plant_env", "plant_envs", "measurement_vector"]

#: Relative tolerance with which ``control_period`` must be a multiple of ``time.dt``.
PERIOD_TOLERANCE = 1e-9

#: How the core's refusal of a second call into a busy environment begins (flexarm._core.EnvBatch).
BUSY = "this environment is busy"

#: The most plant steps in one control period, and control periods in one episode.
MAX_SUBSTEPS = 10**9
MAX_PERIODS = 10**12


def measurement_vector(sim: Simulator, y: Optional[np.ndarray] = None) -> np.ndarray:
    """The measurement vector of :data:`~flexarm.controllers.MEASUREMENTS` at state y (default: the
    simulator's current state), as a new float64 array."""
    return np.asarray(sim.measurements(None if y is None else np.asarray(y, dtype=float)), dtype=np.float64)


class PlantEnv:
    """What an environment needs of a plant beyond its schema (``flexarm._core.PLANTS[kind]``), which the
    plant's own module ``flexarm.plants.<kind>.env`` gives as ``ENV``: its Gymnasium id and entry points, the
    measurements of the reward's tracking and vibration terms, the default input scales, the default
    configuration, and the drawing of a frame (``render(env)``, an RGB array)."""

    __slots__ = ("env_id", "errors", "tips", "scales", "default_config", "render", "entry_point",
                 "vector_entry_point")

    def __init__(self, env_id: str, errors: Tuple[str, ...], tips: Tuple[str, ...], scales: Dict[str, float],
                 default_config: Callable[[], Config], render: Callable[[Any], np.ndarray], entry_point: str,
                 vector_entry_point: str) -> None:
        self.env_id, self.errors, self.tips = env_id, errors, tips
        self.scales, self.default_config, self.render = scales, default_config, render
        self.entry_point, self.vector_entry_point = entry_point, vector_entry_point


def plant_env(kind: str) -> PlantEnv:
    """The environment description of plant ``kind`` (its ``flexarm.plants.<kind>.env.ENV``)."""
    return get_plant(kind).env.ENV


def plant_envs() -> Dict[str, PlantEnv]:
    """Every plant's environment description, by ``plant.kind``."""
    return {kind: plant_env(kind) for kind in PLANTS}


def _positive(name: str, value: Any, hint: str = "") -> float:
    """``float(value)`` if it is a finite number > 0, else a ValueError naming the argument."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a real number, got {type(value).__name__}")
    x = float(value)
    if not (math.isfinite(x) and x > 0.0):
        raise ValueError(f"{name} = {value!r} is out of range: expected a finite {name} > 0{hint}")
    return x


def _nonnegative(name: str, value: Any) -> float:
    """``float(value)`` if it is a finite number >= 0, else a ValueError naming the argument."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a real number, got {type(value).__name__}")
    x = float(value)
    if not (math.isfinite(x) and x >= 0.0):
        raise ValueError(f"{name} = {value!r} is out of range: expected a finite {name} >= 0")
    return x


class _Outputs:
    """The arrays an :class:`flexarm._core.EnvBatch` writes, one row per member (bound once; every reset
    and step writes the rows of the members it touches)."""

    __slots__ = ("obs", "reward", "terminated", "truncated", "inputs", "action", "cost", "time", "steps", "row0")

    def __init__(self, n: int, n_obs: int, n_inputs: int) -> None:
        self.obs = np.zeros((n, n_obs))
        self.reward = np.zeros(n)
        self.terminated = np.zeros(n, dtype=bool)
        self.truncated = np.zeros(n, dtype=bool)
        self.inputs = np.zeros((n, n_inputs))
        self.action = np.zeros((n, n_inputs))
        self.cost = np.zeros((n, 3))  # tracking, vibration, effort
        self.time = np.zeros(n)
        self.steps = np.zeros(n, dtype=np.int64)
        #: member 0's rows of obs, inputs, action and cost as views made once, for the single environment's
        #: step (a copy of a view made per step costs twice the copy itself); the vector environment reads
        #: whole arrays
        self.row0 = (self.obs[0], self.inputs[0], self.action[0], self.cost[0])

    def bind(self, batch: Any) -> None:
        batch.set_outputs(self.obs, self.reward, self.terminated, self.truncated, self.inputs, self.action,
                          self.cost, self.time, self.steps)

    def info(self, i: int, terminated: Optional[bool] = None) -> Dict[str, Any]:
        """Member i's info dict (as :meth:`FlexArmEnv.step` returns it), from what its step computed
        (``terminated``: member i's flag, when the caller has read it already)."""
        _, inputs, action, costs = self.row0 if i == 0 else (None, self.inputs[i], self.action[i], self.cost[i])
        if self.terminated.item(i) if terminated is None else terminated:
            cost = {}
        else:
            tracking, vibration, effort = costs.tolist()
            cost = {"tracking": tracking, "vibration": vibration, "effort": effort}
        return {"time": self.time.item(i), "steps": self.steps.item(i), "inputs": inputs.copy(),
                "action": action.copy(), "cost": cost}


class FlexArmEnv(gymnasium.Env):
    """The two-link flexible manipulator as a Gymnasium environment (see the module docstring); given
    the configuration of another plant (``config.plant.kind``), that plant's environment.

    Parameters
    ----------
    config : flexarm.Config, optional
        Plant, target, grid and integrator (default :func:`flexarm.paper_config`; that of
        ``flexarm.Config(plant={"kind": "single_link"})`` for :class:`flexarm.envs.SingleLinkEnv`).  ``time.duration``
        and ``time.record_every`` are not used; the gains in ``config.controller`` are those of the
        base law in residual mode.
    residual : bool or flexarm.controllers.Controller
        False (default): the action is the inputs.  True: the action is a residual added to the
        plant's law (the paper's, the built-in "rbf", on the two-link arm; "classical" on the single
        link; or ``law``).  A Controller: the residual is added to that law.
    law : str, optional
        With ``residual=True``, the built-in law (a ``controller.kind`` of the plant other than
        "none") the residual is added to; default the plant's default law.
    control_period : float
        Seconds between actions (zero-order hold), a positive integer multiple of ``time.dt``
        (default 0.005 s, 10 plant steps at the paper's dt = 5e-4 s).
    episode_length : float
        Seconds per episode, at least one control period (default 5 s).
    tau_max, f_max : float, optional
        Input scale: an action of ±1 is ±tau_max N m on a joint, ±f_max N on a tip.  Defaults: the
        configuration's actuator limits ``control.tau_max``, ``control.f_max`` where they are finite,
        else 50, 20 on the two-link arm and 5, 2 on the single link.
    w_e, w_v, w_u : float
        Weights of the tracking, vibration and effort terms of the reward (defaults 1, 10, 0.01).
    observe_oracle : bool
        Include the true a(t) and ȧ(t) in the observation (default False; the single link has no
        oracle measurement).
    init_angle_noise : float
        Half-width (rad) of the uniform perturbation of the initial joint angles at reset (default 0).
    instability_penalty : float
        The reward is ``-instability_penalty`` on the step at which the simulation fails (default 1000).
    render_mode : None or "rgb_array"
        ``"rgb_array"``: :meth:`render` returns the arm in the plane as an RGB array (h, w, 3), drawn
        by the same code as ``flexarm animate`` (true scale); ``"human"`` (a window) is not offered.
        None: no rendering.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 25}

    #: The plant of the default configuration.
    default_plant = DEFAULT_PLANT
    #: The plants the class serves (None: every plant of the registry, :data:`flexarm.plants.PLANTS`).
    plants: Optional[Tuple[str, ...]] = None

    def __init__(self, config: Optional[Config] = None, *, residual: Union[bool, Controller] = False,
                 control_period: float = 0.005, episode_length: float = 5.0,
                 tau_max: Optional[float] = None, f_max: Optional[float] = None,
                 w_e: float = 1.0, w_v: float = 10.0, w_u: float = 0.01,
                 observe_oracle: bool = False, init_angle_noise: float = 0.0,
                 instability_penalty: float = 1000.0, render_mode: Optional[str] = None,
                 law: Optional[str] = None) -> None:
        super().__init__()
        # the constructor's arguments as given: a pickle rebuilds the environment from them
        self._args: Dict[str, Any] = dict(
            config=config, residual=residual, control_period=control_period, episode_length=episode_length,
            tau_max=tau_max, f_max=f_max, w_e=w_e, w_v=w_v, w_u=w_u, observe_oracle=observe_oracle,
            init_angle_noise=init_angle_noise, instability_penalty=instability_penalty, render_mode=render_mode,
            law=law)
        self._closed = False
        self.config = plant_env(self.default_plant).default_config() if config is None else config
        if not isinstance(self.config, Config):
            raise TypeError(f"config must be a flexarm.Config, got {type(self.config).__name__}")
        #: The plant (``config.plant.kind``).
        self.plant_kind: str = str(self.config.plant.kind)
        served = tuple(PLANTS) if self.plants is None else tuple(self.plants)
        if self.plant_kind not in served:
            raise ValueError(f"config.plant.kind = {self.plant_kind!r} is not a plant {type(self).__name__} "
                             f"serves: expected one of {', '.join(map(repr, served))}"
                             + ("" if self.plant_kind not in PLANTS else
                                f" (FlexArmEnv(config) serves {self.plant_kind!r})"))
        self._plant = plant_env(self.plant_kind)
        schema = _core.PLANTS[self.plant_kind]
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode = {render_mode!r} is not supported: expected None or 'rgb_array' "
                             "(frames of the arm as arrays; for a window, show them with matplotlib, or "
                             "draw a recorded run with flexarm.animate)")
        self.render_mode = render_mode
        dt = self.config.time.dt
        self.control_period = _positive("control_period", control_period,
                                        f", a multiple of time.dt = {dt:g} s")
        n = round(self.control_period / dt)
        if n < 1 or abs(self.control_period - n * dt) > PERIOD_TOLERANCE * self.control_period:
            raise ValueError(f"control_period = {control_period!r} s is not a multiple of time.dt = {dt:g} s: "
                             f"expected control_period = n dt for an integer n >= 1, e.g. {max(n, 1) * dt:g} s "
                             "(or change time.dt in the configuration)")
        if n > MAX_SUBSTEPS:
            raise ValueError(f"control_period = {control_period!r} s is out of range: expected at most "
                             f"{MAX_SUBSTEPS:.0e} steps of time.dt = {dt:g} s per control period")
        #: Plant steps per control period.
        self.substeps = int(n)
        self.episode_length = _positive("episode_length", episode_length)
        if self.episode_length < self.control_period * (1.0 - PERIOD_TOLERANCE):
            raise ValueError(f"episode_length = {episode_length!r} s is out of range: expected "
                             f"episode_length >= control_period = {self.control_period:g} s")
        periods = self.episode_length / self.control_period
        if periods > MAX_PERIODS:
            raise ValueError(f"episode_length = {episode_length!r} s is out of range: expected at most "
                             f"{MAX_PERIODS:.0e} control periods of {self.control_period:g} s")
        #: Control periods per episode (episode_length rounded up to whole periods).
        self.max_steps = int(math.ceil(periods - PERIOD_TOLERANCE))
        # the default scale: the configuration's actuator limits where it sets them, else the plant's
        defaults = dict(self._plant.scales)
        for key in ("tau_max", "f_max"):
            limit = float(getattr(self.config.control, key))
            if math.isfinite(limit):
                defaults[key] = limit
        self.tau_max = _positive("tau_max", defaults["tau_max"] if tau_max is None else tau_max, " (N m)")
        self.f_max = _positive("f_max", defaults["f_max"] if f_max is None else f_max, " (N)")
        #: The plant's inputs, in the order of the action.
        self.input_names: Tuple[str, ...] = tuple(str(entry[0]) for entry in schema["inputs"])
        self._scale = np.array([{"tau_max": self.tau_max, "f_max": self.f_max}[entry[3]]
                                for entry in schema["inputs"]])
        self.w_e, self.w_v, self.w_u = (_nonnegative("w_e", w_e), _nonnegative("w_v", w_v),
                                        _nonnegative("w_u", w_u))
        self.init_angle_noise = _nonnegative("init_angle_noise", init_angle_noise)
        self.instability_penalty = _nonnegative("instability_penalty", instability_penalty)
        if not isinstance(observe_oracle, (bool, np.bool_)):
            raise TypeError(f"observe_oracle must be a bool, got {type(observe_oracle).__name__}")
        self.observe_oracle = bool(observe_oracle)

        # direct mode: the held action replaces the law (open loop between actions); residual mode: it
        # is added to the base law (the plant's built-in law for residual=True, else the given controller)
        laws = tuple(str(entry[0]) for entry in schema["controllers"] if entry[0] != "none")
        if law is not None:
            if not isinstance(law, str):
                raise TypeError(f"law must be None or a str (a controller.kind of plant {self.plant_kind!r}), "
                                f"got {type(law).__name__}")
            if law not in laws:
                raise ValueError(f"law = {law!r} is not a law of plant {self.plant_kind!r}: expected one of "
                                 f"{', '.join(map(repr, laws))}")
            if residual is not True:
                raise ValueError(f"law = {law!r} is the base law of residual=True; got residual = {residual!r} "
                                 "(set residual=True, or leave law unset)")
        self.controller: Optional[Controller] = None
        if isinstance(residual, Controller):
            self.controller = residual
            self._hold_mode = "add"
        elif isinstance(residual, (bool, np.bool_)):
            kind = (law or str(schema["default_law"])) if residual else "none"
            if self.config.controller.kind != kind:
                self.config = self.config.replace(**{"controller.kind": kind})
            self._hold_mode = "add" if residual else "replace"
        else:
            raise TypeError("residual must be a bool or a flexarm.controllers.Controller, "
                            f"got {type(residual).__name__}")
        self.residual = self._hold_mode == "add"

        measurements = tuple(str(entry[0]) for entry in schema["measurements"])
        oracle = tuple(str(entry[0]) for entry in schema["measurements"] if entry[3])
        self._measurements = measurements
        #: Names of the observation entries, in order.
        self.observation_names: Tuple[str, ...] = tuple(
            name for name in measurements if self.observe_oracle or name not in oracle)
        self._observed = np.array([measurements.index(name) for name in self.observation_names])
        self._errors = [measurements.index(name) for name in self._plant.errors]
        self._tips = [measurements.index(name) for name in self._plant.tips]
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(len(self.observation_names),),
                                            dtype=np.float64)
        #: The inputs (τ1, τ2, f1, f2 on the two-link arm, τ, F on the single link), each scaled to
        #: [-1, 1] by tau_max (torques) or f_max (forces).
        self.action_space = spaces.Box(-1.0, 1.0, shape=(len(self.input_names),), dtype=np.float64)

        # every step is one of the core's batch steps (flexarm._core.EnvBatch): here a batch of one
        self._batch = _core.EnvBatch(self._batch_spec(), 1, 1)
        self._out = _Outputs(1, len(self.observation_names), len(self.input_names))
        self._out.bind(self._batch)
        self._act = np.zeros((1, len(self.input_names)))
        self._act_row = self._act[0]  # a view made once
        self._action_shape = (len(self.input_names),)
        self._sim: Optional[Simulator] = self._new_simulator()  # builds once now, to validate early
        self._fresh = True
        self._steps = 0
        self._done: Optional[str] = None
        self._obs: Optional[np.ndarray] = None
        # the episode so far, replayed by a pickle: the perturbed initial state (None: unperturbed) and
        # the clipped actions of its steps (the failing one included)
        self._start: Optional[np.ndarray] = None
        self._actions: List[np.ndarray] = []

    # ------------------------------------------------------------------ helpers
    @property
    def simulator(self) -> Simulator:
        """The simulator of the current episode (its state is a live numpy view)."""
        self._check_open("env.simulator")
        if self._sim is None:  # pragma: no cover - set in __init__
            raise RuntimeError("no simulator; call reset()")
        return self._sim

    @property
    def spec(self) -> Optional[EnvSpec]:
        """The specification ``gymnasium.make`` made the environment from, or None.  Its
        ``max_episode_steps`` is :attr:`max_steps` (episode_length in control periods): the environment
        truncates by itself, and is registered without a TimeLimit."""
        return self._spec

    @spec.setter
    def spec(self, value: Optional[EnvSpec]) -> None:
        if value is not None and value.max_episode_steps is None:
            value = copy.copy(value)
            value.max_episode_steps = self.max_steps
        self._spec = value

    _spec: Optional[EnvSpec] = None

    def _check_open(self, call: str) -> None:
        if self._closed:
            made = f" (made as {self._spec.id})" if self._spec is not None else ""
            raise RuntimeError(f"{call} on a closed environment: {self!r}{made} was closed by close(); "
                               f"make a new one ({type(self).__name__}(...) or gymnasium.make(...))")

    def _check_idle(self, call: str) -> None:
        if self._batch.busy:
            raise RuntimeError(f"{call} while this environment is busy: another call (step, reset) is under way, "
                               "from another thread or from a law calling back into its own environment; use one "
                               "environment per thread")

    def _new_simulator(self) -> Simulator:
        sim = Simulator(self.config, controller=self.controller)
        sim.hold(tuple(0.0 for _ in self.input_names), self._hold_mode)
        return sim

    def _batch_spec(self) -> Dict[str, Any]:
        """What one environment step is, for the core's batch (:class:`flexarm._core.EnvBatch`)."""
        return {"substeps": self.substeps, "scale": [float(x) for x in self._scale], "mode": self._hold_mode,
                "observed": [int(j) for j in self._observed], "errors": list(self._errors), "tips": list(self._tips),
                "w_e": self.w_e, "w_v": self.w_v, "w_u": self.w_u, "control_period": self.control_period,
                "penalty": self.instability_penalty, "max_steps": self.max_steps}

    # ------------------------------------------------------------------ gymnasium API
    def _start_episode(self, seed: Optional[int], options: Optional[Dict[str, Any]]) -> None:
        """Everything of :meth:`reset` but the observation: the seeded generator, a fresh simulator at
        the initial state (perturbed by ``init_angle_noise``) and the episode's bookkeeping."""
        self._check_open("reset()")
        self._check_idle("reset()")
        super().reset(seed=seed)
        if options is not None and not isinstance(options, Mapping):
            raise TypeError(f"options = {options!r} has the wrong type ({type(options).__name__}): "
                            f"expected None or a mapping ({type(self).__name__}.reset takes no options)")
        if options:
            raise ValueError(f"{type(self).__name__}.reset takes no options, got {sorted(options)}; "
                             "configure the environment through its constructor")
        if not self._fresh:
            self._sim = self._new_simulator()
        self._fresh = False
        sim = self.simulator
        if self.init_angle_noise > 0.0:
            y = sim.state.copy()
            angles = sim.layout["theta"]
            y[angles] += self.np_random.uniform(-self.init_angle_noise, self.init_angle_noise, y[angles].size)
            sim.set_state(y)
            self._start = y
        else:
            self._start = None
        self._actions = []
        self._steps = 0
        self._done = None

    def reset(self, *, seed: Optional[int] = None, options: Optional[Dict[str, Any]] = None):
        """Start an episode at the initial state (perturbed when ``init_angle_noise > 0``)."""
        self._start_episode(seed, options)
        self._batch.reset_member(0, self.simulator._core)
        self._obs = self._out.obs[0].copy()
        return self._obs.copy(), self._out.info(0)

    def step(self, action):
        """Hold the action for one control period; return (obs, reward, terminated, truncated, info)."""
        if self._closed or self._obs is None or self._done is not None:  # one test on the common path
            self._check_open("step()")
            if self._obs is None:
                raise RuntimeError("call reset() before step()")
            raise RuntimeError(f"the episode has ended ({self._done}); call reset() to start a new one")
        a = np.asarray(action)
        if a.dtype.kind not in "iuf" or a.shape != self._action_shape:
            n, names = len(self.input_names), ", ".join(self.input_names)
            if a.dtype.kind not in "iuf":
                raise ValueError(f"action = {action!r} is not valid: expected {n} real numbers "
                                 f"({names} in [-1, 1])")
            raise ValueError(f"expected an action of shape ({n},) ({names} in [-1, 1]), "
                             f"got shape {a.shape}")
        out = self._out
        self._act_row[...] = a  # as float64
        try:
            # clips, holds, steps, observes (flexarm._core.EnvBatch); a non-finite action steps nothing
            bad = self._batch.step(self._act)
        except BaseException as err:  # e.g. a base law of your own that raised: the episode ends with it
            if isinstance(err, RuntimeError) and str(err).startswith(BUSY):  # refused before anything stepped
                raise RuntimeError(f"step() while {err}") from None
            self._done = f"ended by {type(err).__name__}: {err}"
            self._actions.append(out.row0[2].copy())
            raise
        if bad >= 0:
            raise ValueError(f"the action must be finite, got {self._act[0].tolist()}")
        obs, _, action, _ = out.row0
        self._actions.append(action.copy())
        terminated = out.terminated.item(0)
        info = out.info(0, terminated)
        if terminated:
            self._done = "terminated: the simulation failed"
            info["error"] = self._batch.error(0)
            return self._obs.copy(), out.reward.item(0), True, False, info
        self._steps += 1
        self._obs = obs.copy()
        truncated = out.truncated.item(0)
        if truncated:
            self._done = "truncated at episode_length"
        return self._obs.copy(), out.reward.item(0), False, truncated, info

    def render(self) -> Optional[np.ndarray]:
        """The arm at the current state as an RGB array (render_mode "rgb_array"), else None."""
        self._check_open("render()")
        if self.render_mode != "rgb_array":
            return None
        return self._plant.render(self)

    def close(self) -> None:
        """Release the simulator.  The environment cannot be used after it: step(), reset() and
        render() raise RuntimeError.  Closing again does nothing."""
        self._closed = True
        self._sim = None
        super().close()

    # ------------------------------------------------------------------ pickling
    def __getstate__(self) -> Dict[str, Any]:
        """What a pickle holds: the constructor's arguments, the random generator, the specification
        and the episode so far (its initial state and actions), not the simulator."""
        if self.controller is not None:
            try:
                pickle.dumps(self.controller)
            except Exception as err:
                raise TypeError(f"cannot pickle {self!r}: its base law {self.controller!r} does not pickle "
                                f"({type(err).__name__}: {err}); a Python Controller whose attributes pickle "
                                "does, or rebuild the environment from its arguments") from err
        episode = None
        if not self._closed and self._obs is not None:
            sim = self.simulator
            episode = {"start": self._start, "actions": list(self._actions), "steps": self._steps,
                       "done": self._done, "obs": self._obs, "state": sim.state.copy(), "time": sim.time}
        return {"args": self._args, "closed": self._closed, "spec": self._spec, "episode": episode,
                "np_random": self._np_random, "np_random_seed": self._np_random_seed}

    def __setstate__(self, state: Dict[str, Any]) -> None:
        """Rebuild the environment from its arguments and replay the episode so far: the same state,
        bit for bit, as when it was pickled (see the module docstring)."""
        self.__init__(**state["args"])  # type: ignore[misc]
        self._spec = state["spec"]
        self._np_random, self._np_random_seed = state["np_random"], state["np_random_seed"]
        if state["closed"]:
            self.close()
            return
        episode = state["episode"]
        if episode is None:
            return
        sim = self.simulator
        self._fresh = False
        if episode["start"] is not None:
            sim.set_state(episode["start"])
        try:
            for a in episode["actions"]:
                sim.hold(a * self._scale, self._hold_mode)
                sim.step(self.substeps)
        except Exception:  # the failing step of a failed episode: it fails again (or see below)
            pass
        if not (sim.time == episode["time"] and np.array_equal(sim.state, episode["state"], equal_nan=True)):
            # a law whose outputs depend on more than its state vector: no replay reproduces it, the
            # state itself is set (then the next steps agree to round-off, the solver being fresh)
            sim.set_state(episode["state"], time=episode["time"])
        if episode["done"] is None:  # the batch of one goes on from here (an ended episode is refused first)
            self._batch.reset_member(0, sim._core, periods=episode["steps"])
        self._start, self._actions = episode["start"], list(episode["actions"])
        self._steps, self._done, self._obs = episode["steps"], episode["done"], episode["obs"]

    def __repr__(self) -> str:
        mode = "residual" if self.residual else "direct"
        plant = "" if self.plant_kind == self.default_plant else f"{self.plant_kind}, "
        return (f"{type(self).__name__}({plant}{mode}, control_period = {self.control_period:g} s "
                f"({self.substeps} x dt), episode_length = {self.episode_length:g} s, "
                f"tau_max = {self.tau_max:g} N m, f_max = {self.f_max:g} N)")


#: Names this module held before each plant's part moved to its own module; :mod:`flexarm.envs` has them (old
#: imports and pickles of the environments find them here too).
_MOVED = ('ENV_ID', 'SINGLE_LINK_ENV_ID', 'SingleLinkEnv', 'PLANT_ENVS')


def __getattr__(name: str) -> Any:
    if name in _MOVED:   # the old path's alias, by name (flexarm.envs imports this module)
        import importlib

        return getattr(importlib.import_module("flexarm.envs"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
