"""The file mechanics of :mod:`flexarm.results`: atomic writes (a killed write never leaves a half-written
file, and the next write removes what a killed one left), netCDF unpacking, the diagnostics' JSON, and
how old a file is (the record fields it predates)."""
from __future__ import annotations

import json
import os
import socket
import tempfile
from typing import Any, Callable, Dict, Optional, Tuple

import numpy as np


def _diagnostics(name: str, text: str) -> Dict[str, Any]:
    try:
        diag = json.loads(text)
    except ValueError as err:
        raise ValueError(f"{name}: diagnostics_json is not valid JSON ({err})") from None
    if not isinstance(diag, dict):
        raise ValueError(f"{name}: diagnostics_json holds a {type(diag).__name__}, expected a JSON object")
    return diag


def _unpack(name: str, key: str, raw: np.ndarray, attrs: Dict[str, Any]) -> np.ndarray:
    """A netCDF variable read raw (``decode_cf=False``) as its values: packed ones (``scale_factor``,
    ``add_offset``, ``_Unsigned``) unpacked in float64, ``_FillValue``/``missing_value`` as NaN."""
    packed = "scale_factor" in attrs or "add_offset" in attrs
    raw = np.asarray(raw)
    if packed and raw.dtype.kind not in "iuf":
        raise ValueError(f"{name}: {key} has dtype {raw.dtype} with scale_factor/add_offset, expected "
                         "packed numbers")
    fills = [np.asarray(attrs[a]).ravel() for a in ("_FillValue", "missing_value") if a in attrs]
    if str(attrs.get("_Unsigned", "")).lower() == "true" and raw.dtype.kind == "i":
        unsigned = raw.dtype.str.replace("i", "u")
        raw = raw.view(unsigned)
        fills = [f.astype(raw.dtype.str.replace("u", "i")).view(unsigned) if f.dtype.kind == "i" else f for f in fills]
    missing = np.zeros(raw.shape, dtype=bool)
    if raw.dtype.kind in "iuf":
        for fill in fills:
            if fill.dtype.kind not in "iuf":
                raise ValueError(f"{name}: {key} has the fill value {fill.tolist()!r}, expected a number")
            for value in fill:
                if not np.isnan(value):
                    missing |= raw == value
    if not packed and (raw.dtype.kind != "f" or not missing.any()):
        return raw  # as stored (a type other than float64 is refused by _check_arrays, naming it)
    values = raw.astype(np.float64) if packed else raw.copy()
    for attr, op in (("scale_factor", np.multiply), ("add_offset", np.add)):
        if attr in attrs:
            factor = np.asarray(attrs[attr]).ravel()
            if factor.size != 1 or factor.dtype.kind not in "iuf" or not np.isfinite(factor[0]):
                raise ValueError(f"{name}: {key} has {attr} = {np.asarray(attrs[attr]).tolist()!r}, expected one "
                                 "finite number")
            op(values, np.float64(factor[0]), out=values)
    values[missing] = np.nan
    return values


def _write_atomically(path: str, ext: str, write: Callable[[Any], Any]) -> None:
    """``write(handle)`` into a temporary file beside ``path``, then rename it to ``path``: a failed or
    killed write never leaves a half-written ``path`` (the part a killed one leaves is removed by the
    next write into that directory)."""
    directory = os.path.dirname(os.path.abspath(path))
    _remove_stale_parts(directory)
    fd, tmp = tempfile.mkstemp(prefix=_part_prefix(), suffix=f"{ext}.part", dir=directory)
    try:
        with os.fdopen(fd, "wb") as handle:
            write(handle)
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


def _part_prefix() -> str:
    """Temporary files of a save: ``.flexarm-<host>-<pid>-``, so that a later save can tell a part
    left by a killed process (same host, no such process) from one being written."""
    host = "".join(c for c in socket.gethostname() if c.isalnum())[:32] or "host"
    return f".flexarm-{host}-{os.getpid()}-"


def _remove_stale_parts(directory: str) -> None:
    """Remove the ``.npz.part`` (``.mat.part``) files that saves killed on this host left in ``directory``."""
    host = _part_prefix().split("-")[1]
    try:
        names = os.listdir(directory)
    except OSError:
        return
    for entry in names:
        if not (entry.startswith(f".flexarm-{host}-") and entry.endswith((".npz.part", ".mat.part"))):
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


#: Fields that files written before they were recorded lack, each with a key of the [time] section that
#: is as old as the field or older (a file whose saved configuration lacks that key predates the record
#: field), or None for a field that came without a new key (a file of any configuration may lack it):
#: loaded as NaN (not known), not refused.
ADDED_LATER: Dict[str, Optional[str]] = {"dissipation": "record", "disturbance_power": "record",
                                         "root_moment": "newton", "tip_moment": None, "tip_rotation_rate": None}


def _older(toml_text: str) -> Tuple[str, ...]:
    """The fields of :data:`ADDED_LATER` a file may lack (read as NaN, not known): those whose companion
    [time] key its saved configuration lacks (all of them for a configuration that cannot be read), and
    those that came without a key (None), which any file may lack; a newer file lacking a field with a
    key is damaged."""
    from .config_fields import parse_toml
    from .errors import ConfigError

    try:
        time = parse_toml(toml_text).get("time", {})
    except ConfigError:
        return tuple(ADDED_LATER)
    if not isinstance(time, dict):
        return tuple(ADDED_LATER)
    return tuple(k for k, key in ADDED_LATER.items() if key is None or key not in time)
