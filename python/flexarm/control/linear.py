"""The way back from a linear design: the fields of the built-in linear law (``controller.kind =
"linear"``, the [linear] section; docs/linear.md) from a python-control or SciPy system, matrices, or an
``.npz`` file.

:func:`linear_law` returns the configuration changes as a dict, ``cfg.replace(**linear_law(...))``:

    xc' = A xc + B (m - m_op),   u = u_op + C xc + D (m - m_op),

the controller's inputs ``m`` the plant's measurements (by name), its outputs the plant's inputs (by
name; those it does not name stay zero).  A python-control ``StateSpace`` brings its signal names along
(``inputs=['theta1', 'e1', …]``, ``outputs=['tau1', …]``); otherwise name them with ``measurements=``
and ``inputs=``.  ``at=`` a :class:`~flexarm.analysis.LinearModel` takes the operating point from it
(``m_op``: its outputs at the point, ``u_op``: its inputs).  A discrete-time system (python-control's
``dt > 0``, or ``dt`` in a dict or file) becomes a discrete law, ``linear.dt = dt``,

    xc[k+1] = A xc[k] + B (m[k] - m_op),   u[k] = u_op + C xc[k] + D (m[k] - m_op),

which runs at the control period: ``control.period`` must equal ``dt``.
"""
from __future__ import annotations

import os
from typing import Any, Dict, List, Optional, Sequence

import numpy as np

__all__ = ["linear_law", "save_linear_law"]

_KEYS = ("A", "B", "C", "D", "x0", "m_op", "u_op")
_NAME_KEYS = ("measurements", "inputs", "plant", "dt")
#: The most states a linear law may have (as for a law of your own: flexarm.controllers.MAX_STATE).
MAX_STATES = 1000


def _labels(system: Any, which: str) -> Optional[List[str]]:
    names = getattr(system, f"{which}_labels", None)
    if not names:
        return None
    names = [str(n) for n in names]
    default = {"input": "u", "output": "y", "state": "x"}[which]
    if all(n == f"{default}[{k}]" for k, n in enumerate(names)):
        return None  # python-control's default names: no information
    return names


def _load(path: Any) -> Dict[str, Any]:
    name = os.fspath(path)
    try:
        with np.load(name, allow_pickle=False) as f:
            if not hasattr(f, "files"):
                raise ValueError("not an .npz archive")
            return {k: np.asarray(f[k]) for k in f.files}
    except (OSError, ValueError, EOFError, TypeError, AttributeError) as err:
        raise ValueError(f"{name}: not a linear law's .npz file (save_linear_law writes one): {err}") from None


def _matrices(system: Any) -> Dict[str, Any]:
    if isinstance(system, (str, os.PathLike)):
        mats = _load(system)
    elif isinstance(system, dict):
        mats = dict(system)
    else:
        for name in ("A", "B", "C", "D"):
            if not hasattr(system, name):
                raise TypeError(f"system has the wrong type ({type(system).__name__}): expected a python-control "
                                "or scipy.signal StateSpace, a dict of matrices, or the path of an .npz file")
        out = {k: getattr(system, k) for k in ("A", "B", "C", "D")}
        dt = getattr(system, "dt", None)
        if dt is True:
            raise ValueError("system.dt = True: a discrete-time system of unspecified sample time; give it its "
                             "sample time (dt = control.period, s)")
        if dt not in (None, 0, False):
            out["dt"] = dt
        return out
    unknown = [k for k in mats if k not in _KEYS + _NAME_KEYS]
    if unknown:
        raise ValueError(f"unknown entries {', '.join(map(repr, sorted(unknown)))} in the system: expected "
                         f"{', '.join(_KEYS + _NAME_KEYS)}")
    return mats


def _name_list(what: str, value: Any) -> List[str]:
    """A list of distinct names from a name, a sequence or a 1-d string array."""
    if isinstance(value, str):
        return [value]
    a = np.asarray(value)
    if a.ndim != 1 or (a.size and a.dtype.kind not in "US" and not all(isinstance(v, str) for v in a.tolist())):
        raise ValueError(f"{what} = {value!r} is not valid: expected a list of names (strings)")
    names = [str(v) for v in a.tolist()]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise ValueError(f"{what}: {', '.join(map(repr, twice))} given twice: expected each name once")
    return names


def _shaped(mats: Dict[str, Any], key: str, rows: Optional[int], cols: Optional[int]) -> np.ndarray:
    """mats[key] as a float array of the expected shape (zeros if absent; cols None: a vector; rows None
    for A: square).  Only a vector or a number is reshaped, never a matrix of another shape."""
    if key not in mats or np.size(mats[key]) == 0:
        if rows is None:
            return np.zeros((0, 0))
        return np.zeros(rows) if cols is None else np.zeros((rows, cols))
    raw = np.asarray(mats[key])
    if raw.dtype.kind not in "iuf" or raw.dtype == bool:
        raise ValueError(f"{key} = {mats[key]!r} is not valid: expected real numbers, got dtype {raw.dtype}")
    a = raw.astype(float)
    if rows is None:  # A: square
        ok, want = a.ndim == 2 and a.shape[0] == a.shape[1], "square (nx x nx)"
    elif cols is None:
        a = a.reshape(-1) if a.ndim <= 1 else a
        ok, want = a.shape == (rows,), f"{rows} entries"
    else:
        if a.ndim <= 1 and a.size == rows * cols:  # a row or a column written flat
            a = a.reshape(rows, cols)
        ok, want = a.shape == (rows, cols), f"{rows} x {cols}"
    if not ok:
        raise ValueError(f"{key} has shape {raw.shape}: expected {want}")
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
    ``measurements``, ``inputs``, ``plant``); or None and the matrices as keywords (``D=`` alone: a static
    law; ``A=`` needs ``B=`` and ``C=``).  ``measurements``, ``inputs``: the names of the system's inputs
    and outputs (default: its labels, or the .npz file's; without names the outputs are the plant's
    inputs in its order); ``at``: a LinearModel whose operating point gives ``m_op`` and ``u_op``;
    ``plant``: the plant kind (default: ``at``'s, the file's, else ``"two_link"``).
    """
    from .. import _core
    from ..plants import DEFAULT_PLANT

    mats: Dict[str, Any] = {} if system is None else _matrices(system)
    unknown = [k for k in matrices if k not in _KEYS]
    if unknown:
        raise TypeError(f"linear_law() got unexpected keyword {', '.join(map(repr, unknown))}: expected "
                        f"{', '.join(_KEYS)}, measurements, inputs, at, plant")
    mats.update({k: v for k, v in matrices.items() if v is not None})
    if at is not None and not all(hasattr(at, k) for k in ("plant", "outputs", "y0", "inputs", "u0")):
        raise TypeError(f"at has the wrong type ({type(at).__name__}): expected a flexarm.analysis.LinearModel "
                        "(its operating point)")
    stored = mats.pop("plant", None)
    kind = plant or (at.plant if at is not None else (str(np.asarray(stored)) if stored is not None else DEFAULT_PLANT))
    if kind not in _core.PLANTS:
        raise ValueError(f"plant = {kind!r} is not valid: expected one of {', '.join(map(repr, _core.PLANTS))}")
    plant_inputs = [i[0] for i in _core.PLANTS[kind]["inputs"]]
    read = measurements if measurements is not None else mats.get("measurements", _labels(system, "input"))
    drive = inputs if inputs is not None else mats.get("inputs", _labels(system, "output"))
    mats.pop("measurements", None)
    mats.pop("inputs", None)
    dt = _sample_time(mats.pop("dt", 0.0))
    if read is None:
        raise ValueError("the system's inputs have no names: give measurements=[...] (the plant's measurement "
                         "names the law reads, in the order of the system's inputs)")
    names = _name_list("measurements", read)
    outs = _name_list("inputs", drive) if drive is not None else list(plant_inputs)
    bad = [n for n in outs if n not in plant_inputs]
    if bad:
        raise ValueError(f"inputs {', '.join(map(repr, bad))} are not inputs of plant.kind = {kind!r}: expected some "
                         f"of {', '.join(plant_inputs)}")
    nm, nu = len(names), len(outs)
    A = _shaped(mats, "A", None, None)
    nx = A.shape[0]
    if nx > MAX_STATES:
        raise ValueError(f"A has {nx} states: expected at most {MAX_STATES} (reduce the controller first, e.g. "
                         "control.balred or a modal truncation)")
    if nx and ("B" not in mats or "C" not in mats):
        raise ValueError("A is given without " + " and ".join(k for k in ("B", "C") if k not in mats)
                         + ": a dynamic law needs A, B and C")
    if not nx and "D" not in mats:
        raise ValueError("neither A nor D given: a static law needs D (inputs x measurements), a dynamic one A, B, C")
    def fitted(key: str, rows: int, cols: int) -> np.ndarray:
        try:
            return _shaped(mats, key, rows, cols)
        except ValueError as err:
            if drive is None and rows == nu and "shape" in str(err):
                raise ValueError(f"{err} (the system's outputs have no names, so they were taken as all the plant's "
                                 f"inputs {', '.join(plant_inputs)}: give inputs=[...])") from None
            raise
    B = _shaped(mats, "B", nx, nm)
    C = fitted("C", nu, nx)
    D = fitted("D", nu, nm)
    rows = [plant_inputs.index(n) for n in outs]
    C_full, D_full = np.zeros((len(plant_inputs), nx)), np.zeros((len(plant_inputs), nm))
    C_full[rows], D_full[rows] = C, D
    u_op = np.zeros(len(plant_inputs))
    m_op = np.zeros(nm)
    if at is not None:
        missing = [n for n in names if n not in at.outputs]
        if missing:
            raise ValueError(f"at has no output {', '.join(map(repr, missing))}: linearize with these outputs "
                             "(outputs=[...]) to take the operating point from it")
        m_op = np.array([at.y0[at.outputs.index(n)] for n in names])
        u_op = np.array([at.u0[at.inputs.index(n)] if n in at.inputs else 0.0 for n in plant_inputs])
    if "m_op" in mats:
        m_op = _shaped(mats, "m_op", nm, None)
    if "u_op" in mats:
        given = np.asarray(mats["u_op"])
        if given.size == len(plant_inputs):
            u_op = _shaped(mats, "u_op", len(plant_inputs), None)
        else:
            u_op[rows] = _shaped(mats, "u_op", nu, None)
    x0 = _shaped(mats, "x0", nx, None) if "x0" in mats else np.zeros(nx)
    out: Dict[str, Any] = {"controller.kind": "linear", "linear.measurements": names,
                           "linear.A": A.tolist(), "linear.B": B.tolist() if nx else [],
                           "linear.C": C_full.tolist() if nx else [], "linear.D": D_full.tolist(),
                           "linear.x0": x0.tolist(), "linear.m_op": m_op.tolist(), "linear.u_op": u_op.tolist(),
                           "linear.dt": dt}
    return out


def _sample_time(value: Any) -> float:
    """A discrete law's sample time (s) from a system's ``dt`` (0: continuous)."""
    a = np.asarray(value)
    if a.ndim != 0 or a.dtype.kind not in "iuf" or a.dtype.kind == "b":
        raise ValueError(f"dt = {value!r} is not valid: expected the sample time of a discrete system (s), or 0")
    dt = float(a)
    if not (dt >= 0 and np.isfinite(dt)):
        raise ValueError(f"dt = {dt!r} is out of range: expected 0 (continuous) or a sample time > 0 (s)")
    return dt


def save_linear_law(path: str, law: Dict[str, Any], plant: Optional[str] = None) -> None:
    """Write the changes :func:`linear_law` returned as an ``.npz`` file that ``linear_law(path)`` reads
    back; ``plant``: the plant the law is for (default: the plant whose number of inputs the law's rows
    have)."""
    from .. import _core

    missing = [f"linear.{k}" for k in _KEYS + ("measurements",) if f"linear.{k}" not in law]
    if missing:
        raise ValueError(f"law lacks {', '.join(missing)}: expected what linear_law() returns")
    rows = len(law["linear.u_op"])
    fits = [k for k, v in _core.PLANTS.items() if len(v["inputs"]) == rows]
    if plant is None:
        if len(fits) != 1:
            raise ValueError(f"the law has {rows} input rows, which fits plant kinds {fits or 'none'}: give plant=")
        plant = fits[0]
    if plant not in _core.PLANTS:
        raise ValueError(f"plant = {plant!r} is not valid: expected one of {', '.join(map(repr, _core.PLANTS))}")
    if plant not in fits:
        raise ValueError(f"the law has {rows} input rows: plant.kind = {plant!r} has "
                         f"{len(_core.PLANTS[plant]['inputs'])} inputs")
    arrays: Dict[str, Any] = {k: np.asarray(law[f"linear.{k}"], dtype=float) for k in _KEYS}
    arrays.update(dt=np.asarray(float(law.get("linear.dt", 0.0))),
                  measurements=np.array(law["linear.measurements"], dtype=str),
                  inputs=np.array([i[0] for i in _core.PLANTS[plant]["inputs"]], dtype=str), plant=np.array(plant))
    np.savez(path, **arrays)
