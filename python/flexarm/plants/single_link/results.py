"""The single link's results class (``plant.kind = "single_link"``): its recorded arrays, generated from the
core's record fields of the plant (``flexarm._core.PLANTS["single_link"]["records"]``) with the grid ``x``,
and the methods every plant's results share (:class:`flexarm.results.Results`'s: ``save``, ``load``,
``to_xarray``, ``to_netcdf``, ``to_mat``, ``to_dataframe``).  Reached through the plant's registry entry
(``flexarm.plants.PLANTS["single_link"].results``) and, as before, as ``flexarm.results.SingleLinkResults``.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar, Dict, Tuple

import numpy as np

from ...results import _Methods, _not_recorded

__all__ = ["SINGLE_LINK_SCHEMA", "SingleLinkResults"]

#: The single link's recorded arrays (plant.kind = "single_link"), as :data:`SCHEMA` for the two-link arm:
#: the core's record fields of the plant (``flexarm._core.PLANTS["single_link"]["records"]``) and the grid ``x``.
SINGLE_LINK_SCHEMA: Dict[str, Tuple[Tuple[str, ...], str, str, str]] = {
    "t": (("t",), "s", "t", "time"),
    "theta": (("t",), "rad", "θ", "hub angle"),
    "dtheta": (("t",), "rad/s", "θ̇", "hub rate"),
    "x": (("x",), "m", "x", "node positions along the link"),
    "w": (("t", "x"), "m", "w", "deflection w(x, t) on all nodes"),
    "tip": (("t",), "m", "w(L)", "tip deflection w(L)"),
    "tip_velocity": (("t",), "m/s", "ẏ(L)", "absolute tip velocity L θ̇ + ẇ(L)"),
    "tau": (("t",), "N m", "τ", "hub torque applied"),
    "f": (("t",), "N", "F", "tip force applied"),
    "payload": (("t",), "kg", "m", "the payload mass in effect (plant.mt, or its schedule)"),
    "E": (("t",), "J", "E", "energy of the hub, link and payload (docs/plants.md)"),
    "m_hat": (("t",), "kg", "m̂", "the law's estimate of the payload (0 for laws without one)"),
    "W": (("t", "state"), "-", "W", "the law's state"),
    "V": (("t",), "J", "V", "Lyapunov function E + kp e²/2"),
    "dissipation": (("t",), "W", "D", "power the structural damping takes out of E"),
    "disturbance_power": (("t",), "W", "P_d", "power the disturbances put into E"),
}


@dataclass(eq=False, repr=False)
class SingleLinkResults(_Methods):
    """Time series of one run of the single link (``plant.kind = "single_link"``; every array:
    :data:`SINGLE_LINK_SCHEMA`) plus ``config`` and ``diagnostics``, with the same methods as :class:`flexarm.results.Results`
    (``save``, ``load``, ``to_xarray``, ``to_netcdf``, ``to_mat``, ``to_dataframe``)."""

    FIELDS: ClassVar[Dict[str, str]] = {name: (f"{doc} ({unit})" if unit != "-" else doc)
                                        for name, (_, unit, _, doc) in SINGLE_LINK_SCHEMA.items()}
    SCHEMA: ClassVar[Dict[str, Tuple[Tuple[str, ...], str, str, str]]] = SINGLE_LINK_SCHEMA
    GRIDS: ClassVar[Dict[str, str]] = {"x": "node positions along the link"}
    COMPONENTS: ClassVar[Dict[str, Tuple[str, ...]]] = {}
    COMPONENT_NAMES: ClassVar[Dict[str, str]] = {}
    MIXED_UNITS: ClassVar[Dict[str, str]] = {"W": "the law's state: for 'adaptive' [vf (m/s), zf (N), m_hat (kg)]"}
    PLANT: ClassVar[str] = "single_link"

    t: np.ndarray
    x: np.ndarray
    theta: np.ndarray = field(default_factory=_not_recorded)
    dtheta: np.ndarray = field(default_factory=_not_recorded)
    w: np.ndarray = field(default_factory=_not_recorded)
    tip: np.ndarray = field(default_factory=_not_recorded)
    tip_velocity: np.ndarray = field(default_factory=_not_recorded)
    tau: np.ndarray = field(default_factory=_not_recorded)
    f: np.ndarray = field(default_factory=_not_recorded)
    payload: np.ndarray = field(default_factory=_not_recorded)
    E: np.ndarray = field(default_factory=_not_recorded)
    m_hat: np.ndarray = field(default_factory=_not_recorded)
    W: np.ndarray = field(default_factory=_not_recorded)
    V: np.ndarray = field(default_factory=_not_recorded)
    dissipation: np.ndarray = field(default_factory=_not_recorded)
    disturbance_power: np.ndarray = field(default_factory=_not_recorded)
    config: Any = None
    diagnostics: Dict[str, Any] = field(default_factory=dict)

    @staticmethod
    def _sizes(config: Any) -> Dict[str, int]:
        return {"x": config.N + 1}


