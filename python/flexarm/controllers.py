"""Controllers written in Python, driven from the C++ loop.

Subclass :class:`Controller` and pass an instance to ``flexarm.Simulator(config, controller=...)``.
The simulator calls :meth:`Controller.compute` with the boundary measurements the paper's law uses
(:class:`Measurements`) and the controller's own state; it returns the four inputs, the estimate of
a(t) it wants recorded, and the rate of its state.  The plant, the grid, the integrator and the
recording are the same as for the built-in laws, so a Python controller is compared with the paper's
with everything else held equal.

This path takes the GIL at every call (several per time step with the implicit integrator), so it is
slower than the built-in controllers (docs/controllers.md gives measured costs).

``compute`` must be a pure function of its arguments: the implicit integrator calls it at trial
states, and its finite-difference Jacobian at perturbed ones.
"""
from __future__ import annotations

import math
from typing import Sequence, Tuple

import numpy as np

from .config import Config

__all__ = ["MEASUREMENTS", "Measurements", "Controller", "boundary_law", "PythonRBFController"]

#: The measurement vector, in the core's order. ``a`` and ``a_dot`` are the TRUE a(t) of (17) and its
#: rate: an oracle, which the paper's adaptation law (41) uses; a realistic controller must not.
MEASUREMENTS: Tuple[str, ...] = ("theta1", "theta2", "dtheta1", "dtheta2", "e1", "e2", "de1", "de2", "u1E", "u2E",
                                 "z1E_dot", "z2E_dot", "u1pp0", "u1ppL", "u1pppL", "u2pp0", "u2ppL",
                                 "u2pppL", "u2ppp0", "I1", "I2", "b1", "b2", "a", "a_dot")
ORACLE = ("a", "a_dot")
_INDEX = {name: i for i, name in enumerate(MEASUREMENTS)}


class Measurements:
    """Read-only named view of the measurement vector (``m.theta1``, ``m.u2ppp0``, ``m.values``).

    theta1, theta2 (rad), dtheta1, dtheta2 (rad/s), e1, e2 = θ - θd(t) (rad), de1, de2 = θ̇ - θ̇d(t)
    (rad/s), u1E, u2E tip deflections (m),
    z1E_dot, z2E_dot absolute tip velocities (5)-(6) (m/s), u1pp0, u1ppL, u2pp0, u2ppL curvatures at the
    roots and tips (1/m), u1pppL, u2pppL, u2ppp0 third derivatives (1/m²), I1, I2 the integral states,
    b1, b2 of (18)-(19), and the oracle a, a_dot (true a(t) of (17), kg, kg/s).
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
