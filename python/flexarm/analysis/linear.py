"""Linear models of a plant for control design: state space at an operating point, frequency responses,
and python-control / SciPy objects (docs/linear.md).

:func:`linearize` (or :meth:`flexarm.Simulator.linearize`) returns a :class:`LinearModel`
``ẋ = A (x - x0) + B (u - u0)``, ``y = y0 + C (x - x0) + D (u - u0)``.  Open loop (the default): the
plant's states, from its inputs (τ1, τ2, f1, f2 for the two-link arm; τ, f for the single link) and its
disturbance channels (``d_tau1``, …, ``d_q2``: the configured shapes, unit amplitude) to its
measurements (θ, e, the tip deflections and velocities, the boundary curvatures and shears, by the names
the laws read) and any state components named in ``outputs``.  Closed (``law=`` a built-in law, or
``Simulator.linearize(closed=True)`` with the simulator's own law, Python and compiled laws included):
the law's states join the plant's and the inputs add to the law's, as the environment's residual mode
adds them; the eigenvalues of that A are :func:`flexarm.analysis.modes`'.

A, B, C and the disturbance columns are the core's exact Jacobians (``Simulator.linear_parts``): each
plant differentiates its right-hand side and its measurements analytically (its tangents), each built-in
law its own outputs; a Python or compiled law, which has no tangent, is differentiated by Richardson-
extrapolated central differences of that law alone, with a step of 2⁻¹⁰ of the signals' size (an error
of about 1e-12 relative for a law that varies on the scale of its signals, more for one that varies on a
much finer scale).  The integrators' Newton matrices keep coloured forward differences (docs/model.md
§6).

``LinearModel.to_control()`` gives a ``control.StateSpace`` with the signal names (python-control, the
optional ``control`` extra), ``.to_scipy()`` a ``scipy.signal.StateSpace``; ``.frequency_response(omega)``
the complex response by output, input and frequency (a sparse LU of ``jωI - A`` per frequency: A is
sparse, its band plus a border of joint and boundary rows; an ``xarray.DataArray`` with
``xarray=True``); ``.select(inputs, outputs)`` a sub-model; ``.remove_states(names)`` the model
without some states (e.g. the joints of a locked arm); ``.poles()`` the eigenvalues of A.
"""
from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field
from typing import Any, Dict, Optional, Sequence, Tuple, Union

import numpy as np

from ..accuracy import arrived
from ..config import Config

__all__ = ["LinearModel", "linearize"]

Names = Union[str, Sequence[str], None]


def _names(value: Names) -> Optional[Tuple[str, ...]]:
    if value is None:
        return None
    if isinstance(value, str):
        return (value,)
    try:
        return tuple(value)
    except TypeError:
        raise TypeError(f"{value!r} has the wrong type ({type(value).__name__}): expected a name or a list of "
                        "names") from None


def _check_names(names: Tuple[str, ...], what: str) -> None:
    """Names are strings, each at most once, at least one."""
    if not names:
        raise ValueError(f"no {what} given: expected at least one name")
    for n in names:
        if not isinstance(n, str):
            raise TypeError(f"{what} {n!r} has the wrong type ({type(n).__name__}): expected a name (string)")
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise ValueError(f"{what} {', '.join(map(repr, twice))} given twice: expected each name once")


@dataclass(frozen=True)
class LinearModel:
    """``ẋ = A (x - x0) + B (u - u0)``, ``y = y0 + C (x - x0) + D (u - u0)`` about the operating point
    (``x0``, ``u0``, time ``t0``), with the names and units of the states, inputs and outputs.

    ``plant`` is the plant's kind, ``law`` the law the loop is closed with (None: open loop).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    x0: np.ndarray
    u0: np.ndarray
    y0: np.ndarray
    t0: float
    states: Tuple[str, ...]
    inputs: Tuple[str, ...]
    outputs: Tuple[str, ...]
    input_units: Tuple[str, ...]
    output_units: Tuple[str, ...]
    plant: str
    law: Optional[str] = None
    info: Dict[str, Any] = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        for name in ("A", "B", "C", "D", "x0", "u0", "y0"):  # read-only copies: the model is a value
            a = np.array(getattr(self, name), dtype=float)
            a.setflags(write=False)
            object.__setattr__(self, name, a)

    def __repr__(self) -> str:
        loop = f"closed with {self.law!r}" if self.law else "open loop"
        return (f"LinearModel({self.plant}, {loop}: {len(self.states)} states, inputs {', '.join(self.inputs)}; "
                f"{len(self.outputs)} outputs)")

    # ------------------------------------------------------------------------------ sub-models
    @staticmethod
    def _index(names: Names, have: Tuple[str, ...], what: str) -> np.ndarray:
        wanted = _names(names)
        if wanted is None:
            return np.arange(len(have))
        _check_names(wanted, what)
        missing = [n for n in wanted if n not in have]
        if missing:
            raise ValueError(f"{what} {', '.join(map(repr, missing))} not in this model: expected some of "
                             f"{', '.join(have)}")
        return np.array([have.index(n) for n in wanted], dtype=int)

    def select(self, inputs: Names = None, outputs: Names = None) -> "LinearModel":
        """The model from the named ``inputs`` to the named ``outputs`` (default: all of each)."""
        i = self._index(inputs, self.inputs, "input")
        o = self._index(outputs, self.outputs, "output")
        return LinearModel(A=self.A, B=self.B[:, i], C=self.C[o, :], D=self.D[np.ix_(o, i)], x0=self.x0,
                           u0=self.u0[i], y0=self.y0[o], t0=self.t0, states=self.states,
                           inputs=tuple(self.inputs[k] for k in i), outputs=tuple(self.outputs[k] for k in o),
                           input_units=tuple(self.input_units[k] for k in i),
                           output_units=tuple(self.output_units[k] for k in o), plant=self.plant, law=self.law,
                           info=dict(self.info))

    def remove_states(self, names: Names) -> "LinearModel":
        """The model without the named states (their rows and columns removed: held at the operating
        point).  E.g. the joint angles and rates of an arm whose joints are locked (a huge hub inertia:
        ``plant.Jh``, ``plant.Jm1``, …), whose remaining modes are then the clamped links'."""
        if names is None:
            raise TypeError("remove_states(names): give the states to remove (names of LinearModel.states)")
        drop = self._index(names, self.states, "state")
        keep = np.setdiff1d(np.arange(len(self.states)), drop)
        return LinearModel(A=self.A[np.ix_(keep, keep)], B=self.B[keep, :], C=self.C[:, keep], D=self.D,
                           x0=self.x0[keep], u0=self.u0, y0=self.y0, t0=self.t0,
                           states=tuple(self.states[k] for k in keep), inputs=self.inputs, outputs=self.outputs,
                           input_units=self.input_units, output_units=self.output_units, plant=self.plant,
                           law=self.law, info=dict(self.info))

    # ------------------------------------------------------------------------------ analysis
    def poles(self) -> np.ndarray:
        """The eigenvalues of A (1/s), sorted by |Im| then Re."""
        lam = np.linalg.eigvals(self.A)
        return lam[np.lexsort((lam.real, np.abs(lam.imag)))]

    def frequency_response(self, omega: Any, inputs: Names = None, outputs: Names = None,
                           xarray: bool = False) -> Any:
        """H(jω) = C (jω I - A)⁻¹ B + D at the angular frequencies ``omega`` (rad/s): complex, shape
        (outputs, inputs, frequencies); with ``xarray=True`` an ``xarray.DataArray`` on the dimensions
        ``output``, ``input``, ``omega`` (rad/s) with the units of each channel in its attrs.

        One sparse LU of jωI - A per frequency (``scipy.sparse.linalg.splu``): about 0.6 ms at 470
        states (dx = 0.006).  At a pole of A (ω = 0 with a free joint) the response is infinite: a ``LinAlgError``.
        """
        from scipy import sparse
        from scipy.sparse.linalg import splu

        w = np.atleast_1d(np.asarray(omega, dtype=float))
        if w.ndim != 1 or w.size == 0 or not np.all(np.isfinite(w)):
            raise ValueError(f"omega = {omega!r} is not valid: expected finite angular frequencies (rad/s), "
                             "a number or a 1-d array")
        sub = self.select(inputs, outputs)
        n = sub.A.shape[0]
        # jωI - A in compressed columns on the pattern of A plus the diagonal (always stored, whatever the
        # values): per frequency only the diagonal's values change, then one LU (COLAMD ordering)
        pattern = sparse.csc_matrix((sub.A != 0) | np.eye(n, dtype=bool))
        pattern.sort_indices()
        cols = np.repeat(np.arange(n), np.diff(pattern.indptr))
        rows = pattern.indices
        base = -sub.A[rows, cols].astype(complex)
        diag = np.flatnonzero(rows == cols)
        M = sparse.csc_matrix((base.copy(), rows, pattern.indptr), shape=(n, n))
        B = sub.B.astype(complex)
        H = np.empty((len(sub.outputs), len(sub.inputs), w.size), dtype=complex)
        for k, wk in enumerate(w):
            M.data[:] = base
            M.data[diag] += 1j * wk
            try:
                X = splu(M, permc_spec="COLAMD").solve(B) if n else np.zeros((0, B.shape[1]), dtype=complex)
            except RuntimeError as err:  # "Factor is exactly singular"
                raise np.linalg.LinAlgError(f"jωI - A is singular at omega = {wk:g} rad/s (a pole of the "
                                            "model on the imaginary axis, e.g. a free joint at ω = 0)") from err
            if not np.all(np.isfinite(X)):
                raise np.linalg.LinAlgError(f"jωI - A is numerically singular at omega = {wk:g} rad/s (a pole of "
                                            "the model at or near the imaginary axis, e.g. a free joint near ω = 0)")
            H[:, :, k] = sub.C @ X + sub.D
        if not xarray:
            return H
        try:
            import xarray as xr
        except ImportError as err:  # pragma: no cover - depends on the environment
            raise ImportError("frequency_response(xarray=True) needs xarray: pip install xarray") from err
        return xr.DataArray(H, dims=("output", "input", "omega"),
                            coords={"output": list(sub.outputs), "input": list(sub.inputs), "omega": w},
                            name="H", attrs={"long_name": "frequency response C (jω I - A)⁻¹ B + D",
                                             "output_units": list(sub.output_units),
                                             "input_units": list(sub.input_units), "omega_units": "rad/s",
                                             "plant": self.plant, "law": self.law or "open loop"})

    def dc_gain(self, inputs: Names = None, outputs: Names = None) -> np.ndarray:
        """-C A⁻¹ B + D, shape (outputs, inputs) (a ``LinAlgError`` when A is singular, as with a free
        joint's rigid-body mode: see :meth:`remove_states`)."""
        sub = self.select(inputs, outputs)
        return -sub.C @ np.linalg.solve(sub.A, sub.B) + sub.D

    # ------------------------------------------------------------------------------ conversions
    def to_scipy(self) -> Any:
        """A ``scipy.signal.StateSpace`` (A, B, C, D; the names stay here)."""
        from scipy import signal

        return signal.StateSpace(self.A, self.B, self.C, self.D)

    def to_control(self) -> Any:
        """A ``control.StateSpace`` with the state, input and output names (needs python-control: ``pip
        install control``, or flexarm's ``control`` extra)."""
        try:
            import control
        except ImportError as err:
            raise ImportError("LinearModel.to_control needs python-control: pip install control "
                              "(or pip install '.[control]' in the source tree)") from err
        return control.ss(self.A, self.B, self.C, self.D, states=list(self.states), inputs=list(self.inputs),
                          outputs=list(self.outputs), name=f"flexarm_{self.plant}")


# ===================================================================================================
def _linearize(sim: Any, at: Optional[np.ndarray], t: Optional[float], u: Optional[Sequence[float]],
               closed: bool, outputs: Names, disturbances: bool, law_name: Optional[str]) -> LinearModel:
    from .. import _core
    from ..plants import get_plant

    config = sim.config
    kind = config.plant.kind
    schema = _core.PLANTS[kind]
    n = sim.n_state if closed else sim.layout["W"].start  # the plant's states, then the law's
    n_plant = sim.layout["W"].start
    if at is None:
        x0 = np.array(sim.state, dtype=float)  # the law's state as it is (a new simulator: its initial one)
        x0[:n_plant] = 0.0
        x0[sim.layout["theta"]] = get_plant(kind).targets(config)
    else:
        x0 = _real_array("at", at)
        sizes = sorted({sim.n_state, n_plant})
        if x0.ndim != 1 or x0.size not in sizes:
            raise ValueError(f"at has shape {x0.shape}: expected a state of "
                             f"{' or '.join(map(str, sizes))} entries (the plant's {n_plant}"
                             + (f", or with the law's {sim.n_state - n_plant}" if sim.n_state != n_plant else "")
                             + ")")
        if x0.size != sim.n_state:
            x0 = np.concatenate([x0, np.array(sim.state, dtype=float)[sim.layout["W"]]])
        if not np.all(np.isfinite(x0)):
            raise ValueError("at holds non-finite values: expected a finite state")
    if t is None:
        t = arrived(config)
    if isinstance(t, bool) or not isinstance(t, numbers.Real) or not math.isfinite(float(t)):
        raise ValueError(f"t = {t!r} is not valid: expected a finite time (s)")
    t = float(t)
    if not isinstance(disturbances, (bool, np.bool_)):
        raise TypeError(f"disturbances = {disturbances!r} has the wrong type: expected True or False")
    inputs = tuple(i[0] for i in schema["inputs"])
    units = tuple(i[1] for i in schema["inputs"])
    u0 = np.zeros(len(inputs)) if u is None else _real_array("u", u)
    if u0.shape != (len(inputs),) or not np.all(np.isfinite(u0)):
        raise ValueError(f"u = {u!r} is not valid: expected {len(inputs)} finite numbers "
                         f"({', '.join(f'{a} ({b})' for a, b in zip(inputs, units))})")
    mode = "add" if closed else "replace"
    published = [m for m in schema["measurements"] if not m[3]]  # a real plant has no oracle
    keep = np.array([k for k, m in enumerate(schema["measurements"]) if not m[3]], dtype=int)
    states = tuple(sim._core.component_name(i) for i in range(sim.n_state))

    # outputs: measurement names and state components
    wanted = _names(outputs)
    meas_names = tuple(m[0] for m in published)
    if wanted is None:
        wanted = meas_names
    _check_names(wanted, "outputs")
    oracle = [o for o in wanted if o in [m[0] for m in schema["measurements"] if m[3]]]
    if oracle:
        raise ValueError(f"outputs {', '.join(map(repr, oracle))}: an oracle (the true uncertain function), not a "
                         f"measurement a real plant has; expected measurements ({', '.join(meas_names)}) or state "
                         "components")
    bad = [o for o in wanted if o not in meas_names and o not in states[:n]]
    if bad:
        raise ValueError(f"outputs {', '.join(map(repr, bad))} not known for plant.kind = {kind!r}: expected "
                         f"measurements ({', '.join(meas_names)}) or state components ({states[0]}, …, "
                         f"{states[n - 1]}: Simulator.layout)")

    saved = sim.held
    try:
        sim.hold(u0, mode)
        with np.errstate(over="ignore", invalid="ignore"):  # an overflow is reported below, by name
            parts = sim._core.linear_parts(x0, t)
            y_meas = np.asarray(sim.measurements(x0, t), dtype=float)[keep]
        A = parts["A"][:n, :n]
        B = parts["B"][:n]
        Cm = parts["C"][keep][:, :n]
        for name, M in (("A", A), ("B", B), ("C", Cm), ("y0", y_meas)):
            if not np.all(np.isfinite(M)):
                raise ValueError(f"{name} has non-finite entries at this operating point (at, t, u): the "
                                 "right-hand side overflows there; expected an operating point of moderate size")
    finally:
        if saved is None:
            sim.release()
        else:
            sim.hold(saved[0], saved[1])
    channels = schema["channels"] if disturbances else ()
    if channels:
        B = np.hstack([B, parts["Bd"][:n]])
    in_names = inputs + tuple(f"d_{c[0]}" for c in channels)
    in_units = units + tuple(c[1] for c in channels)
    u0_all = np.concatenate([u0, np.zeros(len(channels))])

    out_units_of = {m[0]: m[1] for m in published}
    C = np.zeros((len(wanted), n))
    y0 = np.zeros(len(wanted))
    out_units = []
    for r, name in enumerate(wanted):
        if name in meas_names:
            k = meas_names.index(name)
            C[r] = Cm[k]
            y0[r] = y_meas[k]
            out_units.append(out_units_of[name])
        else:
            k = states.index(name)
            C[r, k] = 1.0
            y0[r] = x0[k]
            out_units.append(_state_unit(sim, k))
    return LinearModel(A=A, B=B, C=C, D=np.zeros((len(wanted), len(in_names))), x0=x0[:n].copy(), u0=u0_all,
                       y0=y0, t0=t, states=states[:n], inputs=in_names, outputs=tuple(wanted),
                       input_units=in_units, output_units=tuple(out_units), plant=kind,
                       law=law_name if closed else None,
                       info={"method": "the core's analytic tangents (Simulator.linear_parts)"})


def _real_array(name: str, value: Any) -> np.ndarray:
    a = np.asarray(value)
    if a.dtype.kind not in "iuf":
        raise ValueError(f"{name} = {value!r} is not valid: expected real numbers, got dtype {a.dtype}")
    return np.array(a, dtype=float)


def _state_unit(sim: Any, k: int) -> str:
    """The unit of state entry k: that of the smallest block of the plant's ``block_units`` holding it."""
    from ..plants import get_plant

    best, unit = None, "-"
    for name, u in get_plant(sim.plant_kind).block_units.items():
        s = sim.layout.get(name)
        if s is not None and s.start <= k < s.stop and (best is None or s.stop - s.start < best):
            best, unit = s.stop - s.start, u
    return unit


def linearize(config: Config, at: Optional[np.ndarray] = None, t: Optional[float] = None,
              u: Optional[Sequence[float]] = None, law: Optional[str] = None, outputs: Names = None,
              disturbances: bool = True) -> LinearModel:
    """The linear model of ``config``'s plant at an operating point (see the module docstring).

    ``at``: the state (the plant's, or the whole simulator state with the law's; default: at rest at
    the targets, the law's state at its initial value); ``t``: the time (default: when the reference
    has arrived, 0 for a step, ``target.ramp_time`` for the quintic); ``u``: the plant's inputs there
    (default 0; added to the law's when closed); ``law``: a built-in law of the plant to close the loop
    with (default None: open loop, ``controller.kind`` ignored); ``outputs``: measurement names and
    state components (default: the measurements a real plant has, the arm's oracle ``a``, ``a_dot``
    left out); ``disturbances``: add the disturbance channels as inputs ``d_<channel>`` (open loop and
    built-in laws).  Sampled control (``control.period > 0``) is linearised as the continuous law, without
    its measurement noise and actuator limits.
    """
    from .. import _core
    from ..simulator import Simulator

    if not isinstance(config, Config):
        raise TypeError(f"config must be a flexarm.Config, got {type(config).__name__}")
    schema = _core.PLANTS[config.kind]
    laws = [name for name, _, _ in schema["controllers"]]
    if law is not None and law not in laws:
        raise ValueError(f"law = {law!r} is not valid for plant.kind = {config.kind!r}: expected None (open loop) "
                         f"or one of {', '.join(map(repr, laws))}")
    # the continuous loop: what only sampling has (noise, limits, backward differences) goes with it
    from ..config_sections import SAMPLED_ONLY

    defaults = type(config.control)()
    continuous = {"control.period": 0.0, **{f"control.{f}": getattr(defaults, f) for f in SAMPLED_ONLY}}
    try:
        cfg = config.replace(**{"controller.kind": law or "none", **continuous})
    except ValueError as err:
        raise type(err)(f"law = {law!r} cannot close this configuration's loop: {err}") from None
    sim = Simulator(cfg, check_stability=False)
    if at is not None and law is None:  # a whole state of the configuration's own simulator: its plant part
        a = np.asarray(at)
        own = _core.controller_state_size(config.to_dict())
        if a.ndim == 1 and own and a.size == sim.n_state + own:
            at = a[:sim.n_state]
    return _linearize(sim, at, t, u, closed=law is not None, outputs=outputs, disturbances=disturbances,
                      law_name=law)
