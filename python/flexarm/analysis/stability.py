"""The explicit scheme's stability limit, observed (docs/model.md §6).

:func:`blows_up`, :func:`stability_threshold` -- where explicit runs actually blow up (with the compiled
core :class:`flexarm.Simulator` by default, or any class with the same interface).
"""
from __future__ import annotations

import math
from typing import Optional, Tuple

import numpy as np

from ..config import Config
from ..errors import NumericalInstabilityError
from .convergence import _default_simulator


# =====================================================================================================
# 4. The explicit scheme's stability limit, observed (docs/model.md §6)
# =====================================================================================================
def blows_up(config: Config, dt: float, horizon: float = 0.1, simulator: Optional[type] = None) -> bool:
    """Whether the explicit scheme at step ``dt`` blows up within ``horizon`` seconds.

    Runs ``ceil(horizon/dt)`` explicit steps with ``check_stability=False``; a blow-up is the
    simulator's own detection (:class:`NumericalInstabilityError`: a non-finite state or a component
    above 1e6) or a non-finite state at the end.
    """
    cls = simulator or _default_simulator()
    cfg = config.replace(**{"time.integrator": "explicit", "time.dt": float(dt),
                            "time.record_every": float(dt),
                            "time.duration": max(float(horizon), float(dt))})
    sim = cls(cfg, check_stability=False)
    try:
        sim.step(int(math.ceil(horizon / dt)))
    except NumericalInstabilityError:
        return True
    return not bool(np.all(np.isfinite(sim.state)))


def stability_threshold(config: Config, horizon: float = 0.1, bracket: Optional[Tuple[float, float]] = None,
                        rtol: float = 1e-3, simulator: Optional[type] = None) -> float:
    """The smallest explicit step at which runs blow up within ``horizon`` s, found by bisection.

    ``bracket`` = (stable dt, unstable dt); by default 0.7 and 1.5 times the computed limit
    (:meth:`Simulator.stability_limit`), widened until the lower end runs and the upper end blows up.
    The default bracket comes from a trapezoidal copy of the configuration (so that an explicit ``dt``
    above the limit is not refused while the limit is computed).  Bisection to a relative width
    ``rtol``; returns the upper end (the smallest step seen to blow up).
    The horizon sets a small upward bias: a step just above the limit needs many steps to grow to 1e6.
    """
    cls = simulator or _default_simulator()
    if bracket is None:
        limit = cls(config.replace(**{"time.integrator": "trapezoidal"})).stability_limit()
        lo, hi = 0.7 * limit, 1.5 * limit
    else:
        lo, hi = (float(b) for b in bracket)
    for _ in range(20):
        if not blows_up(config, lo, horizon, cls):
            break
        lo *= 0.5
    else:
        raise RuntimeError(f"no stable explicit step found down to {lo:g} s")
    for _ in range(20):
        if blows_up(config, hi, horizon, cls):
            break
        hi *= 2.0
    else:
        raise RuntimeError(f"no explicit step up to {hi:g} s blows up within {horizon:g} s")
    while hi - lo > rtol * hi:
        mid = 0.5 * (lo + hi)
        if blows_up(config, mid, horizon, cls):
            hi = mid
        else:
            lo = mid
    return hi
