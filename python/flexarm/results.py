"""Recorded time series of one simulation, shared by the C++ core and the NumPy twin.

A :class:`Results` holds one row per record (every ``time.record_every`` seconds) and the run
diagnostics.  It saves to and loads from a single ``.npz`` file that any NumPy-aware tool opens; the
configuration is embedded as TOML text (``config_toml``) and the diagnostics as JSON text
(``diagnostics_json``), so a saved file is self-describing and can be re-run.
"""
from __future__ import annotations

import json
import os
import socket
import tempfile
import zipfile
from dataclasses import dataclass, field
from typing import Any, ClassVar, Dict

import numpy as np

#: Names and meaning of the recorded arrays (shape in terms of n rows, N1/N2 cells, K neurons).
FIELDS: Dict[str, str] = {
    "t": "time (s), shape (n,)",
    "theta": "joint angles θ1, θ2 (rad), θ2 relative to link 1, shape (n, 2)",
    "dtheta": "joint rates θ̇1, θ̇2 (rad/s), shape (n, 2)",
    "x1": "node positions of link 1 (m), shape (N1+1,)",
    "x2": "node positions of link 2 (m), shape (N2+1,)",
    "u1": "deflection u1(x, t) of link 1 on all nodes (m), shape (n, N1+1)",
    "u2": "deflection u2(x, t) of link 2 on all nodes (m), shape (n, N2+1)",
    "tip": "tip deflections u1(L1), u2(L2) (m), shape (n, 2)",
    "tip_velocity": "absolute tip velocities ż1E, ż2E (m/s), eq. (5)-(6), shape (n, 2)",
    "tau": "joint torques τ1, τ2 (N m), eq. (31)-(32), shape (n, 2)",
    "f": "tip forces f1, f2 (N), eq. (33)-(34), shape (n, 2)",
    "a": "true uncertain function a(t) (kg), eq. (17), shape (n,)",
    "a_hat": "controller's estimate â(t) (kg), eq. (37), shape (n,)",
    "W": "RBF weights (kg), eq. (41), shape (n, K)",
    "b": "b1, b2 of eq. (18)-(19), shape (n, 2)",
    "V": "Lyapunov function (65)-(68) without its network terms (J), shape (n,)",
}


@dataclass
class Results:
    """Time series of one run (see :data:`FIELDS` for every array) plus ``config`` and ``diagnostics``.

    The recorded fields, their order and units are the core's (``flexarm._core.RECORD_FIELDS``;
    :data:`FIELDS` is checked against it by the tests).

    ``diagnostics`` holds: integrator, dt, steps, stability_limit (the explicit scheme's limit in s, when
    it was computed by ``Simulator.stability_limit()`` before the run ended; else None),
    newton_iterations, jacobian_updates, max_newton_iterations, wall_time (s), backend, controller
    (the law's name) and, from the compiled core, controller_uses_oracle (whether the law reads a(t)).
    """

    #: The recorded arrays and their meaning (the module's :data:`FIELDS`).
    FIELDS: ClassVar[Dict[str, str]] = FIELDS

    t: np.ndarray
    theta: np.ndarray
    dtheta: np.ndarray
    x1: np.ndarray
    x2: np.ndarray
    u1: np.ndarray
    u2: np.ndarray
    tip: np.ndarray
    tip_velocity: np.ndarray
    tau: np.ndarray
    f: np.ndarray
    a: np.ndarray
    a_hat: np.ndarray
    W: np.ndarray
    b: np.ndarray
    V: np.ndarray
    config: Any = None
    diagnostics: Dict[str, Any] = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.t.shape[0])

    def __repr__(self) -> str:
        span = f"t = {self.t[0]:g} … {self.t[-1]:g} s" if len(self) else "empty"
        return (f"Results({len(self)} records, {span}, "
                f"backend={self.diagnostics.get('backend')!r}, "
                f"integrator={self.diagnostics.get('integrator')!r})")

    def arrays(self) -> Dict[str, np.ndarray]:
        """The recorded arrays by name (no copies)."""
        return {name: getattr(self, name) for name in FIELDS}

    # ------------------------------------------------------------------ persistence
    def save(self, path: "str | os.PathLike[str]") -> str:
        """Write a ``.npz`` file atomically (temporary file, then rename); returns the path written.

        The file holds every array of :data:`FIELDS`, ``config_toml`` (the configuration as TOML text)
        and ``diagnostics_json``.  ``numpy.load(path)`` opens it without flexarm.
        """
        path = os.fspath(path)
        if not path.endswith(".npz"):
            path += ".npz"
        payload = dict(self.arrays())
        payload["config_toml"] = np.array(self.config.to_toml() if self.config is not None else "")
        payload["diagnostics_json"] = np.array(json.dumps(self.diagnostics, default=_jsonable))
        directory = os.path.dirname(os.path.abspath(path))
        _remove_stale_parts(directory)
        fd, tmp = tempfile.mkstemp(prefix=_part_prefix(), suffix=".npz.part", dir=directory)
        try:
            with os.fdopen(fd, "wb") as handle:
                np.savez_compressed(handle, **payload)
                handle.flush()
                os.fsync(handle.fileno())
            umask = os.umask(0)
            os.umask(umask)
            os.chmod(tmp, 0o666 & ~umask)  # mkstemp creates 0600; give the file the usual mode
            os.replace(tmp, path)
        except BaseException:
            if os.path.exists(tmp):
                os.unlink(tmp)
            raise
        return path

    @classmethod
    def load(cls, path: "str | os.PathLike[str]") -> "Results":
        """Read a file written by :meth:`save`.

        Raises ``ValueError`` naming the file and the damage: not a ``.npz`` (zip) file, a single
        ``.npy`` array, a missing or non-numeric array, an array whose shape does not match the
        others' (or the configuration's grid), diagnostics that are not a JSON object; a damaged
        configuration raises :class:`flexarm.ConfigError`.
        """
        from .config import Config, ConfigError

        name = os.fspath(path)
        if not zipfile.is_zipfile(name):
            with open(name, "rb") as fh:
                head = fh.read(6)
            kind = "a single NumPy array (.npy)" if head == b"\x93NUMPY" else "not a .npz (zip) file"
            raise ValueError(f"{name} is not a flexarm results file: {kind}; expected a .npz written by "
                             "Results.save or `flexarm run`")
        try:
            with np.load(name, allow_pickle=False) as data:
                missing = [k for k in FIELDS if k not in data.files]
                if missing:
                    raise ValueError(f"{name} is not a flexarm results file: missing {missing}")
                arrays = {k: np.array(data[k]) for k in FIELDS}
                toml_text = str(data["config_toml"]) if "config_toml" in data.files else ""
                diag_text = str(data["diagnostics_json"]) if "diagnostics_json" in data.files else "{}"
        except (zipfile.BadZipFile, EOFError, OSError) as err:
            raise ValueError(f"{name} is a damaged .npz file ({type(err).__name__}: {err})") from None
        except ValueError as err:
            if "pickle" in str(err):  # an object array: not written by save(), never unpickled
                raise ValueError(f"{name} is not a flexarm results file: it holds Python objects "
                                 "(pickled data), which flexarm never writes nor loads") from None
            raise
        try:
            diag = json.loads(diag_text)
        except ValueError as err:
            raise ValueError(f"{name}: diagnostics_json is not valid JSON ({err})") from None
        if not isinstance(diag, dict):
            raise ValueError(f"{name}: diagnostics_json holds a {type(diag).__name__}, expected a JSON "
                             "object")
        try:
            config = Config.from_toml(toml_text) if toml_text else None
        except ConfigError as err:
            raise ConfigError(f"{name}: config_toml: {err}", err.field) from None
        _check_shapes(name, arrays, config)
        return cls(**arrays, config=config, diagnostics=diag)


def _check_shapes(name: str, arrays: Dict[str, np.ndarray], config: Any) -> None:
    """Every array numeric and of the shape :data:`FIELDS` gives it, for one n, N1, N2 and K."""
    for key, value in arrays.items():
        if value.dtype.kind not in "fiu":
            raise ValueError(f"{name}: {key} has dtype {value.dtype}, expected numbers")
    n = arrays["t"].shape[0] if arrays["t"].ndim == 1 else -1
    if n < 0:
        raise ValueError(f"{name}: t has shape {arrays['t'].shape}, expected (n,)")
    nodes1, nodes2 = arrays["x1"].shape[:1] or (0,), arrays["x2"].shape[:1] or (0,)
    if config is not None:
        nodes1, nodes2 = (config.N1 + 1,), (config.N2 + 1,)
    K = arrays["W"].shape[1] if arrays["W"].ndim == 2 else -1   # the law's network (0: none)
    expected = {"t": (n,), "theta": (n, 2), "dtheta": (n, 2), "x1": nodes1, "x2": nodes2,
                "u1": (n, *nodes1), "u2": (n, *nodes2), "tip": (n, 2), "tip_velocity": (n, 2),
                "tau": (n, 2), "f": (n, 2), "a": (n,), "a_hat": (n,), "W": (n, K), "b": (n, 2), "V": (n,)}
    assert set(expected) == set(FIELDS)
    for key, shape in expected.items():
        if arrays[key].shape != shape:
            where = " (the configuration's grid)" if config is not None and key in ("x1", "x2", "u1", "u2") else ""
            raise ValueError(f"{name}: {key} has shape {arrays[key].shape}, expected {shape} for {n} "
                             f"records{where}")


def _part_prefix() -> str:
    """Temporary files of a save: ``.flexarm-<host>-<pid>-``, so that a later save can tell a part
    left by a killed process (same host, no such process) from one being written."""
    host = "".join(c for c in socket.gethostname() if c.isalnum())[:32] or "host"
    return f".flexarm-{host}-{os.getpid()}-"


def _remove_stale_parts(directory: str) -> None:
    """Remove the ``.npz.part`` files that saves killed on this host left in ``directory``."""
    host = _part_prefix().split("-")[1]
    try:
        names = os.listdir(directory)
    except OSError:
        return
    for entry in names:
        if not (entry.startswith(f".flexarm-{host}-") and entry.endswith(".npz.part")):
            continue
        try:
            pid = int(entry.split("-")[2])
        except (IndexError, ValueError):
            continue
        if pid == os.getpid() or _alive(pid):
            continue
        try:
            os.unlink(os.path.join(directory, entry))
        except OSError:
            pass


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OSError):
        return True  # someone else's process, or cannot tell: keep its file
    return True


def _jsonable(value: Any) -> Any:
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"cannot serialise {type(value).__name__}")
