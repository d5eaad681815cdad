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
  parallel threads.  Needs ``pip install "flexarm[numba]"``.

A law must be a pure function of its arguments: the implicit rule calls it at Newton iterates that
are then discarded, and its finite-difference Jacobian at perturbed states; anything that must
persist belongs in the state ``x`` with a rate.  Held inputs that change only *between* calls to
``Simulator.step`` are fine (the core re-evaluates everything at the start of each call), and
``Simulator.hold`` sets inputs from outside without a controller at all.

docs/controllers.md is the guide, with the measured cost of each path.
"""
from __future__ import annotations

import math
import threading
from typing import Any, Callable, Dict, Optional, Sequence, Tuple

import numpy as np

from . import _core
from .config import Config

__all__ = ["MEASUREMENTS", "MEASUREMENT_UNITS", "ORACLE", "Measurements", "Controller", "CompiledController",
           "boundary_law", "PythonRBFController", "INPUTS"]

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


class Measurements:
    """Read-only named view of the measurement vector (``m.theta1``, ``m.u2ppp0``, ``m.values``).

    theta1, theta2 (rad), dtheta1, dtheta2 (rad/s), e1, e2 = θ - θd(t) (rad), de1, de2 = θ̇ - θ̇d(t)
    (rad/s), u1E, u2E tip deflections (m),
    z1E_dot, z2E_dot absolute tip velocities (5)-(6) (m/s), u1pp0, u1ppL, u2pp0, u2ppL curvatures at the
    roots and tips (1/m), u1pppL, u2pppL, u2ppp0 third derivatives (1/m²), I1, I2 the integral states,
    b1, b2 of (18)-(19), and the oracle a, a_dot (true a(t) of (17), kg, kg/s).

    ``values`` is a read-only array that the core refills before each call: copy it to keep it.
    """

    __slots__ = ("values",)

    def __init__(self, values: np.ndarray) -> None:
        self.values = values

    def __getattr__(self, name: str) -> float:
        try:
            return float(self.values[_INDEX[name]])
        except KeyError:
            raise AttributeError(f"no measurement {name!r}; available: {', '.join(MEASUREMENTS)}") from None

    def __repr__(self) -> str:
        return "Measurements(" + ", ".join(f"{n}={self.values[i]:.6g}" for i, n in enumerate(MEASUREMENTS)) + ")"


class Controller:
    """Base class of a Python controller.

    Override :meth:`compute` (and, for a controller with a state, :attr:`state_size` and
    :meth:`initial_state`).  ``compute(m, x)`` returns ``((tau1, tau2, f1, f2), a_hat, dx)``: joint
    torques (N m), tip forces (N), the estimate of a(t) to record (kg; 0.0 if none) and the rate of the
    controller state ``x`` (an array of ``state_size`` entries, or None when ``state_size == 0``).
    ``m`` and ``x`` are read-only and refilled by the core before each call: copy them to keep them.
    """

    #: Size of the controller's own state (RBF weights, integrators, ...).
    state_size: int = 0
    #: Whether the controller reads the oracle measurements ``a`` and ``a_dot``.
    uses_oracle: bool = False

    def initial_state(self) -> Sequence[float]:
        """The controller state at t = 0 (``state_size`` values)."""
        return [0.0] * self.state_size

    def compute(self, m: Measurements, x: np.ndarray):
        """Inputs from the measurements m and the controller state x (see the class docstring)."""
        raise NotImplementedError

    def _compute_raw(self, m: np.ndarray, x: np.ndarray):
        # called by the core with arrays refilled in place: adapt to the public signature
        (tau1, tau2, f1, f2), a_hat, dx = self.compute(Measurements(m), x)
        return (float(tau1), float(tau2), float(f1), float(f2), float(a_hat), dx)


# --------------------------------------------------------------------------------- compiled laws
_CFUNC_CACHE: Dict[Tuple[Any, int, int], Any] = {}
_CFUNC_LOCK = threading.Lock()


def _numba():
    try:
        import numba
    except ModuleNotFoundError as err:
        raise ModuleNotFoundError(f"CompiledController needs numba ({err}); install it with "
                                  "pip install \"flexarm[numba]\" (or pip install numba)", name=err.name) from err
    return numba


def _compile(law: Callable, nx: int, npar: int):
    """The numba cfunc calling ``law`` with arrays over the core's pointers (cached per law and sizes)."""
    numba = _numba()
    from numba import types

    key = (law, nx, npar)
    with _CFUNC_LOCK:
        if key in _CFUNC_CACHE:
            return _CFUNC_CACHE[key]
        inner = law if hasattr(law, "py_func") else numba.njit(law)
        nm = len(MEASUREMENTS)
        ptr = types.CPointer(types.float64)
        sig = types.intc(ptr, ptr, ptr, ptr, ptr)
        carray = numba.carray

        def wrapper(m_ptr, x_ptr, p_ptr, u_ptr, dx_ptr):  # pragma: no cover - compiled by numba
            m = carray(m_ptr, (nm,))
            x = carray(x_ptr, (nx,))
            p = carray(p_ptr, (npar,))
            u = carray(u_ptr, (5,))
            dx = carray(dx_ptr, (nx,))
            try:
                inner(m, x, p, u, dx)
            except Exception:  # numba cannot pass an exception through C: report a code
                return 1
            return 0

        try:
            cf = numba.cfunc(sig, nopython=True)(wrapper)
        except Exception as err:
            name = getattr(law, "__name__", repr(law))
            raise TypeError(f"the law {name!r} could not be compiled by numba (it must be a numba-compilable "
                            f"function law(m, x, p, u, dx) of float64 arrays): {type(err).__name__}: "
                            f"{str(err).strip().splitlines()[0] if str(err).strip() else ''}") from err
        _CFUNC_CACHE[key] = cf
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
    law : callable
        ``law(m, x, p, u, dx) -> None``, numba-compilable (plain or ``numba.njit``-decorated), on
        float64 arrays: ``m`` the measurements (order of :data:`MEASUREMENTS`), ``x`` the law's state
        (``state_size`` entries), ``p`` the parameters given here; it writes the inputs into
        ``u[0:5]`` = (τ1, τ2, f1, f2, â) and the state rate into ``dx``.  It must not keep or write
        ``m``, ``x`` or ``p``.  An exception inside it cannot pass through C: the run fails with
        component ``controller.return``; call :meth:`compute` (which runs the law in Python) to see it.
    state_size : int
        Size of the law's own state (default 0).
    initial_state : sequence of float, optional
        Its value at t = 0 (default zeros).
    params : sequence of float
        Parameters handed to the law as ``p`` (gains, centres, ...); they are copied, so one compiled
        law serves any number of parameter sets without compiling again.
    uses_oracle : bool
        Whether the law reads ``a`` or ``a_dot`` (recorded, so that comparisons can say so).
    name : str, optional
        Name in diagnostics (default: the law's ``__name__``).

    The first Simulator built with a given law compiles it (about 0.5 s); later ones, with any
    parameters, reuse the machine code.
    """

    def __init__(self, law: Callable, *, state_size: int = 0, initial_state: Optional[Sequence[float]] = None,
                 params: Sequence[float] = (), uses_oracle: bool = False, name: Optional[str] = None) -> None:
        if not callable(law):
            raise TypeError(f"law must be a function law(m, x, p, u, dx), got {type(law).__name__}")
        if isinstance(state_size, bool) or not isinstance(state_size, (int, np.integer)):
            raise TypeError(f"state_size = {state_size!r} has the wrong type: expected an int >= 0")
        if not 0 <= int(state_size) <= 1_000_000:
            raise ValueError(f"state_size = {state_size} is out of range: expected 0 to 1000000")
        self.law = law
        self.state_size = int(state_size)
        self.x0 = _vector("initial_state", np.zeros(self.state_size) if initial_state is None else initial_state,
                          self.state_size)
        self.params = _vector("params", params)
        self.uses_oracle = bool(uses_oracle)
        self.name = name or getattr(law, "__name__", type(self).__name__)
        self._cfunc = None

    def initial_state(self):
        return self.x0.tolist()

    def compute(self, m: Measurements, x: np.ndarray):
        """Runs the law (in Python, through numba's dispatcher if it is jitted): for checks and debugging."""
        u = np.zeros(5)
        dx = np.zeros(self.state_size)
        values = m.values if isinstance(m, Measurements) else np.asarray(m, dtype=float)
        fn = getattr(self.law, "py_func", self.law)
        fn(np.asarray(values, dtype=float), np.asarray(x, dtype=float), self.params, u, dx)
        return (u[0], u[1], u[2], u[3]), u[4], (dx if self.state_size else None)

    def _compiled_law(self):
        # read by the core: (address of the C function, name, x0, params)
        if self._cfunc is None:
            self._cfunc = _compile(self.law, self.state_size, len(self.params))
        return (self._cfunc.address, self.name, self.x0, self.params)

    def __repr__(self) -> str:
        return (f"CompiledController({self.name!r}, state_size = {self.state_size}, "
                f"{len(self.params)} params, uses_oracle = {self.uses_oracle})")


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
