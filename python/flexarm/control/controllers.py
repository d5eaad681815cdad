"""Controllers of your own: written in Python, or compiled to machine code with numba.

A law reads the boundary measurements (:data:`MEASUREMENTS`, in the core's order) and its own
state, and returns the four inputs (τ1, τ2, f1, f2), the estimate of a(t) it wants recorded and the
rate of its state.  Pass it as ``flexarm.Simulator(config, controller=...)``: the plant, the grid,
the integrator and the recording are the same as for the built-in laws, so it is compared with the
paper's with everything else held equal.

Two ways to write one:

* :class:`Controller`: subclass it and implement :meth:`Controller.compute` in Python.  The core
  calls it with the GIL held, several times per step with the implicit integrator: flexible, and
  slower than the built-in laws.
* :class:`CompiledController`: a numba-compilable function of plain arrays,
  ``law(m, x, p, u, dx)``, which flexarm compiles to a C callback (a numba ``cfunc``).  The core calls
  it without the GIL, at about the cost of a built-in law, and ``run_batch`` and sweeps run it in
  parallel threads.  Needs ``pip install numba``, or the project's ``numba`` extra.

A law must be a pure function of its arguments: the implicit rule calls it at Newton iterates that
are then discarded, and its finite-difference Jacobian at perturbed states; anything that must
persist belongs in the state ``x`` with a rate.  Held inputs that change only *between* calls to
``Simulator.step`` are fine (the core re-evaluates everything at the start of each call), and
``Simulator.hold`` sets inputs from outside without a controller at all.

docs/controllers.md is the guide, with the measured cost of each path.
"""
from __future__ import annotations

import importlib
import importlib.util
import inspect
import math
import os
import re
import sys
import threading
from typing import Any, Callable, Dict, Optional, Sequence, Tuple, Union

import numpy as np

from .. import _core
from ..config import Config

__all__ = ["load_law", "MEASUREMENTS", "MEASUREMENT_UNITS", "ORACLE", "Measurements", "Controller", "CompiledController",
           "boundary_law", "PythonRBFController", "INPUTS", "MAX_STATE"]

#: The measurement vector, in the core's order (owned by the core: ``flexarm._core.MEASUREMENTS``).
#: ``a`` and ``a_dot`` are the TRUE a(t) of (17) and its rate: an oracle, which the paper's adaptation
#: law (41) uses; a realistic controller must not.
MEASUREMENTS: Tuple[str, ...] = tuple(_core.MEASUREMENTS)
#: Unit of each measurement, by name.
MEASUREMENT_UNITS: Dict[str, str] = {name: unit for name, unit, _, _ in _core.MEASUREMENT_INFO}
#: The oracle entries of :data:`MEASUREMENTS` (not measurable on a real arm).
ORACLE: Tuple[str, ...] = tuple(name for name, _, _, oracle in _core.MEASUREMENT_INFO if oracle)
#: What a law returns, in order: torques (N m), tip forces (N), the estimate of a(t) to record (kg).
INPUTS: Tuple[str, ...] = ("tau1", "tau2", "f1", "f2", "a_hat")
_INDEX = {name: i for i, name in enumerate(MEASUREMENTS)}


def _real(v: Any) -> float:
    if isinstance(v, (str, bytes, complex, np.complexfloating)) or v is None:
        raise TypeError
    return float(v)


def _low_precision(value: Any) -> Optional[str]:
    """The dtype's name if value is a float (or an array of floats) of less than 64 bits, else None."""
    dtype = getattr(value, "dtype", None)
    if dtype is not None and dtype.kind == "f" and dtype.itemsize < 8:
        return str(dtype)
    return None


def _plant_schema(kind: str) -> Tuple[Tuple[str, ...], Tuple[str, ...], str]:
    """(measurement names, input names, the estimate's name) of a plant of the core's registry."""
    sch = _core.PLANTS[kind]
    return (tuple(m[0] for m in sch["measurements"]), tuple(i[0] for i in sch["inputs"]), str(sch["estimate"]))


class Measurements:
    """Read-only named view of the measurement vector (``m.theta1``, ``m.u2ppp0``, ``m.values``).

    theta1, theta2 (rad), dtheta1, dtheta2 (rad/s), e1, e2 = θ - θd(t) (rad), de1, de2 = θ̇ - θ̇d(t)
    (rad/s), u1E, u2E tip deflections (m),
    z1E_dot, z2E_dot absolute tip velocities (5)-(6) (m/s), u1pp0, u1ppL, u2pp0, u2ppL curvatures at the
    roots and tips (1/m), u1pppL, u2pppL, u2ppp0 third derivatives (1/m²), I1, I2 the integral states,
    b1, b2 of (18)-(19), and the oracle a, a_dot (true a(t) of (17), kg, kg/s).

    ``values`` is a read-only array that the core refills before each call: copy it to keep it.
    The names are those of the two-link arm by default; a law on another plant gets that plant's
    (``index``: name -> position, from ``flexarm._core.PLANTS[kind]["measurements"]``).
    """

    __slots__ = ("values", "_index")

    def __init__(self, values: np.ndarray, index: Optional[Dict[str, int]] = None) -> None:
        self.values = values
        self._index = _INDEX if index is None else index

    def __getattr__(self, name: str) -> float:
        try:
            return float(self.values[self._index[name]])
        except KeyError:
            raise AttributeError(f"no measurement {name!r}; available (to this law): {', '.join(self._index)}") from None

    def __repr__(self) -> str:
        return "Measurements(" + ", ".join(f"{n}={self.values[i]:.6g}" for n, i in self._index.items()) + ")"


class Controller:
    """Base class of a Python controller.

    Override :meth:`compute` (and, for a controller with a state, :attr:`state_size` and
    :meth:`initial_state`).  ``compute(m, x)`` returns ``(inputs, estimate, dx)``: the plant's inputs
    in the order of its schema (the two-link arm: ``(tau1, tau2, f1, f2)``, joint torques in N m and
    tip forces in N), the estimate to record (the arm's a_hat, kg; 0.0 if none) and the rate of the
    controller state ``x`` (an array of ``state_size`` entries, or None when ``state_size == 0``).
    Declare :attr:`plants` (the plant kinds it is written for) and :attr:`reads` (the measurements it
    reads): a Simulator of another plant, or one that lacks a measurement, refuses the law and lists
    the plant's measurements.
    ``m`` and ``x`` are read-only and refilled by the core before each call: copy them to keep them.
    """

    #: Size of the controller's own state (RBF weights, integrators, ...).
    state_size: int = 0
    #: Whether the controller reads the oracle measurements ``a`` and ``a_dot``.
    uses_oracle: bool = False
    #: The plants (``plant.kind``) the law is written for; None: any plant.
    plants: Optional[Tuple[str, ...]] = None
    #: The measurements the law reads, by name (checked against the plant's when a Simulator is
    #: built); None: not declared.
    reads: Optional[Tuple[str, ...]] = None
    # the plant the instance serves: (kind, measurement index, input names), set by _bind_plant
    _plant: Optional[Tuple[str, Dict[str, int], Tuple[str, ...]]] = None

    def _bind_plant(self, kind: str) -> None:
        """Checks that the law serves plant ``kind`` (its plants, the names it reads) and sizes its
        measurements and inputs to the plant's (called by flexarm.Simulator)."""
        names, inputs, estimate = _plant_schema(kind)
        law = type(self).__name__
        for attr in ("plants", "reads"):
            value = getattr(self, attr)
            if value is not None and (isinstance(value, str) or not isinstance(value, (tuple, list, frozenset, set))
                                      or not all(isinstance(v, str) for v in value)):
                raise TypeError(f"{law}.{attr} = {value!r} has the wrong type: expected a tuple of names (e.g. "
                                f"{attr} = ({(kind if attr == 'plants' else names[0])!r},)) or None")
        if self.plants is not None and kind not in tuple(self.plants):
            raise ValueError(f"the controller {law} is written for plant.kind in {tuple(self.plants)}, not "
                             f"{kind!r}; that plant's measurements are {', '.join(names)}")
        unknown = [r for r in (self.reads or ()) if r not in names]
        if unknown:
            raise ValueError(f"the controller {law} reads {', '.join(map(repr, unknown))}, which plant.kind = "
                             f"{kind!r} does not measure; its measurements are {', '.join(names)}")
        bound = getattr(self, "_plant", None)
        if bound is not None and bound[0] != kind:
            raise ValueError(f"this {law} instance serves plant.kind = {bound[0]!r}; make another for {kind!r}")
        if bound is None:
            # a law that declares what it reads sees just that (an undeclared read is an AttributeError)
            index = {n: i for i, n in enumerate(names) if self.reads is None or n in self.reads}
            self._plant = (kind, index, inputs + (estimate,))

    def initial_state(self) -> Sequence[float]:
        """The controller state at t = 0 (``state_size`` values)."""
        return [0.0] * self.state_size

    def compute(self, m: Measurements, x: np.ndarray):
        """Inputs from the measurements m and the controller state x (see the class docstring)."""
        raise NotImplementedError

    def _compute_raw(self, m: np.ndarray, x: np.ndarray):
        # called by the core with arrays refilled in place: adapt to the public signature
        plant = self._plant
        out = self.compute(Measurements(m, None if plant is None else plant[1]), x)
        outputs = INPUTS if plant is None else plant[2]
        try:
            inputs, estimate, dx = out
            given = (*inputs, estimate)
            if len(given) != len(outputs):
                raise ValueError
            for name, value in zip((*outputs, "dx"), (*given, dx)):  # 7 digits would break the solver's differences
                low = _low_precision(value)
                if low:
                    raise _LowPrecision(name, low)
            return (*map(_real, given), dx)
        except _LowPrecision as err:
            raise TypeError(f"{type(self).__name__}.compute returned {err.args[0]} as {err.args[1]}: expected float64 "
                            f"(a Python float or a float64 array); {err.args[1]} rounds to "
                            f"{np.finfo(err.args[1]).precision} digits, too coarse for the implicit integrator's "
                            "finite-difference Jacobian") from None
        except (TypeError, ValueError):
            raise TypeError(f"{type(self).__name__}.compute returned {out!r}: expected "
                            f"(({', '.join(outputs[:-1])}), {outputs[-1]}, dx) with real numbers, and dx an array of "
                            f"state_size = {self.state_size} numbers or None") from None


class _LowPrecision(Exception):
    """An output of a law in less than float64: (its name, its dtype)."""


# --------------------------------------------------------------------------------- compiled laws
#: The largest state of a law of your own (the core's limit).
MAX_STATE: int = int(_core.MAX_LAW_STATE)

# machine code per law function and sizes, kept for the life of the process (numba holds on to it)
_CFUNC_CACHE: Dict[Any, Dict[Tuple[int, int, int, int], Any]] = {}
_CFUNC_LOCK = threading.Lock()


def _numba():
    try:
        import numba
    except ModuleNotFoundError as err:
        raise ModuleNotFoundError(f"CompiledController needs numba ({err}); install it with "
                                  "pip install numba (or the project's \"numba\" extra)", name=err.name) from err
    return numba


def _numba_message(err: BaseException) -> str:
    lines = [line.rstrip() for line in str(err).splitlines() if line.strip()]
    keep = [line for line in lines if not line.startswith(("During:", "File ", "Failed in nopython"))]
    return "\n    ".join((keep or lines)[:8])


def _compile(py_func: Callable, nx: int, npar: int, nm: int = len(MEASUREMENTS), nu: int = len(INPUTS)):
    """The numba cfunc calling ``py_func`` on arrays over the core's pointers (cached): nx state
    entries, npar parameters, nm measurements and nu outputs (the plant's inputs and the estimate)."""
    numba = _numba()
    from numba import types

    with _CFUNC_LOCK:
        per_law = _CFUNC_CACHE.setdefault(py_func, {})
        if (nx, npar, nm, nu) in per_law:
            return per_law[(nx, npar, nm, nu)]
        name = getattr(py_func, "__name__", repr(py_func))
        arr = types.float64[::1]
        saved = numba.config.BOUNDSCHECK
        numba.config.BOUNDSCHECK = 1  # also for the njit helpers compiled with the law
        try:
            try:
                # bounds checked (an index out of range is an error, not a write into the simulator's
                # memory), float errors as in NumPy (x / 0 = inf, which the core reports), returns nothing
                inner = numba.njit(types.void(arr, arr, arr, arr, arr), boundscheck=True,
                                   error_model="numpy")(py_func)
            except Exception as err:
                raise TypeError(f"the law {name!r} could not be compiled by numba: a law is a function "
                                f"law(m, x, p, u, dx) of five float64 arrays that writes u and dx and "
                                f"returns nothing.  numba says:\n    {_numba_message(err)}") from None
            ptr = types.CPointer(types.float64)
            carray = numba.carray

            def wrapper(m_ptr, x_ptr, p_ptr, u_ptr, dx_ptr):  # pragma: no cover - compiled by numba
                m = carray(m_ptr, (nm,))
                x = carray(x_ptr, (nx,))
                p = carray(p_ptr, (npar,))
                u = carray(u_ptr, (nu,))
                dx = carray(dx_ptr, (nx,))
                try:
                    inner(m, x, p, u, dx)
                except Exception:  # numba cannot pass an exception through C: report a code
                    return 1
                return 0

            cf = numba.cfunc(types.intc(ptr, ptr, ptr, ptr, ptr), nopython=True)(wrapper)
        finally:
            numba.config.BOUNDSCHECK = saved
        per_law[(nx, npar, nm, nu)] = cf
        return cf


def _vector(name: str, values: Any, size: Optional[int] = None) -> np.ndarray:
    try:
        a = np.array(values, dtype=np.float64)
    except (TypeError, ValueError):
        raise TypeError(f"{name} = {values!r} has the wrong type: expected a sequence of numbers") from None
    if a.ndim != 1:
        raise ValueError(f"{name} has shape {a.shape}: expected a 1-d sequence of numbers")
    if size is not None and a.shape[0] != size:
        raise ValueError(f"{name} has {a.shape[0]} entries, expected state_size = {size}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} = {a.tolist()} is out of range: expected finite numbers")
    a.setflags(write=False)
    return a


class CompiledController(Controller):
    """A law compiled by numba to a C callback, called by the core without the GIL.

    Parameters
    ----------
    law : function
        ``law(m, x, p, u, dx) -> None``, a plain Python function (or a ``numba.njit`` one) that numba
        can compile, on C-contiguous float64 arrays: ``m`` the measurements (order of
        :data:`MEASUREMENTS`, or of the plant's ``flexarm._core.PLANTS[kind]["measurements"]``), ``x``
        the law's state (``state_size`` entries), ``p`` the parameters given here; it writes the
        plant's inputs and then the estimate into ``u`` (the two-link arm: ``u[0:5]`` = (τ1, τ2, f1,
        f2, â)) and the state rate into ``dx``, and returns nothing.  ``m``, ``x`` and ``p`` are copies: writing into them
        changes nothing.  Indices are bounds-checked and float errors follow NumPy (x / 0 = inf).
        An exception inside it cannot pass through C: the run fails with component
        ``controller.return``; call :meth:`compute` (which runs the law in Python) to see it.
        Global variables the law reads are frozen when it is first compiled: pass what varies in
        ``params``.  Helpers it calls are bounds-checked when compiled with it; a helper compiled
        before (by calling it elsewhere) keeps its own flags.  Integer division by zero gives 0
        (NumPy's error model), where the Python form raises.
    state_size : int
        Size of the law's own state, 0 to :data:`MAX_STATE` (default 0).
    initial_state : sequence of float, optional
        Its value at t = 0 (default zeros).
    params : sequence of float
        Parameters handed to the law as ``p`` (gains, centres, ...), copied: one compiled law serves
        any number of parameter sets without compiling again.
    uses_oracle : bool
        Whether the law reads ``a`` or ``a_dot`` (recorded, so that comparisons can say so).
    name : str, optional
        Name in diagnostics (default: the law's ``__name__``).

    The first Simulator built with a given law and sizes compiles it (about 0.5 s); later ones reuse
    the machine code, which is kept for the life of the process (define a law once, at module level,
    not in a function called per run).  A law
    that never returns cannot be interrupted (Ctrl-C is checked between steps).  The attributes are
    read-only: build another CompiledController to change them.
    """

    __slots__ = ("_law", "_py_func", "_state_size", "_x0", "_params", "_uses_oracle", "_name")

    def __init__(self, law: Callable, *, state_size: int = 0, initial_state: Optional[Sequence[float]] = None,
                 params: Union[Sequence[float], np.ndarray] = (), uses_oracle: bool = False, name: Optional[str] = None) -> None:
        py_func = getattr(law, "py_func", law)
        if not inspect.isfunction(py_func):
            raise TypeError(f"law must be a Python function law(m, x, p, u, dx) (or a numba.njit one), "
                            f"got {type(law).__name__}")
        try:
            inspect.signature(py_func).bind(1, 2, 3, 4, 5)
            positional = [q for q in inspect.signature(py_func).parameters.values()
                          if q.kind in (q.POSITIONAL_ONLY, q.POSITIONAL_OR_KEYWORD)]
            if len(positional) != 5:
                raise TypeError
        except TypeError:
            raise TypeError(f"law {py_func.__name__}{inspect.signature(py_func)} has the wrong signature: "
                            "expected five positional arguments law(m, x, p, u, dx)") from None
        if isinstance(state_size, (bool, np.bool_)) or not isinstance(state_size, (int, np.integer)):
            raise TypeError(f"state_size = {state_size!r} has the wrong type: expected an int >= 0")
        if not 0 <= int(state_size) <= MAX_STATE:
            raise ValueError(f"state_size = {state_size} is out of range: expected 0 to {MAX_STATE}")
        if not isinstance(uses_oracle, (bool, np.bool_)):
            raise TypeError(f"uses_oracle = {uses_oracle!r} has the wrong type: expected True or False")
        if name is not None and not isinstance(name, str):
            raise TypeError(f"name = {name!r} has the wrong type: expected a str or None")
        self._law = law
        self._py_func = py_func
        self._state_size = int(state_size)
        self._x0 = _vector("initial_state", np.zeros(self._state_size) if initial_state is None else initial_state,
                           self._state_size)
        self._params = _vector("params", params)
        self._uses_oracle = bool(uses_oracle)
        self._name = name or py_func.__name__

    law = property(lambda self: self._law, doc="the law function")
    state_size = property(lambda self: self._state_size, doc="size of the law's state")  # type: ignore[assignment]
    params = property(lambda self: self._params, doc="the parameters (read-only array)")
    uses_oracle = property(lambda self: self._uses_oracle, doc="whether the law reads a(t)")  # type: ignore[assignment]
    name = property(lambda self: self._name, doc="name in diagnostics")

    def initial_state(self):
        return self._x0.tolist()

    def _outputs(self) -> int:
        plant = getattr(self, "_plant", None)
        return len(INPUTS if plant is None else plant[2])

    def compute(self, m: Measurements, x: np.ndarray):
        """Runs the law in Python (its plain function, with NumPy): for checks and debugging."""
        u = np.zeros(self._outputs())
        dx = np.zeros(self._state_size)
        values = m.values if isinstance(m, Measurements) else m
        self._py_func(np.array(values, dtype=float), np.array(x, dtype=float), self._params.copy(), u, dx)
        return tuple(u[:-1]), u[-1], (dx if self._state_size else None)

    def _compiled_law(self):
        # read by the core: (address of the C function, name, x0, params), compiled for the plant's sizes
        plant = getattr(self, "_plant", None)
        nm = len(MEASUREMENTS) if plant is None else len(_plant_schema(plant[0])[0])
        cf = _compile(self._py_func, self._state_size, len(self._params), nm, self._outputs())
        return (cf.address, self._name, self._x0, self._params)

    def __repr__(self) -> str:
        return (f"CompiledController({self._name!r}, state_size = {self._state_size}, "
                f"{len(self._params)} params, uses_oracle = {self._uses_oracle})")


def boundary_law(cfg: Config, m: Measurements, a_hat: float) -> Tuple[float, float, float, float]:
    """The paper's boundary control law (31)-(34) for an estimate a_hat of a(t): (tau1, tau2, f1, f2)."""
    p, g = cfg.plant, cfg.controller
    c2, s2 = math.cos(m.theta2), math.sin(m.theta2)
    f2 = -g.k6 * m.z2E_dot - p.EI2 / p.L2 * m.u2ppL                                    # (34)
    C = c2 * (p.EI2 * m.u2ppp0 + f2) - s2 * m.dtheta2 * (p.EI2 * m.I1 + m.I2)         # EI2 b1' + b2'
    f1 = (-g.k5 * a_hat * m.z1E_dot + C - p.EI1 / p.L1 * m.u1ppL
          + p.EI2 / p.L2 * m.u2ppL * c2 - p.EI2 * m.u2ppp0 * c2)                      # (33)
    tau1 = -g.k1 * m.e1 - g.k2 * m.de1 + p.EI2 * m.u2pp0                              # (31)
    J = p.Jt1 + p.Jm2
    tau2 = (-g.k3 * m.e2 - g.k4 * m.de2 - p.Jm2 * p.EI1 / J * m.u1ppL
            - p.Jt1 * p.EI2 / J * m.u2ppL + p.Jt1 * p.L1 / J * f1 + p.EI2 * m.u2pp0)  # (32)
    return tau1, tau2, f1, f2


class PythonRBFController(Controller):
    """The paper's adaptive law in Python: (31)-(34) with â from the RBF network (35)-(41).

    It reads the oracle a(t), as the paper's adaptation law does.  With the same configuration it
    reproduces the built-in ``"rbf"`` controller to round-off, which is what makes it a template for
    new laws.
    """

    uses_oracle = True
    plants = ("two_link",)
    reads = ("theta2", "dtheta2", "e1", "e2", "de1", "de2", "u1E", "u2E", "z1E_dot", "z2E_dot", "u1ppL", "u2pp0",
             "u2ppL", "u2ppp0", "I1", "I2", "a")

    def __init__(self, cfg: Config) -> None:
        self.cfg = cfg
        g = cfg.controller
        self.centers = np.asarray(g.centers, dtype=float)
        self.inv_two_sigma2 = 1.0 / (2.0 * np.asarray(g.sigma, dtype=float) ** 2)
        self.state_size = len(g.W0)

    def initial_state(self):
        return list(self.cfg.controller.W0)                                          # (83)

    def compute(self, m: Measurements, W: np.ndarray):
        g = self.cfg.controller
        p = np.array([m.e1, m.e2, m.de1, m.de2, m.u1E, m.u2E])                        # input (40)
        phi = np.exp(-np.sum((p - self.centers) ** 2, axis=1) * self.inv_two_sigma2)  # (35)-(36)
        a_hat = float(W @ phi)                                                       # (37)
        dW = (g.alpha * (m.a - a_hat) + g.beta * g.k5 * m.z1E_dot ** 2) * phi        # (41)
        return boundary_law(self.cfg, m, a_hat), a_hat, dW


def load_law(spec: str) -> type:
    """The law class named by ``FILE.py:ClassName`` or ``module:ClassName`` (a ``Controller`` subclass), as
    ``flexarm run --controller`` and ``flexarm sweep --controller`` take it; they build one per run as
    ``ClassName(cfg)``, so that the law reads its configuration (``cfg.controller.params``)."""
    target, sep, name = spec.rpartition(":")
    if not sep or not target or not name:
        raise ValueError(f"law {spec!r}: expected FILE.py:ClassName or module:ClassName")
    if target.endswith(".py"):
        if not os.path.isfile(target):
            raise ValueError(f"law {spec!r}: no file {target!r}")
        module_name = "_user_controller_" + re.sub(r"\W", "_", os.path.splitext(os.path.basename(target))[0])
        loader_spec = importlib.util.spec_from_file_location(module_name, target)
        if loader_spec is None or loader_spec.loader is None:
            raise ValueError(f"law {spec!r}: {target!r} is not a Python file")
        module = importlib.util.module_from_spec(loader_spec)
        sys.modules[module_name] = module
        loader_spec.loader.exec_module(module)
    else:
        try:
            module = importlib.import_module(target)
        except ImportError as err:
            raise ValueError(f"law {spec!r}: cannot import module {target!r} ({err}); give "
                             "pkg.module:Class on the Python path, or path/to/file.py:Class") from None
    try:
        cls = getattr(module, name)
    except AttributeError:
        raise ValueError(f"law {spec!r}: {target!r} defines no {name!r}") from None
    if not (isinstance(cls, type) and issubclass(cls, Controller)):
        raise ValueError(f"law {spec!r}: {name} is not a flexarm.controllers.Controller subclass")
    return cls
