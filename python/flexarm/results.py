"""Recorded time series of one simulation, shared by the C++ core and the NumPy twin.

A :class:`Results` holds one row per record (every ``time.record_every`` seconds) and the run
diagnostics.  It saves to and loads from a single ``.npz`` file that any NumPy-aware tool opens; the
configuration is embedded as TOML text (``config_toml``) and the diagnostics as JSON text
(``diagnostics_json``), so a saved file is self-describing and can be re-run.  It also writes netCDF
(CF conventions, :meth:`Results.to_netcdf`, read back by :meth:`Results.load`) and MATLAB ``.mat``
files (:meth:`Results.to_mat`).  A loaded file is checked against :data:`SCHEMA` (dtypes, shapes,
times) before a :class:`Results` is made of it.
"""
from __future__ import annotations

import json
import os
import zipfile
import zlib
from dataclasses import dataclass, field
from typing import Any, ClassVar, Dict, Iterator, Mapping, Tuple

import numpy as np

from .results_io import ADDED_LATER, _diagnostics, _jsonable, _older, _unpack, _write_atomically  # noqa: F401

#: The recorded arrays: dimensions (``t`` records, ``x1``/``x2`` nodes, ``joint``, ``link``,
#: ``b_entry`` (b1, b2), ``state`` (the law's state: the RBF weights for ``rbf``)), unit, symbol and meaning.
#: The one schema of a record on the Python side (the core's is ``flexarm._core.RECORD_FIELDS``; the
#: tests check the two against each other); :data:`FIELDS`, :meth:`Results.to_xarray` and
#: :meth:`Results.to_dataframe` are generated from it.
SCHEMA: Dict[str, Tuple[Tuple[str, ...], str, str, str]] = {
    "t": (("t",), "s", "t", "time"),
    "theta": (("t", "joint"), "rad", "θ", "joint angles θ1, θ2, θ2 relative to link 1"),
    "dtheta": (("t", "joint"), "rad/s", "θ̇", "joint rates θ̇1, θ̇2"),
    "x1": (("x1",), "m", "x", "node positions of link 1"),
    "x2": (("x2",), "m", "x", "node positions of link 2"),
    "u1": (("t", "x1"), "m", "u1", "deflection u1(x, t) of link 1 on all nodes"),
    "u2": (("t", "x2"), "m", "u2", "deflection u2(x, t) of link 2 on all nodes"),
    "tip": (("t", "link"), "m", "u(L)", "tip deflections u1(L1), u2(L2)"),
    "tip_velocity": (("t", "link"), "m/s", "żE", "absolute tip velocities ż1E, ż2E, eq. (5)-(6)"),
    "tau": (("t", "joint"), "N m", "τ", "joint torques τ1, τ2 applied, eq. (31)-(32)"),
    "f": (("t", "link"), "N", "f", "tip forces f1, f2 applied, eq. (33)-(34)"),
    "a": (("t",), "kg", "a", "true uncertain function a(t), eq. (17)"),
    "a_hat": (("t",), "kg", "â", "controller's estimate â(t), eq. (37)"),
    "W": (("t", "state"), "-", "W", "controller state (the RBF weights, kg, for 'rbf'), eq. (41)"),
    "b": (("t", "b_entry"), "-", "b", "b1 (s/m²), b2 (N s) of eq. (18)-(19)"),
    "V": (("t",), "J", "V", "Lyapunov function (65)-(68) without its network terms"),
    "dissipation": (("t",), "W", "D", "power the structural damping takes out of V (docs/model.md §7)"),
    "disturbance_power": (("t",), "W", "P_d", "power the disturbances put into V (docs/model.md §7)"),
    "root_moment": (("t", "joint"), "N m", "M(0)", "bending moments at the link roots EI (u'' + kv u_t'')(0)"),
    "tip_moment": (("t", "link"), "N m", "M(L)", "bending moments at the tips EI (u'' + kv u_t'')(L), 0 at free tips"),
    "tip_rotation_rate": (("t", "link"), "rad/s", "θ̇ + ψ̇", "absolute rotation rates of the tips θ̇1 + ψ̇1, "
                          "θ̇1 + θ̇2 + ψ̇2 (ψ the discrete tip slope)"),
}


def _unknown(name: str, rows: int, schema: Dict[str, Tuple[Tuple[str, ...], str, str, str]] = SCHEMA) -> np.ndarray:
    """NaN in the shape of field ``name`` of ``schema`` (a Results class's) over ``rows`` records (its
    other dimensions have 2 entries: the joints, links or b entries of the fields added later)."""
    return np.full((rows,) + (2,) * (len(schema[name][0]) - 1), np.nan)


#: Shape of each dimension, in words, for :data:`FIELDS`.
_DIM_WORDS = {"t": "n", "x1": "N1+1", "x2": "N2+1", "joint": "2", "link": "2", "b_entry": "2", "state": "K"}

#: Names and meaning of the recorded arrays, with unit and shape (generated from :data:`SCHEMA`).
def _shape_words(dims: Tuple[str, ...]) -> str:
    return "(" + ", ".join(_DIM_WORDS[d] for d in dims) + ("," if len(dims) == 1 else "") + ")"


FIELDS: Dict[str, str] = {
    name: (f"{doc} ({unit})" if unit != "-" else doc) + f", shape {_shape_words(dims)}"
    for name, (dims, unit, _, doc) in SCHEMA.items()
}

#: Labels of the per-joint, per-link and b components (DataFrame columns, Dataset coordinates).
_COMPONENTS: Dict[str, Tuple[str, ...]] = {"joint": ("1", "2"), "link": ("1", "2"), "b_entry": ("1", "2")}

#: The CF conventions that :meth:`Results.to_netcdf` follows (global ``Conventions`` attribute).
CF_CONVENTIONS = "CF-1.10"

#: Fields whose entries differ in unit (schema unit ``-``): in netCDF a ``comment`` says which, in
#: place of a single ``units`` attribute that would be wrong for some entry.
_MIXED_UNITS = {"W": "the law's state: the RBF weights in kg for 'rbf'; other laws' states in their own units",
                "b": "entries differ in unit: b1 in s/m², b2 in N s"}

#: The text members of a ``.npz`` file (0-d string arrays).
_TEXT_MEMBERS = ("config_toml", "diagnostics_json")


class _Records:
    """What every plant's results share: persistence (npz, netCDF, MATLAB), labelled data and checks, all
    generated from the class's :attr:`SCHEMA` (its record fields), :attr:`GRIDS` (its grid coordinates)
    and :attr:`COMPONENTS` (the labels of its per-joint or per-link dimensions)."""

    SCHEMA: ClassVar[Dict[str, Tuple[Tuple[str, ...], str, str, str]]] = {}
    GRIDS: ClassVar[Dict[str, str]] = {}            # grid coordinate -> its long name
    COMPONENTS: ClassVar[Dict[str, Tuple[str, ...]]] = {}
    COMPONENT_NAMES: ClassVar[Dict[str, str]] = {}  # component dimension -> its long name
    MIXED_UNITS: ClassVar[Dict[str, str]] = {}
    PLANT: ClassVar[str] = ""
    t: np.ndarray
    config: Any
    diagnostics: Dict[str, Any]

    @staticmethod
    def _sizes(config: Any) -> Dict[str, int]:  # pragma: no cover - each plant's class
        raise NotImplementedError


def _not_recorded() -> Any:
    """The default of a record field: None, a field time.record leaves out (removed by __post_init__)."""
    return None


class _Methods(_Records):
    """(The shared methods, defined once for every plant's results class.)"""

    def __post_init__(self) -> None:
        kept = getattr(self.config, "recorded", None)
        if kept is not None:  # what the configuration's time.record keeps must be given
            missing = [k for k in kept if self.__dict__.get(k) is None]
            if missing:
                raise TypeError(f"{type(self).__name__}: missing {', '.join(missing)}, which the configuration's "
                                f"time.record = {list(self.config.time.record)!r} keeps")
        for name in self.SCHEMA:  # a field time.record leaves out is no attribute: __getattr__ says why
            if self.__dict__.get(name, 0) is None:
                del self.__dict__[name]

    def __getattr__(self, name: str) -> Any:
        # only for a missing attribute: a record field that time.record left out
        if name in type(self).SCHEMA:
            cfg = self.__dict__.get("config")
            record = list(cfg.time.record) if cfg is not None else None
            raise AttributeError(f"{type(self).__name__}.{name} was not recorded: time.record = {record!r} leaves it "
                                 f"out (add {name!r}, or 'all', to time.record to keep it)")
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    @property
    def recorded(self) -> Tuple[str, ...]:
        """The arrays this run holds, in :data:`SCHEMA`'s order (every field unless ``time.record`` chose
        some; the grid coordinates always)."""
        return tuple(name for name in self.SCHEMA if name in self.__dict__)

    def __len__(self) -> int:
        return int(self.t.shape[0])

    def __repr__(self) -> str:
        span = f"t = {self.t[0]:g} … {self.t[-1]:g} s" if len(self) else "empty"
        return (f"{type(self).__name__}({len(self)} records, {span}, "
                f"backend={self.diagnostics.get('backend')!r}, "
                f"integrator={self.diagnostics.get('integrator')!r})")

    def arrays(self) -> Dict[str, np.ndarray]:
        """The recorded arrays by name (no copies): those of :attr:`recorded`."""
        return {name: self.__dict__[name] for name in self.recorded}

    # ------------------------------------------------------------------ labelled data
    def to_xarray(self) -> Any:
        """The run as an ``xarray.Dataset`` (needs xarray: ``pip install xarray``).

        One variable per recorded array of :data:`SCHEMA`, on the dimensions ``t`` (s), ``x1`` and
        ``x2`` (the node positions, m), ``joint`` and ``link`` (1, 2), ``b_entry`` (b1, b2) and ``state``
        (the law's state: the RBF weights for ``rbf``); each variable's attrs hold its ``units``,
        ``symbol`` and ``long_name`` (``t`` also its CF ``standard_name``, ``time``; ``W`` and ``b``,
        whose entries differ in unit, a ``comment`` in place of ``units``).  The Dataset's attrs hold
        ``Conventions`` (:data:`CF_CONVENTIONS`), the configuration (``config_toml``), the diagnostics
        (``diagnostics_json``) and the flexarm version.
        """
        try:
            import xarray as xr
        except ImportError as err:  # pragma: no cover - depends on the environment
            raise ImportError("Results.to_xarray needs xarray: pip install xarray (netCDF files also "
                              "need netCDF4 or scipy)") from err
        from ._version import __version__

        coords: Dict[str, Any] = {
            "t": ("t", self.t, {"units": "s", "standard_name": "time", "long_name": "time since the start of the run",
                                "axis": "T"}),
        }
        for grid, long_name in self.GRIDS.items():
            coords[grid] = (grid, getattr(self, grid), {"units": "m", "long_name": long_name})
        for dim, labels in self.COMPONENTS.items():
            values = [int(x) for x in labels] if dim in ("joint", "link") else [f"b{x}" for x in labels]
            coords[dim] = (dim, values, {"long_name": self.COMPONENT_NAMES[dim]})
        data = {}
        for name, (dims, unit, symbol, doc) in self.SCHEMA.items():
            if name in coords or name not in self.__dict__:
                continue
            attrs = {"symbol": symbol, "long_name": doc}
            if unit != "-":
                attrs["units"] = unit
            else:
                attrs["comment"] = self.MIXED_UNITS[name]
            data[name] = (dims, getattr(self, name), attrs)
        attrs = {"Conventions": CF_CONVENTIONS, "title": "flexarm run", "source": f"flexarm {__version__}",
                 "flexarm_version": __version__,
                 "config_toml": self.config.to_toml() if self.config is not None else "",
                 "diagnostics_json": json.dumps(self.diagnostics, default=_jsonable)}
        return xr.Dataset(data, coords=coords, attrs=attrs)

    def to_netcdf(self, path: "str | os.PathLike[str]") -> str:
        """Write :meth:`to_xarray` as a netCDF file (needs xarray and netCDF4 or scipy); returns the
        path.  :meth:`from_netcdf` (or :meth:`load` of a ``.nc`` path) reads it back.

        The file follows the CF conventions (``Conventions = "CF-1.10"``): the record dimension and its
        coordinate are named ``time`` (``units = "s"``, ``standard_name = "time"``; :meth:`to_xarray`
        calls it ``t``), the grid coordinates ``x1`` and ``x2`` have ``units = "m"``, and every
        variable of :data:`SCHEMA` has a ``long_name`` and its ``units`` (``W`` and ``b``, whose
        entries differ in unit, a ``comment`` saying which).  The times are seconds from the start of
        the run, not dates: ``units`` names no reference epoch.
        """
        path = os.fspath(path)
        if not path.endswith(".nc"):
            path += ".nc"
        self.to_xarray().rename({"t": "time"}).to_netcdf(path)
        return path

    @classmethod
    def from_netcdf(cls, path: "str | os.PathLike[str]") -> Any:
        """Read a file written by :meth:`to_netcdf` (or an older flexarm netCDF file, whose record
        dimension is ``t``), checked as :meth:`load` checks a ``.npz``.

        Variables packed by another tool (``scale_factor``/``add_offset``, CF section 8.1, e.g. when
        xarray re-saves a file with an integer encoding) are unpacked in float64; values equal to
        ``_FillValue`` or ``missing_value`` read as NaN.  A variable stored in another type than
        float64 without packing (float32, integers) is refused, naming it, rather than widened.
        """
        try:
            import xarray as xr
        except ImportError as err:  # pragma: no cover - depends on the environment
            raise ImportError("Results.from_netcdf needs xarray: pip install xarray netCDF4") from err

        name = os.fspath(path)
        try:
            ds = xr.open_dataset(name, decode_cf=False)
        except (OSError, ValueError, RuntimeError) as err:
            raise ValueError(f"{name} is not a readable netCDF file ({type(err).__name__}: {err})") from None
        with ds:
            toml_text = ds.attrs.get("config_toml", "")
            diag_text = ds.attrs.get("diagnostics_json", "{}")
            for key, text in (("config_toml", toml_text), ("diagnostics_json", diag_text)):
                if not isinstance(text, str):
                    raise ValueError(f"{name}: the global attribute {key} is a {type(text).__name__}, expected text")
            config = _config_of(name, toml_text)
            kind = _results_class(config)
            tname = "time" if "time" in ds.variables else "t"
            expected = _expected(kind, config)
            older = _older(toml_text)
            stored = {k: (tname if k == "t" else k) for k in expected}
            missing = [stored[k] for k in expected if stored[k] not in ds.variables and k not in older]
            if missing:
                raise ValueError(f"{name} is not a flexarm netCDF file: missing {missing}")
            arrays = {k: _unpack(name, stored[k], ds[stored[k]].values, ds[stored[k]].attrs)
                      for k in expected if stored[k] in ds.variables}
        for k in older:  # an older file: these were not recorded
            if k in expected:
                arrays.setdefault(k, _unknown(k, np.shape(arrays["t"])[0], kind.SCHEMA))
        diag = _diagnostics(name, diag_text)
        _check_arrays(name, arrays, config, t_name=tname, kind=kind)
        return kind(**arrays, config=config, diagnostics=diag)

    def to_dataframe(self) -> Any:
        """The scalar and per-joint (per-link) series as a ``pandas.DataFrame`` indexed by ``t`` (s):
        columns ``theta1``, ``theta2``, ``dtheta1``, ... ``f2``, ``a``, ``a_hat``, ``b1``, ``b2``, ``V``;
        ``df.attrs["units"]`` maps each column to its unit.  The deflection fields (u1, u2) and the
        law's state stay in :meth:`to_xarray`."""
        import pandas as pd

        columns: Dict[str, np.ndarray] = {}
        units: Dict[str, str] = {}
        for name, (dims, unit, _, _) in self.SCHEMA.items():
            if name not in self.__dict__:
                continue
            if dims == ("t",) and name != "t":
                columns[name], units[name] = getattr(self, name), unit
            elif len(dims) == 2 and dims[1] in self.COMPONENTS:
                for k, label in enumerate(self.COMPONENTS[dims[1]]):
                    col = f"{name}{label}"
                    columns[col] = getattr(self, name)[:, k]
                    units[col] = unit if unit != "-" else ("s/m²" if label == "1" else "N s")
        df = pd.DataFrame(columns, index=pd.Index(self.t, name="t"))
        df.attrs["units"] = dict(units, t="s")
        return df

    # ------------------------------------------------------------------ persistence
    def save(self, path: "str | os.PathLike[str]") -> str:
        """Write a ``.npz`` file atomically (temporary file, then rename); returns the path written.

        The file holds every array of :data:`FIELDS`, ``config_toml`` (the configuration as TOML text)
        and ``diagnostics_json``.  ``numpy.load(path)`` opens it without flexarm.  A path ending in
        ``.mat`` writes a MATLAB file instead (:meth:`to_mat`); any other path gets ``.npz`` appended
        when it lacks it.
        """
        path = os.fspath(path)
        if path.endswith(".mat"):
            return self.to_mat(path)
        if not path.endswith(".npz"):
            path += ".npz"
        payload = dict(self.arrays())
        payload["config_toml"] = np.array(self.config.to_toml() if self.config is not None else "")
        payload["diagnostics_json"] = np.array(json.dumps(self.diagnostics, default=_jsonable))
        _write_atomically(path, ".npz", lambda handle: np.savez_compressed(handle, **payload))  # type: ignore[arg-type]
        return path

    def to_mat(self, path: "str | os.PathLike[str]") -> str:
        """Write a MATLAB ``.mat`` file (version 5, through ``scipy.io.savemat``; needs scipy: ``pip
        install scipy``) atomically, as :meth:`save` does; returns the path (``.mat`` appended when
        missing).  ``Results.save("run.mat")`` does the same.

        One MATLAB variable per array of :data:`FIELDS`, of the same name and float64 (the 1-d ones,
        ``t``, ``a``, ``V``, ..., ``x1`` and ``x2``, as columns: n×1, so that row i of every array is
        record i).  The configuration is stored twice: ``config``, a nested struct of its sections
        (``config.controller.beta``; vectors and matrices as arrays, choices as text, an empty list as
        ``[]``), for MATLAB, and ``config_toml``, its exact TOML text, for flexarm
        (``flexarm.Config.from_toml``).  Also ``diagnostics_json`` (the diagnostics as JSON text,
        ``jsondecode`` in MATLAB), ``units`` (a struct: the unit of each array, ``-`` where entries
        differ in unit, see :data:`FIELDS`) and ``flexarm_version``.
        """
        try:
            from scipy.io import savemat
        except ImportError as err:
            raise ImportError("Results.to_mat (a .mat file) needs scipy: pip install scipy") from err
        from ._version import __version__

        path = os.fspath(path)
        if not path.endswith(".mat"):
            path += ".mat"
        payload: Dict[str, Any] = {k: np.asarray(v, dtype=np.float64) for k, v in self.arrays().items()}
        payload["config"] = self.config.to_dict() if self.config is not None else {}
        payload["config_toml"] = self.config.to_toml() if self.config is not None else ""
        payload["diagnostics_json"] = json.dumps(self.diagnostics, default=_jsonable)
        payload["units"] = {k: unit for k, (_, unit, _, _) in self.SCHEMA.items() if k in self.__dict__}
        payload["flexarm_version"] = __version__
        _write_atomically(path, ".mat", lambda handle: savemat(handle, payload, oned_as="column",
                                                               long_field_names=True))
        return path

    @classmethod
    def load(cls, path: "str | os.PathLike[str]") -> Any:
        """Read a file written by :meth:`save` (or, for a ``.nc`` path, by :meth:`to_netcdf`).

        Raises ``ValueError`` naming the file and the damage: not a ``.npz`` (zip) file, a single
        ``.npy`` array, a damaged member of the archive (named), a missing array, an array that is not
        float64 or a text member that is not text, an array whose shape does not match the others' (or
        the configuration's grid), times that are not finite and strictly increasing, diagnostics that
        are not a JSON object; a damaged configuration raises :class:`flexarm.ConfigError`.
        """
        name = os.fspath(path)
        if name.endswith(".nc"):
            return cls.from_netcdf(name)
        if not zipfile.is_zipfile(name):
            with open(name, "rb") as fh:
                head = fh.read(6)
            kind = "a single NumPy array (.npy)" if head == b"\x93NUMPY" else "not a .npz (zip) file"
            raise ValueError(f"{name} is not a flexarm results file: {kind}; expected a .npz written by "
                             "Results.save or `flexarm run`")
        member = ""
        try:
            with np.load(name, allow_pickle=False) as data:
                arrays: Dict[str, np.ndarray] = {}
                for member in [k for k in _TEXT_MEMBERS if k in data.files]:
                    arrays[member] = np.array(data[member])
                member = ""
                toml = arrays.get("config_toml", np.array(""))
                config = _config_of(name, str(toml)) if toml.dtype.kind == "U" and toml.shape == () else None
                kind = _results_class(config)
                expected = _expected(kind, config)
                older = _older(str(toml)) if toml.dtype.kind == "U" and toml.shape == () else tuple(ADDED_LATER)
                missing = [k for k in expected if k not in data.files and k not in older]
                if missing:
                    raise ValueError(f"{name} is not a flexarm results file: missing {missing}")
                for member in [k for k in expected if k in data.files]:
                    arrays[member] = np.array(data[member])
                member = ""
        except (zipfile.BadZipFile, zlib.error, EOFError, OSError, ValueError) as err:
            if isinstance(err, ValueError) and "pickle" in str(err):  # an object array: never unpickled
                raise ValueError(f"{name} is not a flexarm results file: it holds Python objects "
                                 "(pickled data), which flexarm never writes nor loads") from None
            if isinstance(err, ValueError) and not member:
                raise
            where = f": its member {member}.npy is damaged" if member else " is a damaged .npz file"
            kind = "zlib.error" if isinstance(err, zlib.error) else type(err).__name__
            raise ValueError(f"{name}{where} ({kind}: {err})") from None
        texts = {}
        for key, default in zip(_TEXT_MEMBERS, ("", "{}")):
            value = arrays.pop(key, np.array(default))
            if value.dtype.kind != "U" or value.shape != ():
                raise ValueError(f"{name}: {key} has dtype {value.dtype} and shape {value.shape}, expected "
                                 "text (a 0-d str array)")
            texts[key] = str(value)
        for k in older:  # an older file: these were not recorded
            if k in expected:
                arrays.setdefault(k, _unknown(k, arrays["t"].shape[0], kind.SCHEMA))
        diag = _diagnostics(name, texts["diagnostics_json"])
        _check_arrays(name, arrays, config, kind=kind)
        return kind(**arrays, config=config, diagnostics=diag)


@dataclass(eq=False, repr=False)
class Results(_Methods):
    """Time series of one run (see :data:`FIELDS` for every array) plus ``config`` and ``diagnostics``.

    The recorded fields, their order and units are the core's (``flexarm._core.RECORD_FIELDS``;
    :data:`FIELDS` is checked against it by the tests).  A run whose ``time.record`` left fields out has
    no attribute for them (an ``AttributeError`` naming ``time.record``); :attr:`recorded` lists what it
    holds and :meth:`arrays` gives them by name (``dataclasses.replace`` and ``dataclasses.asdict``
    need every field, so they refuse such a run).

    ``diagnostics`` holds: integrator, dt, steps, stability_limit (the explicit scheme's limit in s, when
    it was computed by ``Simulator.stability_limit()`` before the run ended; else None),
    newton_iterations, jacobian_updates, max_newton_iterations, wall_time (s), backend, controller
    (the law's name) and, from the compiled core, controller_uses_oracle (whether the law reads a(t)).
    """

    #: The recorded arrays and their meaning (the module's :data:`FIELDS`).
    FIELDS: ClassVar[Dict[str, str]] = FIELDS
    SCHEMA: ClassVar[Dict[str, Tuple[Tuple[str, ...], str, str, str]]] = SCHEMA
    GRIDS: ClassVar[Dict[str, str]] = {"x1": "node positions of link 1", "x2": "node positions of link 2"}
    COMPONENTS: ClassVar[Dict[str, Tuple[str, ...]]] = _COMPONENTS
    COMPONENT_NAMES: ClassVar[Dict[str, str]] = {"joint": "joint (1: the hub, 2: the elbow)", "link": "link",
                                                 "b_entry": "b1 (s/m²), b2 (N s) of eq. (18)-(19)"}
    MIXED_UNITS: ClassVar[Dict[str, str]] = _MIXED_UNITS
    PLANT: ClassVar[str] = "two_link"

    t: np.ndarray
    x1: np.ndarray
    x2: np.ndarray
    theta: np.ndarray = field(default_factory=_not_recorded)
    dtheta: np.ndarray = field(default_factory=_not_recorded)
    u1: np.ndarray = field(default_factory=_not_recorded)
    u2: np.ndarray = field(default_factory=_not_recorded)
    tip: np.ndarray = field(default_factory=_not_recorded)
    tip_velocity: np.ndarray = field(default_factory=_not_recorded)
    tau: np.ndarray = field(default_factory=_not_recorded)
    f: np.ndarray = field(default_factory=_not_recorded)
    a: np.ndarray = field(default_factory=_not_recorded)
    a_hat: np.ndarray = field(default_factory=_not_recorded)
    W: np.ndarray = field(default_factory=_not_recorded)
    b: np.ndarray = field(default_factory=_not_recorded)
    V: np.ndarray = field(default_factory=_not_recorded)
    #: W; NaN where not known (files written before they were recorded)
    dissipation: np.ndarray = field(default_factory=_not_recorded)
    disturbance_power: np.ndarray = field(default_factory=_not_recorded)
    root_moment: np.ndarray = field(default_factory=_not_recorded)
    tip_moment: np.ndarray = field(default_factory=_not_recorded)
    tip_rotation_rate: np.ndarray = field(default_factory=_not_recorded)
    config: Any = None
    diagnostics: Dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        kept = getattr(self.config, "recorded", self.SCHEMA)
        for name in ADDED_LATER:  # not given, yet kept: not known (a file written before they were recorded)
            if self.__dict__.get(name) is None and name in kept:
                setattr(self, name, _unknown(name, np.shape(self.t)[0], self.SCHEMA))
        super().__post_init__()

    @staticmethod
    def _sizes(config: Any) -> Dict[str, int]:
        return {"x1": config.N1 + 1, "x2": config.N2 + 1}



class _ResultsClasses(Mapping):
    """plant.kind -> the plant's results class (its registry entry's ``results_class``, imported on first use)."""

    def __getitem__(self, kind: str) -> Any:
        from .plants import PLANTS

        return PLANTS[kind].results

    def __iter__(self) -> Iterator[str]:
        from .plants import PLANTS

        return iter(PLANTS)

    def __len__(self) -> int:
        from .plants import PLANTS

        return len(PLANTS)


#: The results class of each plant, by plant.kind (the two-link arm's :class:`Results`, the single link's
#: ``SingleLinkResults`` of ``flexarm.plants.single_link.results``, ...).
RESULTS_CLASSES: Mapping[str, Any] = _ResultsClasses()
#: What a run returns: the results class of its plant (``Simulator.run``, the twin's, ``run_batch``'s
#: entries); every plant's derives from this one, with its own fields.
AnyResults = _Methods

#: Names that moved to the plant's own module, reached here as before.
_MOVED = {"SingleLinkResults": "flexarm.plants.single_link.results",
          "SINGLE_LINK_SCHEMA": "flexarm.plants.single_link.results"}


def __getattr__(name: str) -> Any:
    if name in _MOVED:
        import importlib

        return getattr(importlib.import_module(_MOVED[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _config_of(name: str, text: str) -> Any:
    """The configuration of a file's ``config_toml`` text (None for none), its errors naming the file."""
    from .config import Config, ConfigError

    try:
        return Config.from_toml(text) if text else None
    except ConfigError as err:
        raise ConfigError(f"{name}: config_toml: {err}", err.field) from None


def _expected(kind: Any, config: Any) -> Tuple[str, ...]:
    """The arrays a file of results class ``kind`` holds: its grids and the record fields the configuration's
    time.record keeps (every field for no configuration)."""
    kept = config.recorded if config is not None else tuple(kind.SCHEMA)
    return tuple(k for k in kind.SCHEMA if k in kind.GRIDS or k in kept)


def _results_class(config: Any) -> Any:
    """The results class of a configuration's plant (the two-link arm's :class:`Results` for none)."""
    kind = getattr(config, "kind", None)
    return RESULTS_CLASSES[kind] if isinstance(kind, str) and kind in RESULTS_CLASSES else Results


def _check_arrays(name: str, arrays: Dict[str, np.ndarray], config: Any, t_name: str = "t", kind: Any = None) -> None:
    """Every array float64 and of the shape the plant's schema gives it, for one n, one size per grid and
    K; the times, node positions finite, the times strictly increasing.  Arrays of another byte order
    become native.  ``t_name``: what the file calls ``t`` (``time`` in a netCDF file), for the messages."""
    kind = Results if kind is None else kind
    label = {"t": t_name}
    for key, value in arrays.items():
        if value.dtype.kind != "f" or value.dtype.itemsize != 8:
            raise ValueError(f"{name}: {label.get(key, key)} has dtype {value.dtype}, expected numbers (float64)")
        if not value.dtype.isnative:
            arrays[key] = value.astype(np.float64)
    n = arrays["t"].shape[0] if arrays["t"].ndim == 1 else -1
    if n < 0:
        raise ValueError(f"{name}: {t_name} has shape {arrays['t'].shape}, expected (n,)")
    W = arrays.get("W")
    size = {"t": n, "state": W.shape[1] if W is not None and W.ndim == 2 else -1}  # the law's state (0: none)
    size.update({dim: len(labels) for dim, labels in kind.COMPONENTS.items()})
    size.update({g: arrays[g].shape[0] if arrays[g].ndim == 1 else -1 for g in kind.GRIDS})
    if config is not None:
        size.update(kind._sizes(config))
    fields_on_grid = [k for k, (dims, _, _, _) in kind.SCHEMA.items() if any(d in kind.GRIDS for d in dims)]
    for key, (dims, _, _, _) in kind.SCHEMA.items():
        if key not in arrays:
            continue
        shape = tuple(size[d] for d in dims)
        if arrays[key].shape != shape:
            where = " (the configuration's grid)" if config is not None and key in fields_on_grid else ""
            raise ValueError(f"{name}: {key} has shape {arrays[key].shape}, expected {shape} for {n} "
                             f"records{where}")
    for key in ("t", *kind.GRIDS):
        bad = np.flatnonzero(~np.isfinite(arrays[key]))
        if bad.size:
            raise ValueError(f"{name}: {label.get(key, key)}[{bad[0]}] = {float(arrays[key][bad[0]])}, expected "
                             "finite values")
    t = arrays["t"]
    back = np.flatnonzero(np.diff(t) <= 0)
    if back.size:
        i = int(back[0]) + 1
        raise ValueError(f"{name}: {t_name} is not strictly increasing: {t_name}[{i}] = {float(t[i])!r} after "
                         f"{t_name}[{i - 1}] = {float(t[i - 1])!r}, expected each record later than the one before")
