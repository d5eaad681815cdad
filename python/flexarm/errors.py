"""Exception types shared by the compiled core and the NumPy twin."""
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
