"""`Simulator`: the compiled core behind a Python interface shared with the NumPy twin.

The loop runs in C++ with the GIL released; Ctrl-C interrupts a run within about 50 ms and leaves the
simulator usable at the last completed step.  One Simulator serves one thread at a time: a call made
while another is under way (from another thread, or from a controller into its own simulator)
raises ``RuntimeError`` saying it is busy.  Run many Simulators in parallel, one thread each.  State accessors are numpy *views* into the core's
memory: they stay valid as long as they live (they keep the simulator alive) and writing to them
changes the simulation.
"""
from __future__ import annotations

import numbers
from typing import Any, Callable, Dict, Optional, Sequence, Tuple

import numpy as np

from . import _core
from .config import Config, check_gain_condition, paper_config
from .config_sections import ERROR_CONTROLLED
from .errors import NumericalInstabilityError, check_step_count
from .results import RESULTS_CLASSES, AnyResults

__all__ = ["Simulator"]

def _note(err: BaseException, text: str) -> None:
    """Attach a note to an exception (shown under its message by Python >= 3.11)."""
    if hasattr(err, "add_note"):
        err.add_note(text)


def _raised_by_law(err: BaseException) -> bool:
    tb = err.__traceback__
    while tb is not None:
        if tb.tb_frame.f_code.co_name in ("compute", "_compute_raw", "initial_state"):
            return True
        tb = tb.tb_next
    return False


def _check_controller(controller: Any, plant: str) -> None:
    from .control.controllers import Controller

    if not isinstance(controller, Controller):
        raise TypeError("controller must be a flexarm.controllers.Controller, "
                        f"got {type(controller).__name__}")
    # (state_size and initial_state are checked by the core, which reads them)
    oracle = getattr(controller, "uses_oracle", False)
    if not isinstance(oracle, (bool, np.bool_)):
        raise TypeError(f"controller.uses_oracle = {oracle!r} has the wrong type: expected True or False")
    controller._bind_plant(plant)  # the plants it serves, the names it reads; its sizes


def _state_vector(y: Any, n: int) -> np.ndarray:
    a = np.asarray(y)
    if a.dtype.kind not in "iuf":
        raise ValueError(f"y is not valid: expected a state vector of {n} real numbers, got dtype {a.dtype}")
    return a


def _time(t: Any) -> Optional[float]:
    if t is None:
        return None
    if isinstance(t, (bool, np.bool_)) or not isinstance(t, numbers.Real):
        raise TypeError(f"t = {t!r} has the wrong type: expected a number (s) or None")
    return float(t)


class Simulator:
    """Simulate one configuration with the C++ core.

    Parameters
    ----------
    config : Config, optional
        The configuration (default: :func:`flexarm.paper_config`, the paper's nominal case).
    check_stability : bool
        With ``time.integrator = "explicit"``, refuse an unstable ``time.dt`` (one eigenvalue problem
        of the scheme's one-step amplification matrix; the ``ValueError`` states the stability
        limit).  Set to False only to study the blow-up itself.
    controller : flexarm.controllers.Controller, optional
        A law of your own, used instead of ``config.controller.kind`` (the gains in
        ``config.controller`` stay available to it): a Python :class:`~flexarm.controllers.Controller`
        (called from the C++ loop with the GIL), or a
        :class:`~flexarm.controllers.CompiledController` (called without it).
    solver : {"bordered", "sparselu", "dense"}
        Linear solver of the trapezoidal rule's Newton iteration: the structured default, Eigen's
        general sparse LU, or a dense LU of the whole matrix (the last two are kept as reference
        kernels for benchmarks; the dense one costs O(n^3) per Jacobian and O(n^2) per solve).

    Raises
    ------
    ValueError
        Invalid configuration (``flexarm.ConfigError``) or an unstable explicit ``dt``.
    """

    backend = "cpp"

    def __init__(self, config: Optional[Config] = None, check_stability: bool = True,
                 controller=None, solver: str = "bordered") -> None:
        self.config = paper_config() if config is None else config
        if not isinstance(self.config, Config):
            raise TypeError(f"config must be a flexarm.Config, got {type(self.config).__name__}")
        if controller is not None:
            _check_controller(controller, self.config.plant.kind)
        else:
            check_gain_condition(self.config, stacklevel=3)
        self.controller = controller
        try:
            self._core = _core.Simulator(self.config.to_dict(), bool(check_stability), solver, controller)
        except Exception as err:
            if controller is not None and _raised_by_law(err):
                _note(err, "flexarm: raised by the controller while the simulator was built: the implicit "
                           "integrator calls the law at arbitrary states to find the sparsity of F (and the "
                           "explicit stability test at the initial state), so a law must return finite values "
                           "without raising everywhere; or use time.integrator = 'explicit'")
            raise
        self.layout: Dict[str, slice] = dict(self._core.layout)
        self._stability_limit: Optional[float] = None  # computed on request (stability_limit())
        self._accuracy_checked = controller is not None  # the guard judges the built-in laws' loops

    def _check_accuracy(self) -> None:
        """The accuracy guard (flexarm.accuracy), at the first run or step."""
        if not self._accuracy_checked:
            from .accuracy import check_first_run

            self._accuracy_checked = check_first_run(self)

    # ------------------------------------------------------------------ state
    @property
    def plant_kind(self) -> str:
        """The plant simulated (``plant.kind``; its measurements, inputs and records:
        ``flexarm._core.PLANTS[sim.plant_kind]``)."""
        return self._core.plant_kind

    @property
    def n_state(self) -> int:
        """Number of entries of the state vector."""
        return self._core.n_state

    @property
    def time(self) -> float:
        """Simulated time (s)."""
        return self._core.time

    @property
    def steps(self) -> int:
        """Steps taken so far."""
        return self._core.steps

    @property
    def state(self) -> np.ndarray:
        """The whole state vector (a view; see the module docstring for the layout)."""
        return self._core.state

    def _view(self, name: str) -> np.ndarray:
        return self._core.state[self.layout[name]]

    theta = property(lambda self: self._view("theta"), doc="θ1, θ2 (rad), view")
    dtheta = property(lambda self: self._view("dtheta"), doc="θ̇1, θ̇2 (rad/s), view")
    u1 = property(lambda self: self._view("u1"), doc="u1 at nodes 1..N1 (m), view")
    u2 = property(lambda self: self._view("u2"), doc="u2 at nodes 1..N2 (m), view")
    v1 = property(lambda self: self._view("v1"), doc="u̇1 at nodes 1..N1 (m/s), view")
    v2 = property(lambda self: self._view("v2"), doc="u̇2 at nodes 1..N2 (m/s), view")
    I = property(lambda self: self._view("I"), doc="integral states I1, I2 of (18)-(19), view")  # noqa: E741 (the paper's name)
    W = property(lambda self: self._view("W"), doc="the law's state, view (the RBF weights (kg) of 'rbf')")
    w = property(lambda self: self._view("w"), doc="w at nodes 1..N (m), view (a plant of one link)")
    v = property(lambda self: self._view("v"), doc="ẇ at nodes 1..N (m/s), view (a plant of one link)")

    def set_state(self, y: np.ndarray, time: Optional[float] = None) -> None:
        """Overwrite the state (and optionally the time).  The state is a new start: a sampled law samples
        it at the next step (then at the regular instants), and the next :meth:`run` records it first."""
        y = np.asarray(y, dtype=float)
        if y.shape != (self.n_state,):
            raise ValueError(f"expected a state vector of {self.n_state} entries, got shape {y.shape}")
        if time is not None and not np.isfinite(float(time)):
            raise ValueError(f"time = {time!r} is out of range: expected a finite number (s)")
        self._core.set_state(y, None if time is None else float(time))  # refused while busy

    # ------------------------------------------------------------------ evaluation
    def rhs(self, y: np.ndarray, t: Optional[float] = None) -> np.ndarray:
        """y' = F(t, y) of the closed loop (new array); t defaults to the current time."""
        return self._core.rhs(_state_vector(y, self.n_state), _time(t))

    def inputs(self, y: np.ndarray, t: Optional[float] = None) -> dict:
        """Inputs (tau1, tau2, f1, f2), a, a_hat, tip velocities and boundary signals at state y."""
        return self._core.inputs(_state_vector(y, self.n_state), _time(t))

    def lyapunov(self, y: np.ndarray, t: Optional[float] = None) -> float:
        """The Lyapunov function V (docs/model.md §7) at state y."""
        return self._core.lyapunov(_state_vector(y, self.n_state), _time(t))

    def jacobian(self, y: np.ndarray, t: Optional[float] = None) -> np.ndarray:
        """The dense Jacobian dF/dy of the closed loop at y, exact: the plant's analytic tangents and the
        law's (a Python or compiled law: central differences of the law alone; docs/model.md §6)."""
        return self._core.jacobian(_state_vector(y, self.n_state), _time(t))

    def linearize(self, at: Optional[np.ndarray] = None, t: Optional[float] = None,
                  u: Optional[Sequence[float]] = None, closed: bool = False, outputs: Any = None,
                  disturbances: bool = True) -> Any:
        """The linear model at an operating point (:class:`flexarm.analysis.LinearModel`, docs/linear.md):
        open loop, or ``closed=True`` with this simulator's own law (a Python or compiled law too), its
        states then among the model's.  ``at`` (default: at rest at the targets), ``t``, ``u``,
        ``outputs``, ``disturbances`` as in :func:`flexarm.analysis.linearize`.  The simulator's state,
        time and held inputs are left as they were."""
        from .analysis.linear import _linearize

        if not isinstance(closed, (bool, np.bool_)):
            raise TypeError(f"closed = {closed!r} has the wrong type: expected True or False")
        if closed and self.config.control.period > 0:
            raise ValueError(f"closed = True needs a continuous-time law: control.period = "
                             f"{self.config.control.period:g} s here (sampled); linearise the continuous loop "
                             "with flexarm.analysis.linearize(config, law=...)")
        name = None
        if closed:
            name = self.config.controller.kind if self.controller is None else getattr(
                self.controller, "name", type(self.controller).__name__)
        elif self.config.control.period > 0:
            # open loop under sampled control: holding inputs here would force this simulator's next sample,
            # so the model comes from a simulator of its own (the law plays no part in an open loop)
            from .analysis.linear import linearize

            a = None if at is None else np.asarray(at)
            if a is not None and a.ndim == 1 and a.size == self.n_state:
                a = a[:self.layout["W"].start]
            return linearize(self.config, at=a, t=t, u=u, outputs=outputs, disturbances=disturbances)
        return _linearize(self, at, t, u, closed=bool(closed), outputs=outputs, disturbances=disturbances,
                          law_name=name)

    def stability_limit(self) -> float:
        """The explicit scheme's stability limit (s), linearised at the configured initial state.

        About 20 dense eigenvalue problems (25 ms on the nominal grid), computed on the first call.
        Constructing an explicit simulator needs only one: it tests ``time.dt`` itself.
        """
        if self._stability_limit is None:
            self._stability_limit = self._core.stability_limit()
        return self._stability_limit

    # ------------------------------------------------------------------ inputs from outside
    def hold(self, inputs: Optional[Sequence[float]], mode: str = "replace") -> None:
        """Hold the inputs (τ1, τ2 in N m, f1, f2 in N) from now on (zero-order hold), until changed.

        ``mode="replace"``: they replace the controller's inputs (the law is not called and its state
        does not move; with ``controller.kind = "none"`` this is open-loop control from outside).
        ``mode="add"``: they are added to the law's inputs (a residual).  ``hold(None)`` releases
        them.  The next step sees the change (nothing cached from earlier steps is reused).  Under
        sampled-data control the actuator limits ``control.tau_max``, ``control.f_max`` apply to the sum.
        """
        if not isinstance(mode, str) or mode not in ("replace", "add"):
            raise ValueError(f"mode = {mode!r} is not valid: expected 'replace' or 'add'")
        if inputs is None:
            self._core.hold(None, mode)
            return
        u = np.asarray(inputs)
        if u.dtype.kind not in "iuf":
            raise ValueError(f"inputs = {inputs!r} is not valid: expected 4 numbers "
                             "(tau1, tau2 in N m, f1, f2 in N)")
        self._core.hold(u.astype(float), mode)

    def release(self) -> None:
        """Stop holding inputs from outside (same as ``hold(None)``)."""
        self._core.hold(None)

    @property
    def held(self) -> Optional[Tuple[Tuple[float, float, float, float], str]]:
        """The inputs held from outside and their mode, or None."""
        return self._core.held

    @property
    def thread_safe(self) -> bool:
        """Whether the law runs without the GIL (built-in and compiled laws; not Python ones)."""
        return self._core.thread_safe

    def measurements(self, y: Optional[np.ndarray] = None, t: Optional[float] = None) -> np.ndarray:
        """The measurement vector (order of :data:`flexarm.MEASUREMENTS`) at state y (default: the
        current state) and time t (default: the current time), as a new array."""
        return self._core.measurements(self._core.state if y is None else _state_vector(y, self.n_state), _time(t))

    def newton_stats(self) -> dict:
        """Counters of the integrator: Newton iterations, Jacobian updates and factorisations, the most
        iterations in one step (adaptive: in one stage), restarts with a fresh Jacobian, accepted and
        rejected steps (the fixed-step schemes accept every step)."""
        return self._core.newton_stats()

    def step_history(self) -> np.ndarray:
        """The adaptive integrator's accepted steps since construction, shape (entries, 2): each step's
        end time and size (s), for every :meth:`history_stride`-th step (every step until 16 384
        entries fill the history; then every other entry is dropped and the stride doubles, so that
        the history covers the whole run in bounded memory). Empty, shape (0, 2), for the fixed-step
        schemes."""
        return np.asarray(self._core.step_history())

    def history_stride(self) -> int:
        """Every how many accepted steps :meth:`step_history` keeps one (1 for short runs)."""
        return int(self._core.history_stride())

    # ------------------------------------------------------------------ time stepping
    def step(self, n: int = 1) -> None:
        """Advance n steps (GIL released; Ctrl-C interrupts); n a whole number, 0 <= n <= 1e11."""
        n = check_step_count(n)
        self._check_accuracy()
        self._core.step(n)

    def run(self, duration: Optional[float] = None,
            progress: Optional[Callable[[float], None]] = None) -> AnyResults:
        """Run to ``time.duration`` (or for ``duration`` more seconds) and return the records.

        ``progress``, if given, is called with the fraction done about 20 times a second.
        A failure raises :class:`flexarm.NumericalInstabilityError`, whose ``partial_results`` holds
        what was recorded up to it.
        """
        if progress is not None and not callable(progress):
            raise TypeError(f"progress = {progress!r} has the wrong type ({type(progress).__name__}): "
                            "expected None or a callable taking the fraction done")
        self._check_accuracy()
        try:
            arrays = self._core.run(duration, progress)
        except NumericalInstabilityError as err:
            if isinstance(err.partial_results, dict):
                err.partial_results = self._results(err.partial_results, wall_time=float("nan"))
            raise
        except BaseException as err:  # Ctrl-C, or an exception of a Python law or of progress
            partial = getattr(err, "partial_results", None)
            if isinstance(partial, dict):
                kept = self._results(partial, wall_time=float("nan"))
                setattr(err, "partial_results", kept)
                _note(err, f"flexarm: the run stopped at t = {self.time:g} s (step {self.steps}); what it "
                           f"recorded is in this exception's partial_results ({len(kept)} records)")
            raise
        wall = arrays.pop("wall_time")
        return self._results(arrays, wall_time=wall)

    def _results(self, arrays: dict, wall_time: float) -> AnyResults:
        arrays = dict(arrays)
        arrays.pop("wall_time", None)
        limit = self._stability_limit
        diag = {"integrator": self.config.time.integrator, "dt": self.config.time.dt, "steps": self.steps,
                "stability_limit": limit, "wall_time": wall_time, "backend": self.backend,
                "tip_moment": getattr(self.config.plant, "tip_moment", None),
                "controller": self.config.controller.kind if self.controller is None
                else getattr(self.controller, "name", None) or type(self.controller).__name__,
                "controller_uses_oracle": self._uses_oracle()}
        diag.update(self.newton_stats())
        if self.config.time.integrator in ERROR_CONTROLLED:
            history = self.step_history()
            diag.update(rtol=self.config.time.rtol, atol=self.config.time.atol,
                        step_history=history, step_history_stride=self.history_stride())
        cls = RESULTS_CLASSES[self.plant_kind]
        grids = {name: np.asarray(self._core.grid(name)) for name in self._core.grid_names}
        out: AnyResults = cls(config=self.config, diagnostics=diag, **grids, **arrays)
        return out

    def _uses_oracle(self) -> bool:
        if self.controller is not None:
            return bool(getattr(self.controller, "uses_oracle", False))
        laws = _core.PLANTS[self.plant_kind]["controllers"]
        return {name: oracle for name, _, oracle in laws}[self.config.controller.kind]

    def __repr__(self) -> str:
        return (f"flexarm.Simulator(t = {self.time:g} s, steps = {self.steps}, n_state = {self.n_state}, "
                f"controller = {self.config.controller.kind!r}, integrator = {self.config.time.integrator!r})")
