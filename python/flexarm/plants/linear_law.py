"""The NumPy twin of the built-in linear law of every plant, ``controller.kind = "linear"``
(cpp/src/control/linear_law.cpp; docs/linear.md):

    xc' = A xc + B (m - m_op),   u = u_op + C xc + D (m - m_op),

on the measurements named in the [linear] section (the plant's published ones).  The plants' twins
build one :class:`LinearLaw` per model and call :meth:`LinearLaw.evaluate` with their measurement vector.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping, Sequence, Tuple

import numpy as np

__all__ = ["LinearLaw"]


def _matrix(value: Any, rows: int, cols: int) -> np.ndarray:
    a = np.zeros((rows, cols))
    if len(value):
        a[:, :] = np.asarray(value, dtype=float).reshape(rows, cols)
    return a


def _vector(value: Any, n: int) -> np.ndarray:
    return np.asarray(value, dtype=float).reshape(n) if len(value) else np.zeros(n)


@dataclass(frozen=True, eq=False)
class LinearLaw:
    """The linear law of a [linear] section on a plant with measurements ``names`` and ``inputs`` inputs."""

    idx: np.ndarray   # the position of each read measurement in the plant's measurement vector
    A: np.ndarray     # nx x nx
    B: np.ndarray     # nx x nm
    C: np.ndarray     # nu x nx
    D: np.ndarray     # nu x nm
    x0: np.ndarray    # nx
    m_op: np.ndarray  # nm
    u_op: np.ndarray  # nu
    dt: float = 0.0   # > 0: a discrete law of this sample time (its rate carries x to A x + B dm in dt)

    @classmethod
    def from_section(cls, section: Mapping[str, Any], names: Sequence[str], inputs: int) -> "LinearLaw":
        """From the [linear] section (a mapping of its fields, validated) of a plant whose measurement
        vector is ``names``."""
        read = list(section.get("measurements", ()))
        missing = [m for m in read if m not in names]
        if missing or not read:
            raise ValueError(f"linear.measurements = {read!r}: expected names among {', '.join(names)}")
        nx, nm = len(section.get("A", ())), len(read)
        return cls(idx=np.array([list(names).index(m) for m in read], dtype=int),
                   A=_matrix(section.get("A", ()), nx, nx), B=_matrix(section.get("B", ()), nx, nm),
                   C=_matrix(section.get("C", ()), inputs, nx), D=_matrix(section.get("D", ()), inputs, nm),
                   x0=_vector(section.get("x0", ()), nx), m_op=_vector(section.get("m_op", ()), nm),
                   u_op=_vector(section.get("u_op", ()), inputs), dt=float(section.get("dt", 0.0)))

    @property
    def state_size(self) -> int:
        return int(self.A.shape[0])

    def evaluate(self, m: np.ndarray, x: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """(u, xc') at the plant's measurement vector ``m`` and the law's state ``x``."""
        dm = np.asarray(m, dtype=float)[self.idx] - self.m_op
        x = np.asarray(x, dtype=float)
        nxt = self.A @ x + self.B @ dm
        return self.u_op + self.C @ x + self.D @ dm, (nxt - x) / self.dt if self.dt > 0 else nxt
