"""The NumPy twin of the two-link arm, part 5: recording and the :class:`Simulator` (the interface of
:class:`flexarm.Simulator`), which returns the same :class:`flexarm.results.Results` as the core.
"""
from __future__ import annotations

import contextlib
import math
import time as _time
from typing import Any, Dict, Iterator, List, Optional

import numpy as np

from ...errors import NumericalInstabilityError, check_step_count

from .integrators import (AdaptiveIntegrator, ExplicitIntegrator, TrapezoidalIntegrator, explicit_stability_limit,
                          explicit_stable, finite_difference_jacobian, spectral_radius)
from .model import (BLOWUP_LIMIT, INTEGRATORS, Model, component_names, initial_state, jump_at, jump_sides, payload_at,
                    refuse_break_inside, state_layout, tip_slope, with_payload)
from .plant import build_model, disturbance_power, dissipation, evaluate, inputs, lyapunov, measurements, rhs
from .dop853 import Dop853Integrator
from .radau import RadauIntegrator

ERROR_CONTROLLED = (AdaptiveIntegrator, RadauIntegrator, Dop853Integrator)   # steps of their own, records by dense output
_BY_NAME = {kind.name: kind for kind in ERROR_CONTROLLED}


@contextlib.contextmanager
def _overflow_fails(time: float, step: int) -> Iterator[None]:
    """A float overflow inside a step (Python's OverflowError, NumPy's under np.seterr(over="raise")) is the
    run's failure, as the core reports a state beyond the blow-up limit: a NumericalInstabilityError."""
    try:
        yield
    except (OverflowError, FloatingPointError) as err:
        if isinstance(err, FloatingPointError) and "overflow" not in str(err) and "invalid" not in str(err):
            raise  # (an underflow is no failure of the run)
        what = "became non-finite" if "invalid" in str(err) else "overflowed"
        raise NumericalInstabilityError(f"the state {what} in the step from t = {time:.6g} s (step {step}): "
                                        f"{err}", time=time, step=step, component="overflow",
                                        value=float("inf")) from None


# =====================================================================================================
# Recording (docs/model.md §7; flexarm.results)
# =====================================================================================================
class _Recorder:
    """Preallocated record rows of one run."""

    def __init__(self, model: Model, rows: int) -> None:
        K = model.K
        self.model = model
        self.n = 0
        self.t = np.zeros(rows)
        self.theta = np.zeros((rows, 2))
        self.dtheta = np.zeros((rows, 2))
        self.u1 = np.zeros((rows, model.N1 + 1))
        self.u2 = np.zeros((rows, model.N2 + 1))
        self.tip = np.zeros((rows, 2))
        self.tip_velocity = np.zeros((rows, 2))
        self.tau = np.zeros((rows, 2))
        self.f = np.zeros((rows, 2))
        self.a = np.zeros(rows)
        self.a_hat = np.zeros(rows)
        self.W = np.zeros((rows, K))
        self.b = np.zeros((rows, 2))
        self.V = np.zeros(rows)
        self.dissipation = np.zeros(rows)
        self.disturbance_power = np.zeros(rows)
        self.root_moment = np.zeros((rows, 2))
        self.tip_moment = np.zeros((rows, 2))
        self.tip_rotation_rate = np.zeros((rows, 2))

    def record(self, y: np.ndarray, time: float) -> None:
        m, i = self.model, self.n
        st, sig, kin, inp = evaluate(m, y)
        self.t[i] = time
        self.theta[i] = (st.theta1, st.theta2)
        self.dtheta[i] = (st.dtheta1, st.dtheta2)
        self.u1[i, 1:] = st.u1
        self.u2[i, 1:] = st.u2
        self.tip[i] = (st.u1[-1], st.u2[-1])
        self.tip_velocity[i] = (kin.z1E_dot, kin.z2E_dot)
        self.tau[i] = (inp.tau1, inp.tau2)
        self.f[i] = (inp.f1, inp.f2)
        self.a[i] = kin.a
        self.a_hat[i] = inp.a_hat
        self.W[i] = st.W
        c2 = math.cos(st.theta2)
        self.b[i] = (c2 * st.I1, c2 * st.I2)                       # (18), (19)
        self.V[i] = lyapunov(m, y)
        self.dissipation[i] = dissipation(m, y)
        self.disturbance_power[i] = disturbance_power(m, y, time)
        self.root_moment[i] = (m.EI1 * sig.u1pp_0, m.EI2 * sig.u2pp_0)   # EI (u'' + kv u_t'')(0)
        self.tip_moment[i] = (m.EI1 * sig.u1pp_L, m.EI2 * sig.u2pp_L)     # EI (u'' + kv u_t'')(L)
        rates = (st.dpsi1, st.dpsi2) if m.rotary else (None, None)    # the tip slopes' rates, from the rates' ghosts
        self.tip_rotation_rate[i] = (st.dtheta1 + tip_slope(st.v1, m.h1, rates[0]),
                                     st.dtheta1 + st.dtheta2 + tip_slope(st.v2, m.h2, rates[1]))
        self.n = i + 1

    def results(self, config: Any, diagnostics: Dict[str, Any]):
        from flexarm.results import Results

        n = self.n
        arrays = dict(
            t=self.t[:n], theta=self.theta[:n], dtheta=self.dtheta[:n], u1=self.u1[:n], u2=self.u2[:n],
            tip=self.tip[:n], tip_velocity=self.tip_velocity[:n], tau=self.tau[:n], f=self.f[:n],
            a=self.a[:n], a_hat=self.a_hat[:n], W=self.W[:n], b=self.b[:n], V=self.V[:n],
            dissipation=self.dissipation[:n], disturbance_power=self.disturbance_power[:n],
            root_moment=self.root_moment[:n], tip_moment=self.tip_moment[:n],
            tip_rotation_rate=self.tip_rotation_rate[:n])
        kept = getattr(config, "recorded", tuple(arrays))  # time.record (the twin records every field)
        return Results(x1=self.model.x1.copy(), x2=self.model.x2.copy(), config=config, diagnostics=diagnostics,
                       **{k: v for k, v in arrays.items() if k in kept})


# =====================================================================================================
# Simulator (the interface of flexarm.Simulator)
# =====================================================================================================
class Simulator:
    """NumPy twin of the compiled simulator: same interface, same discrete equations.

    ``Simulator(config, check_stability=True)``; with the explicit integrator an unstable ``time.dt``
    (:func:`explicit_stable` at the linearisation at the initial state) raises ``ValueError``, which
    states the stability limit, unless ``check_stability=False``.
    """

    def __init__(self, config: Any, check_stability: bool = True) -> None:
        ctl = getattr(config, "control", None)
        if (ctl is not None and (ctl.period > 0 or ctl.tau_max != math.inf or ctl.f_max != math.inf)) or \
                getattr(config.target, "profile", "step") != "step":
            raise ValueError("the NumPy reference implements the paper's continuous-time law with a "
                             "step reference only: control.period = 0, no saturation limits, "
                             "target.profile = 'step' (use flexarm.Simulator for sampled-data control)")
        self._config = config
        self._model = build_model(config)
        self._payload_models: Dict[float, Model] = {self._model.mt: self._model}
        self._layout = state_layout(self._model)
        self._names = component_names(self._model)
        tcfg = config.time
        if tcfg.integrator not in INTEGRATORS:
            raise ValueError(f"time.integrator: expected one of {INTEGRATORS}, got {tcfg.integrator!r}")
        self._dt = float(tcfg.dt)
        if not (self._dt > 0.0 and math.isfinite(self._dt)):
            raise ValueError(f"time.dt: expected a positive finite step (s), got {tcfg.dt!r}")
        stride = getattr(config, "record_stride", None)
        if stride is None:
            stride = round(float(tcfg.record_every) / self._dt)
        self._stride = max(1, int(stride))
        self._y0 = initial_state(self._model)
        self._y = self._y0.copy()
        self._time = 0.0
        self._steps = 0
        self._t_ref, self._steps_ref = 0.0, 0      # time = t_ref + (steps - steps_ref) dt
        self._fresh = True                         # no step since construction or set_state: run records it
        self._rec_origin = 0                       # the step count of the last new start: records every stride from it
        self._limit: Optional[float] = None
        self._J0: Optional[np.ndarray] = None
        self._onsets: List[float] = []
        if tcfg.integrator == "explicit":
            self._integrator: Any = ExplicitIntegrator(self._model, self._dt)
            # the step itself is tested (one eigenvalue problem); the limit only words the error
            if check_stability and not all(explicit_stable(m, self._jacobian_of(m), self._dt)
                                           for m in self._payload_variants()):
                limit = self.stability_limit()
                if self._dt > limit:
                    raise ValueError(
                        f"time.dt = {self._dt:g} s exceeds the stability limit {limit:.6g} s of the "
                        f"explicit scheme (linearisation at the initial state); hint: use "
                        f"time.dt <= {limit:.6g} s or time.integrator = 'trapezoidal'")
                radius = spectral_radius(self._model, self._initial_jacobian(), self._dt)
                raise ValueError(
                    f"time.dt = {self._dt:g} s is unstable for the explicit scheme (spectral radius "
                    f"{radius:.6g} of its one-step amplification matrix) although dt = {limit:.6g} s "
                    f"is stable (linearisation at the initial state); hint: use another time.dt or "
                    f"time.integrator = 'trapezoidal'")
        elif tcfg.integrator in _BY_NAME:
            kind = _BY_NAME[tcfg.integrator]
            self._integrator = kind(self._model, self._dt, float(tcfg.rtol), float(tcfg.atol),
                                    float(tcfg.max_step), self._block_tolerances(tcfg.rtol_blocks, float(tcfg.rtol)),
                                    self._block_tolerances(tcfg.atol_blocks, float(tcfg.atol)))
            self._onsets = sorted(t for c in self._model.disturbance.values() for t in c.breaks())
        else:
            self._integrator = TrapezoidalIntegrator(self._model, self._dt, float(tcfg.newton_tol),
                                                     scaled=tcfg.newton == "scaled")

    def _block_tolerances(self, table: Any, rest: float) -> Optional[np.ndarray]:
        """A per-component tolerance from a table of state blocks (None for an empty table), as the core's
        Simulator::block_tolerances: a block inside another named one takes its own. (The configuration
        has checked the names against the plant's blocks.)"""
        if not table:
            return None
        out = np.full(self._model.n_state, rest)
        size_set = np.full(self._model.n_state, np.iinfo(np.int64).max)
        for name, value in sorted(table.items()):
            sl = self._layout[name]
            idx = np.arange(sl.start, sl.stop)
            take = idx[(sl.stop - sl.start) <= size_set[idx]]
            out[take] = float(value)
            size_set[take] = sl.stop - sl.start
        return out

    # ------------------------------------------------------------------ properties
    @property
    def config(self) -> Any:
        return self._config

    @property
    def model(self) -> Model:
        return self._model

    @property
    def n_state(self) -> int:
        return self._model.n_state

    @property
    def layout(self) -> Dict[str, slice]:
        return dict(self._layout)

    @property
    def component_names(self) -> List[str]:
        return list(self._names)

    @property
    def time(self) -> float:
        return self._time

    @property
    def steps(self) -> int:
        return self._steps

    @property
    def state(self) -> np.ndarray:
        """The whole state vector (a view: writing to it changes the simulation)."""
        return self._y

    @property
    def theta(self) -> np.ndarray:
        return self._y[self._layout["theta"]]

    @property
    def dtheta(self) -> np.ndarray:
        return self._y[self._layout["dtheta"]]

    @property
    def u1(self) -> np.ndarray:
        return self._y[self._layout["u1"]]

    @property
    def u2(self) -> np.ndarray:
        return self._y[self._layout["u2"]]

    @property
    def v1(self) -> np.ndarray:
        return self._y[self._layout["v1"]]

    @property
    def v2(self) -> np.ndarray:
        return self._y[self._layout["v2"]]

    @property
    def I(self) -> np.ndarray:  # noqa: E743 - the paper's symbol
        return self._y[self._layout["I"]]

    @property
    def W(self) -> np.ndarray:
        return self._y[self._layout["W"]]

    # ------------------------------------------------------------------ state and evaluation
    def _check_vector(self, y: Any, what: str) -> np.ndarray:
        y = np.asarray(y, dtype=float)
        if y.shape != (self.n_state,):
            raise ValueError(f"{what}: expected a state vector of shape ({self.n_state},), got {y.shape}")
        return y

    def set_state(self, y: Any, time: Optional[float] = None) -> None:
        """Overwrite the state (copied into the simulator's buffer) and optionally the time."""
        y = self._check_vector(y, "set_state")
        dt = self._config.time.dt
        if time is not None and not abs(float(time)) <= 1e11 * dt:
            raise ValueError(f"time = {float(time)!r} is out of range: expected |time| <= 1e11 time.dt = {1e11 * dt!r} s "
                             f"(beyond it a step of dt = {dt!r} s no longer advances the clock in floating point)")
        self._y[:] = y
        if time is not None:
            self._time = float(time)
        self._t_ref, self._steps_ref = self._time, self._steps
        self._integrator.invalidate()
        self._fresh = True
        self._rec_origin = self._steps

    def rhs(self, y: Any, t: Optional[float] = None) -> np.ndarray:
        """ẏ = F(t, y) (a new array; t, default the current time, matters for the disturbances)."""
        return rhs(self._model, self._check_vector(y, "rhs"), self._time if t is None else float(t))

    def inputs(self, y: Any, t: Optional[float] = None) -> Dict[str, float]:
        """dict(tau1, tau2, f1, f2, a, a_hat, z1E_dot, z2E_dot) at a state."""
        return inputs(self._model, self._check_vector(y, "inputs"))

    def measurements(self, y: Any = None, t: Optional[float] = None) -> np.ndarray:
        """The measurement vector (order of :data:`MEASUREMENTS`) at a state (default: the current one)."""
        return measurements(self._model, self._y if y is None else self._check_vector(y, "y"))

    def lyapunov(self, y: Any, t: Optional[float] = None) -> float:
        """The Lyapunov function V (J) at a state."""
        return lyapunov(self._model, self._check_vector(y, "lyapunov"))

    def jacobian(self, y: Any, t: Optional[float] = None) -> np.ndarray:
        """Dense finite-difference Jacobian dF/dy at a state."""
        y = self._check_vector(y, "jacobian")
        when = self._time if t is None else float(t)
        return finite_difference_jacobian(lambda v: rhs(self._model, v, when), y)

    def stability_limit(self) -> float:
        """Largest stable dt (s) of the explicit scheme, linearised at the initial state (cached); the
        smallest over every payload of plant.mt_schedule."""
        if self._limit is None:
            self._limit = min(explicit_stability_limit(m, self._jacobian_of(m)) for m in self._payload_variants())
        return self._limit

    def _payload_variants(self) -> List[Model]:
        """The model with each payload the run carries (plant.mt first)."""
        return [with_payload(self._model, mt)
                for mt in (self._model.mt, *(v for _, v in self._model.mt_schedule))]

    def _jacobian_of(self, model: Model) -> np.ndarray:
        if model is self._model:
            return self._initial_jacobian()
        return finite_difference_jacobian(lambda v: rhs(model, v), self._y0)

    def _initial_jacobian(self) -> np.ndarray:
        if self._J0 is None:
            self._J0 = finite_difference_jacobian(lambda v: rhs(self._model, v), self._y0)
        return self._J0

    # ------------------------------------------------------------------ time stepping
    def _check_blowup(self) -> None:
        self._check_blowup_at(self._time, self._steps)

    def _check_blowup_at(self, time: float, step: int) -> None:
        y = self._y
        if np.abs(y).max() <= BLOWUP_LIMIT:        # False also for nan
            return
        bad = ~(np.abs(y) <= BLOWUP_LIMIT)
        i = int(np.argmax(bad))
        value = float(y[i])
        what = "became non-finite" if not math.isfinite(value) else f"exceeded {BLOWUP_LIMIT:g} in magnitude"
        raise NumericalInstabilityError(
            f"state {what} at t = {time:.6g} s (step {step}): "
            f"component {self._names[i]} = {value:g}",
            time=time, step=step, component=self._names[i], value=value)

    def _model_at(self, t: float) -> Model:
        """The model with the payload in effect at t (plant.mt_schedule), cached per mass."""
        mt = payload_at(self._model, t)
        if mt not in self._payload_models:
            self._payload_models[mt] = with_payload(self._model, mt)
        return self._payload_models[mt]

    def _advance(self) -> None:
        refuse_break_inside(self._model, self._time, self._dt)
        if self._model.mt_schedule:  # the payload of this step's interval: changes fall on step boundaries
            m = self._model_at(self._time + 0.5 * self._dt)
            if m is not self._integrator.model:
                self._integrator.model = m
                self._integrator.invalidate()
        with jump_sides(self._time, self._time + self._dt, self._dt), _overflow_fails(self._time, self._steps):
            self._integrator.step(self._y, self._time, self._steps)
        if jump_at(self._model, self._time + self._dt, self._dt):
            self._integrator.invalidate_rhs()  # F at the end was a jump's left limit: the next start is its right
        self._steps += 1
        self._time = self._t_ref + (self._steps - self._steps_ref) * self._dt
        self._check_blowup()

    def step(self, n: int = 1) -> None:
        """Advance n steps (no recording); n a whole number, 0 <= n <= 1e11."""
        n = check_step_count(n)
        if n > 0:
            self._fresh = False
            self._check_blowup()
        if isinstance(self._integrator, ERROR_CONTROLLED):
            self._adaptive_span(n, None)
            return
        for _ in range(n):
            self._advance()

    def _adaptive_span(self, n_steps: int, rec: Optional["_Recorder"]) -> None:
        """Advance n_steps grid steps adaptively (as the core's Simulator::advance_adaptive): segments
        end at payload changes and the end of the call, and steps also stop at disturbance onsets; the
        records at the grid times a step passes come from the dense output."""
        integ = self._integrator
        dt, stride = self._dt, self._stride
        origin = self._t_ref - self._steps_ref * dt          # time = origin + steps dt
        end = self._steps + n_steps
        passed = self._steps
        try:
            while self._steps < end:
                stop = end
                for tc, _ in self._model.mt_schedule:
                    k = int(math.ceil((tc - origin) / dt - 1e-9))
                    if self._steps < k < stop:
                        stop = k
                model = self._model_at(self._time + 0.5 * dt)
                integ.model = model
                passed = self._steps
                ta, tb = self._time, origin + stop * dt

                def on_step(t0: float, t1: float) -> bool:
                    nonlocal passed
                    k1 = min(stop - 1, int(math.floor((t1 - origin) / dt + 1e-9)))
                    self._check_blowup_at(t1, max(passed, k1))
                    if rec is not None:
                        o = self._rec_origin
                        for k in range(o + ((passed - o) // stride + 1) * stride, k1 + 1, stride):
                            rec.model = model
                            rec.record(integ.interpolate(origin + k * dt), origin + k * dt)
                    passed = max(passed, k1)
                    return True

                with _overflow_fails(ta, passed):
                    for to in self._onsets:
                        if ta + 1e-12 < to < tb - 1e-12:
                            integ.advance(self._y, ta, to, on_step)
                            ta = to
                    integ.advance(self._y, ta, tb, on_step)
                self._steps = stop
                self._time = origin + stop * dt
                self._check_blowup()
                if rec is not None and (self._steps - self._rec_origin) % stride == 0:
                    rec.model = self._model_at(self._time)
                    rec.record(self._y, self._time)
        except NumericalInstabilityError:
            # the state is the last accepted step's: the time follows it
            self._steps = passed
            self._time = integ.t
            self._t_ref, self._steps_ref = self._time, self._steps
            raise

    def _diagnostics(self, wall_time: float) -> Dict[str, Any]:
        integ = self._integrator
        counted = {"rhs_evaluations": integ.rhs_evaluations} if hasattr(integ, "rhs_evaluations") else {}
        return dict(**counted, integrator=integ.name, dt=self._dt, steps=self._steps,
                    stability_limit=self._limit,       # computed on request (or for a refusal)
                    newton_iterations=integ.newton_iterations,
                    jacobian_updates=integ.jacobian_updates,
                    max_newton_iterations=integ.max_newton_iterations,
                    accepted_steps=getattr(integ, "accepted", self._steps),
                    rejected_steps=getattr(integ, "rejected", 0),
                    wall_time=wall_time, backend="numpy")

    def run(self, duration: Optional[float] = None):
        """Run to ``config.time.duration`` (or ``duration`` more seconds) and return the Results.

        A row is recorded at the start of a run after construction or ``set_state`` (no step since), and
        every record stride of steps from that start.  Newton statistics are totals
        since construction.
        """
        if duration is None:               # up to the configured duration
            duration = max(0.0, float(self._config.time.duration) - self._time)
        if not (duration >= 0.0 and math.isfinite(duration)):
            raise ValueError(f"duration = {duration!r} is out of range: expected a finite number >= 0 s")
        n_steps = int(math.ceil(float(duration) / self._dt - 1e-9))   # as the core: ceil(d/dt - 1e-9)
        s0, stride = self._steps, self._stride
        o = self._rec_origin
        rows = (1 if self._fresh else 0) + (s0 + n_steps - o) // stride - (s0 - o) // stride
        rec = _Recorder(self._model, rows)
        start = _time.perf_counter()
        self._check_blowup()               # a state written from outside is reported as itself
        if self._fresh:
            rec.model = self._model_at(self._time)
            rec.record(self._y, self._time)
            self._fresh = False
        try:
            if isinstance(self._integrator, ERROR_CONTROLLED):
                self._adaptive_span(n_steps, rec)
            for _ in range(0 if isinstance(self._integrator, ERROR_CONTROLLED) else n_steps):
                self._advance()
                if (self._steps - o) % stride == 0:
                    rec.model = self._model_at(self._time)  # a record shows the payload from its time on
                    rec.record(self._y, self._time)
        except NumericalInstabilityError as err:
            err.partial_results = rec.results(self._config,
                                              self._diagnostics(_time.perf_counter() - start))
            raise
        wall = _time.perf_counter() - start
        return rec.results(self._config, self._diagnostics(wall))

    def __repr__(self) -> str:
        return (f"Simulator(backend='numpy', integrator={self._integrator.name!r}, "
                f"n_state={self.n_state}, t={self._time:g} s, steps={self._steps})")
