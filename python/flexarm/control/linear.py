"""The way back from a linear design: the fields of the built-in linear law (``controller.kind =
"linear"``, the [linear] section; docs/linear.md) from a python-control or SciPy system, matrices, or an
``.npz`` file.

:func:`linear_law` returns the configuration changes as a dict, ``cfg.replace(**linear_law(...))``:

    xc' = A xc + B (m - m_op),   u = u_op + C xc + D (m - m_op),

the controller's inputs ``m`` the plant's measurements (by name), its outputs the plant's inputs (by
name; those it does not name stay zero).  A python-control ``StateSpace`` brings its signal names along
(``inputs=['theta1', 'e1', …]``, ``outputs=['tau1', …]``); otherwise name them with ``measurements=``
and ``inputs=``.  ``at=`` a :class:`~flexarm.analysis.LinearModel` takes the operating point from it
(``m_op``: its outputs at the point, ``u_op``: its inputs).  The law is continuous: a discrete-time
system is refused (sampled control, ``control.period > 0``, samples the continuous law).
"""
from __future__ import annotations

import os
from typing import Any, Dict, List, Optional, Sequence

import numpy as np

__all__ = ["linear_law", "save_linear_law"]

_KEYS = ("A", "B", "C", "D", "x0", "m_op", "u_op")


def _labels(system: Any, which: str) -> Optional[List[str]]:
    names = getattr(system, f"{which}_labels", None)
    if not names:
        return None
    names = [str(n) for n in names]
    default = {"input": "u", "output": "y", "state": "x"}[which]
    if all(n == f"{default}[{k}]" for k, n in enumerate(names)):
        return None  # python-control's default names: no information
    return names


def _matrices(system: Any) -> Dict[str, np.ndarray]:
    if isinstance(system, (str, os.PathLike)):
        with np.load(os.fspath(system), allow_pickle=False) as f:
            out: Dict[str, Any] = {k: np.asarray(f[k]) for k in f.files}
        return out
    if isinstance(system, dict):
        return {k: v for k, v in system.items()}
    for name in ("A", "B", "C", "D"):
        if not hasattr(system, name):
            raise TypeError(f"system has the wrong type ({type(system).__name__}): expected a python-control or "
                            "scipy.signal StateSpace, a dict of matrices, or the path of an .npz file")
    dt = getattr(system, "dt", None)
    if dt not in (None, 0, False) and not (isinstance(dt, float) and dt == 0.0):
        raise ValueError(f"system.dt = {dt!r}: a discrete-time controller cannot be the linear law, which is "
                         "continuous; design it in continuous time (control.period > 0 samples the continuous law)")
    return {k: np.asarray(getattr(system, k), dtype=float) for k in ("A", "B", "C", "D")}


def _shaped(mats: Dict[str, Any], key: str, rows: Optional[int], cols: Optional[int]) -> np.ndarray:
    """mats[key] as a float array of the expected shape (zeros if absent; cols None: a vector; rows None
    for A: square), or a ValueError naming the matrix, the shape expected and the shape given."""
    if key not in mats or np.size(mats[key]) == 0:
        if rows is None:
            return np.zeros((0, 0))
        return np.zeros(rows) if cols is None else np.zeros((rows, cols))
    a = np.asarray(mats[key], dtype=float)
    if rows is None:  # A: square
        a = np.atleast_2d(a)
        ok = a.ndim == 2 and a.shape[0] == a.shape[1]
        want = "square (nx x nx)"
    elif cols is None:
        a = a.reshape(-1) if a.size == rows else a
        ok, want = a.shape == (rows,), f"{rows} entries"
    else:
        a = a.reshape(rows, cols) if a.size == rows * cols and a.ndim <= 2 and rows * cols > 0 else a
        ok, want = a.shape == (rows, cols), f"{rows} x {cols}"
    if not ok:
        raise ValueError(f"{key} has shape {a.shape}: expected {want}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{key} holds non-finite entries: expected finite numbers")
    return a


def linear_law(system: Any = None, *, measurements: Optional[Sequence[str]] = None,
               inputs: Optional[Sequence[str]] = None, at: Any = None, plant: Optional[str] = None,
               **matrices: Any) -> Dict[str, Any]:
    """The configuration changes that make ``system`` the law: ``{"controller.kind": "linear",
    "linear.measurements": [...], "linear.A": ..., ...}`` (see the module docstring).

    ``system``: a python-control or ``scipy.signal`` StateSpace (continuous), a dict of matrices, or the
    path of an ``.npz`` file (keys ``A``, ``B``, ``C``, ``D``, optionally ``x0``, ``m_op``, ``u_op``,
    ``measurements``, ``inputs``); or None and the matrices as keywords (``D=`` alone: a static law).
    ``measurements``, ``inputs``: the names of the system's inputs and outputs (default: its labels, or
    the .npz file's); ``at``: a LinearModel whose operating point gives ``m_op`` and ``u_op``;
    ``plant``: the plant kind (default: ``at``'s, else ``"two_link"``), whose inputs order the rows.
    """
    from .. import _core

    mats: Dict[str, Any] = {} if system is None else _matrices(system)
    unknown = [k for k in matrices if k not in _KEYS]
    if unknown:
        raise TypeError(f"linear_law() got unexpected keyword {', '.join(map(repr, unknown))}: expected "
                        f"{', '.join(_KEYS)}, measurements, inputs, at, plant")
    mats.update({k: v for k, v in matrices.items() if v is not None})
    if measurements is None:
        measurements = ([str(n) for n in mats.pop("measurements")] if "measurements" in mats
                        else _labels(system, "input"))
    else:
        mats.pop("measurements", None)
    if inputs is None:
        inputs = [str(n) for n in mats.pop("inputs")] if "inputs" in mats else _labels(system, "output")
    else:
        mats.pop("inputs", None)
    stored = mats.pop("plant", None)
    kind = plant or (at.plant if at is not None else (str(stored) if stored is not None else "two_link"))
    if kind not in _core.PLANTS:
        raise ValueError(f"plant = {kind!r} is not valid: expected one of {', '.join(map(repr, _core.PLANTS))}")
    plant_inputs = [i[0] for i in _core.PLANTS[kind]["inputs"]]
    if measurements is None:
        raise ValueError("the system's inputs have no names: give measurements=[...] (the plant's measurement "
                         "names the law reads, in the order of the system's inputs)")
    measurements = list(measurements)
    inputs = list(plant_inputs if inputs is None else inputs)
    bad = [n for n in inputs if n not in plant_inputs]
    if bad:
        raise ValueError(f"inputs {', '.join(map(repr, bad))} are not inputs of plant.kind = {kind!r}: expected some "
                         f"of {', '.join(plant_inputs)}")
    nm, nu = len(measurements), len(inputs)
    A = _shaped(mats, "A", None, None)
    nx = A.shape[0]
    B = _shaped(mats, "B", nx, nm)
    C = _shaped(mats, "C", nu, nx)
    D = _shaped(mats, "D", nu, nm)
    rows = [plant_inputs.index(n) for n in inputs]
    C_full, D_full = np.zeros((len(plant_inputs), nx)), np.zeros((len(plant_inputs), nm))
    C_full[rows], D_full[rows] = C, D
    u_op = np.zeros(len(plant_inputs))
    m_op = np.zeros(nm)
    if at is not None:
        missing = [n for n in measurements if n not in at.outputs]
        if missing:
            raise ValueError(f"at has no output {', '.join(map(repr, missing))}: linearize with these outputs")
        m_op = np.array([at.y0[at.outputs.index(n)] for n in measurements])
        u_op = np.array([at.u0[at.inputs.index(n)] for n in plant_inputs])
    if "m_op" in mats:
        m_op = _shaped(mats, "m_op", nm, None)
    if "u_op" in mats:
        given = np.asarray(mats["u_op"], dtype=float).reshape(-1)
        if given.size == len(plant_inputs):
            u_op = given
        elif given.size == nu:
            u_op[rows] = given
        else:
            raise ValueError(f"u_op has {given.size} entries: expected {nu} (the system's outputs) or "
                             f"{len(plant_inputs)} (the plant's inputs {', '.join(plant_inputs)})")
    x0 = _shaped(mats, "x0", nx, None) if "x0" in mats else np.zeros(nx)
    out: Dict[str, Any] = {"controller.kind": "linear", "linear.measurements": measurements,
                           "linear.A": A.tolist(), "linear.B": B.tolist(), "linear.C": C_full.tolist(),
                           "linear.D": D_full.tolist() if nm else [], "linear.x0": x0.tolist(),
                           "linear.m_op": m_op.tolist(), "linear.u_op": u_op.tolist()}
    if nx == 0:
        out["linear.B"], out["linear.C"] = [], []
    return out


def save_linear_law(path: str, law: Dict[str, Any], plant: str = "two_link") -> None:
    """Write the changes :func:`linear_law` returned (for a configuration of plant ``plant``) as an
    ``.npz`` file that ``linear_law(path)`` reads back."""
    from .. import _core

    arrays = {k: np.asarray(law[f"linear.{k}"], dtype=float) for k in _KEYS}
    np.savez(path, measurements=np.array(law["linear.measurements"], dtype=str),
             inputs=np.array([i[0] for i in _core.PLANTS[plant]["inputs"]], dtype=str), plant=np.array(plant),
             **arrays)
