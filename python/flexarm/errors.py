"""Exception and warning types: a run that fails (shared by the compiled core and the NumPy twin), a bad
configuration, the gain condition (72)."""
from __future__ import annotations

from typing import Any, Optional


class NumericalInstabilityError(RuntimeError):
    """A run produced a non-finite or exploding state, or the implicit solver failed to converge.

    Attributes
    ----------
    time : float
        Simulated time (s) at which the failure was detected.
    step : int
        Step count at that time.
    component : str
        Name of the offending state component (``"u2[13]"``, ``"theta1"``, ...), or ``"newton"``.
    value : float
        Its value (may be ``nan`` or ``inf``).
    partial_results : Results or None
        What was recorded up to the failure, when the failure happened inside ``run``.
    """

    def __init__(self, message: str, time: float = float("nan"), step: int = -1,
                 component: str = "", value: float = float("nan"),
                 partial_results: Optional[Any] = None) -> None:
        super().__init__(message)
        self.time = time
        self.step = step
        self.component = component
        self.value = value
        self.partial_results = partial_results


class ConfigError(ValueError):
    """An invalid configuration value, section or key.

    The message names the dotted field (``"controller.beta"``), the allowed range and the value
    given.  ``field`` holds that dotted name (or ``None`` when the error concerns the whole file).
    """

    def __init__(self, message: str, field: Optional[str] = None) -> None:
        super().__init__(message)
        self.field = field


class GainConditionWarning(UserWarning):
    """The gain condition (72), k5 > (rho2 L2 + mt_max) / (2 m2_min), does not hold.

    The condition is sufficient for the paper's stability proof, not necessary, so a violation is
    reported as a warning (see :func:`check_gain_condition`), never as an error.
    """


class AccuracyWarning(UserWarning):
    """A fixed time.dt resolves one of the closed loop's lowest modes with a frequency error above 1 %
    (flexarm.accuracy): the run is stable but inaccurate; the message names the dt that would do."""


# ---------------------------------------------------------------------------------------------


def check_step_count(n: Any) -> int:
    """``n`` of ``Simulator.step(n)``: a whole number of steps, 0 <= n <= 1e11 (a TypeError for a float, a
    string or a bool, which would otherwise be truncated or read; a ValueError out of range)."""
    import numbers

    if isinstance(n, bool) or not isinstance(n, numbers.Integral):
        raise TypeError(f"n = {n!r} has the wrong type ({type(n).__name__}): expected a whole number of steps (int)")
    count = int(n)
    if not 0 <= count <= 10 ** 11:
        raise ValueError(f"n = {n} is out of range: expected 0 <= n <= 1e11 steps")
    return count
