"""Results files: what a load checks (dtypes, shapes, times, damaged archive members, packed netCDF), the
MATLAB export and the CF attributes of the netCDF files."""
import re
import sys
import zipfile

import numpy as np
import pytest

import flexarm
from flexarm import _core
from flexarm.config import paper_config
from flexarm.results import ADDED_LATER, CF_CONVENTIONS, FIELDS, SCHEMA


@pytest.fixture(scope="module")
def res():
    """A short nominal run (11 records)."""
    return flexarm.Simulator(paper_config().replace(**{"time.duration": 0.05})).run()


def _npz_with(res, tmp_path, name="bad.npz", **changes):
    """The saved run with some members replaced (written uncompressed by numpy itself)."""
    res.save(tmp_path / "good.npz")
    with np.load(tmp_path / "good.npz") as data:
        members = {k: data[k] for k in data.files}
    members.update(changes)
    np.savez(tmp_path / name, **members)
    return tmp_path / name


# =====================================================================================================
# 1. a load checks what it reads
# =====================================================================================================
@pytest.mark.parametrize("key, value, found", [
    ("theta", lambda a: a.astype(np.float32), "float32"),
    ("t", lambda a: np.arange(a.size), "int64"),
    ("u1", lambda a: a.astype(np.complex128), "complex128"),
    ("dissipation", lambda a: a.astype(np.float16), "float16"),
    ("x1", lambda a: a.astype(str), "<U"),
])
def test_an_array_of_another_dtype_is_refused_naming_file_field_expected_and_found(res, tmp_path, key, value, found):
    path = _npz_with(res, tmp_path, **{key: value(getattr(res, key))})
    with pytest.raises(ValueError, match=rf"bad.npz: {key} has dtype {found}\S*, expected numbers \(float64\)"):
        flexarm.Results.load(path)


def test_a_big_endian_float64_array_loads_as_native_float64(res, tmp_path):
    path = _npz_with(res, tmp_path, theta=res.theta.astype(">f8"))
    loaded = flexarm.Results.load(path)
    assert loaded.theta.dtype == np.float64 and loaded.theta.dtype.isnative
    np.testing.assert_array_equal(loaded.theta, res.theta)


@pytest.mark.parametrize("key, value, match", [
    ("config_toml", np.arange(3), r"config_toml has dtype int64 and shape \(3,\), expected text \(a 0-d str array\)"),
    ("diagnostics_json", np.array(["{}", "{}"]), r"diagnostics_json has dtype <U2 and shape \(2,\), expected text"),
])
def test_a_text_member_that_is_not_text_is_refused(res, tmp_path, key, value, match):
    with pytest.raises(ValueError, match=r"bad.npz: " + match):
        flexarm.Results.load(_npz_with(res, tmp_path, **{key: value}))


@pytest.mark.parametrize("key, cut", [("a", 1), ("tau", 3), ("W", 10), ("disturbance_power", 2)])
def test_an_array_with_other_rows_than_t_is_refused(res, tmp_path, key, cut):
    value = getattr(res, key)[:-cut]
    path = _npz_with(res, tmp_path, **{key: value})
    expected = re.escape(f"has shape {value.shape}, expected {(len(res),) + value.shape[1:]} for {len(res)} records")
    with pytest.raises(ValueError, match=rf"bad.npz: {key} {expected}"):
        flexarm.Results.load(path)


@pytest.mark.parametrize("t, match", [
    (lambda t: np.r_[t[:3], t[2], t[4:]], r"t is not strictly increasing: t\[3\] = 0.01\d* after t\[2\] = 0.01"),
    (lambda t: t[::-1].copy(), r"t is not strictly increasing: t\[1\] = 0.04\d* after t\[0\] = 0.05"),
    (lambda t: np.r_[t[:5], np.nan, t[6:]], r"t\[5\] = nan, expected finite values"),
    (lambda t: np.r_[t[:-1], np.inf], r"t\[10\] = inf, expected finite values"),
])
def test_times_that_are_not_finite_and_strictly_increasing_are_refused(res, tmp_path, t, match):
    with pytest.raises(ValueError, match=r"bad.npz: " + match):
        flexarm.Results.load(_npz_with(res, tmp_path, t=t(res.t)))


def test_a_non_finite_node_position_is_refused(res, tmp_path):
    x2 = res.x2.copy()
    x2[4] = np.nan
    with pytest.raises(ValueError, match=r"bad.npz: x2\[4\] = nan, expected finite values"):
        flexarm.Results.load(_npz_with(res, tmp_path, x2=x2))


def test_one_record_and_no_records_still_load(res, tmp_path):
    one = {k: v[:1] if SCHEMA[k][0][0] == "t" else v for k, v in res.arrays().items()}
    assert len(flexarm.Results.load(_npz_with(res, tmp_path, "one.npz", **one))) == 1
    none = {k: v[:0] if SCHEMA[k][0][0] == "t" else v for k, v in res.arrays().items()}
    assert len(flexarm.Results.load(_npz_with(res, tmp_path, "none.npz", **none))) == 0


def _flip_inside(path, member):
    """Flip bytes in the middle of the compressed data of one member of a zip file (its header and the
    central directory stay intact, so the file still reads as a zip)."""
    with zipfile.ZipFile(path) as zf:
        info = zf.getinfo(member)
        assert info.compress_type == zipfile.ZIP_DEFLATED
    blob = bytearray(path.read_bytes())
    name_len = int.from_bytes(blob[info.header_offset + 26:info.header_offset + 28], "little")
    extra_len = int.from_bytes(blob[info.header_offset + 28:info.header_offset + 30], "little")
    start = info.header_offset + 30 + name_len + extra_len
    middle = start + info.compress_size // 2
    for i in range(middle, middle + 4):
        blob[i] ^= 0xFF
    path.write_bytes(bytes(blob))


@pytest.mark.parametrize("member", ["t.npy", "u1.npy", "W.npy", "config_toml.npy", "diagnostics_json.npy"])
def test_a_corrupted_compressed_member_is_named(res, tmp_path, member):
    path = tmp_path / "flipped.npz"
    res.save(path)
    _flip_inside(path, member)
    assert zipfile.is_zipfile(path)
    with pytest.raises(ValueError, match=rf"flipped.npz: its member {member} is damaged \((BadZipFile|zlib.error): ") as info:
        flexarm.Results.load(path)
    assert info.value.__cause__ is None and info.value.__suppress_context__


def test_the_cli_reports_a_corrupted_member_in_one_line(res, tmp_path):
    import subprocess

    path = tmp_path / "flipped.npz"
    res.save(path)
    _flip_inside(path, "u2.npy")
    proc = subprocess.run([sys.executable, "-m", "flexarm", "animate", str(path), "--out", str(tmp_path / "arm.gif")], capture_output=True, text=True)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1, proc.stderr
    assert "flipped.npz: its member u2.npy is damaged" in proc.stderr


# =====================================================================================================
# netCDF: packed variables (scale_factor/add_offset, _FillValue) and other types
# =====================================================================================================
xr = pytest.importorskip("xarray")


@pytest.fixture()
def nc(res, tmp_path):
    pytest.importorskip("netCDF4")
    return res.to_netcdf(tmp_path / "run.nc")


def _resave(nc, tmp_path, encoding, name="resaved.nc"):
    """The file opened and saved again by xarray with ``encoding`` (what another tool may do)."""
    with xr.open_dataset(nc) as ds:
        ds.load().to_netcdf(tmp_path / name, encoding=encoding)
    return tmp_path / name


def test_packed_variables_are_unpacked_in_float64(res, nc, tmp_path):
    scale, offset = 1e-5, 0.25
    enc = {"theta": {"dtype": "int16", "scale_factor": scale, "add_offset": offset, "_FillValue": -32768},
           "V": {"dtype": "int32", "scale_factor": 1e-6, "_FillValue": -2**31}}
    path = _resave(nc, tmp_path, enc)
    import netCDF4

    with netCDF4.Dataset(path) as raw:
        raw.set_auto_maskandscale(False)
        packed_theta = np.array(raw["theta"][:])
        assert packed_theta.dtype == np.int16 and raw["theta"].scale_factor == scale
    loaded = flexarm.Results.load(path)
    assert loaded.theta.dtype == np.float64 and loaded.V.dtype == np.float64
    np.testing.assert_array_equal(loaded.theta, packed_theta.astype(np.float64) * scale + offset)
    np.testing.assert_allclose(loaded.theta, res.theta, rtol=0, atol=scale / 2 * 1.0001)
    np.testing.assert_allclose(loaded.V, res.V, rtol=0, atol=0.5e-6 * 1.0001)
    for name in FIELDS:
        if name not in ("theta", "V"):
            np.testing.assert_array_equal(getattr(loaded, name), getattr(res, name), err_msg=name)


def test_values_at_the_fill_value_read_as_nan(res, nc, tmp_path):
    """A packed value equal to _FillValue is missing (NaN), as CF says; the others are unpacked."""
    with xr.open_dataset(nc) as ds:
        ds = ds.load()
    tau = ds["tau"].values.copy()
    tau[3, 1] = np.nan                                            # written as the fill value
    ds["tau"] = (ds["tau"].dims, tau, ds["tau"].attrs)
    ds.to_netcdf(tmp_path / "filled.nc", encoding={"tau": {"dtype": "int32", "scale_factor": 0.01,
                                                            "_FillValue": -999}})
    loaded = flexarm.Results.load(tmp_path / "filled.nc")
    assert np.isnan(loaded.tau[3, 1]) and np.isnan(loaded.tau).sum() == 1
    ok = ~np.isnan(tau)
    np.testing.assert_allclose(loaded.tau[ok], res.tau[ok], rtol=0, atol=0.005 + 1e-12)


def test_unsigned_bytes_are_unpacked_as_unsigned(res, nc, tmp_path):
    """netCDF-3 has no unsigned types: tools store them as signed bytes with _Unsigned = "true"."""
    import netCDF4

    scale, offset = 0.4 / 250, 0.25                               # packed values 0...~230: > 127
    packed = np.round((res.a_hat - offset) / scale).astype(np.uint8)
    assert packed.max() > 127
    packed[6] = 255                                               # the fill value, -1 as a signed byte
    with netCDF4.Dataset(nc, "a") as raw:
        raw.renameVariable("a_hat", "a_hat_float")
        var = raw.createVariable("a_hat", "i1", ("time",))
        var.set_auto_maskandscale(False)
        var.setncatts({"_Unsigned": "true", "scale_factor": scale, "add_offset": offset, "_FillValue": np.int8(-1)})
        var[:] = packed.view(np.int8)
    loaded = flexarm.Results.load(nc)
    expected = packed.astype(np.float64) * scale + offset
    expected[6] = np.nan
    np.testing.assert_array_equal(loaded.a_hat, expected)
    np.testing.assert_allclose(np.delete(loaded.a_hat, 6), np.delete(res.a_hat, 6), rtol=0, atol=scale / 2 * 1.0001)


def test_a_missing_value_in_the_times_is_refused(res, nc, tmp_path):
    with xr.open_dataset(nc) as ds:
        ds = ds.load()
    path = tmp_path / "holes.nc"
    ds.to_netcdf(path, encoding={"time": {"dtype": "int32", "scale_factor": 1e-4, "_FillValue": 200}})
    with pytest.raises(ValueError, match=r"holes.nc: time\[4\] = nan, expected finite values"):
        flexarm.Results.load(path)


@pytest.mark.parametrize("var, dtype, field", [("u2", "float32", "u2"), ("a_hat", "float32", "a_hat"),
                                               ("time", "int32", "time")])
def test_a_variable_of_another_type_is_refused_not_widened(nc, tmp_path, var, dtype, field):
    path = _resave(nc, tmp_path, {var: {"dtype": dtype}})
    with pytest.raises(ValueError, match=rf"resaved.nc: {field} has dtype {dtype}, expected numbers \(float64\)"):
        flexarm.Results.load(path)


@pytest.mark.parametrize("attr, value, match", [
    ("scale_factor", np.array([0.1, 0.2]), r"f has scale_factor = \[0.1, 0.2\], expected one finite number"),
    ("add_offset", "zero", r"f has add_offset = 'zero', expected one finite number"),
    ("scale_factor", np.nan, r"f has scale_factor = nan, expected one finite number"),
])
def test_a_packed_variable_with_a_bad_scale_or_offset_is_refused(nc, tmp_path, attr, value, match):
    import netCDF4

    path = _resave(nc, tmp_path, {"f": {"dtype": "int16", "scale_factor": 0.1, "_FillValue": -1}})
    with netCDF4.Dataset(path, "a") as raw:
        raw["f"].setncattr(attr, value)
    with pytest.raises(ValueError, match=r"resaved.nc: " + match):
        flexarm.Results.load(path)


def test_an_older_netcdf_file_with_a_t_dimension_and_no_energy_terms_loads(res, tmp_path):
    pytest.importorskip("netCDF4")
    old = res.to_xarray().drop_vars(list(ADDED_LATER))
    # written before time.record existed (and time.newton): its configuration has no such field
    old.attrs["config_toml"] = "\n".join(line for line in old.attrs["config_toml"].splitlines()
                                          if not line.startswith(("record =", "newton =")))
    old.to_netcdf(tmp_path / "old.nc")
    loaded = flexarm.Results.load(tmp_path / "old.nc")
    np.testing.assert_array_equal(loaded.u2, res.u2)
    assert np.isnan(loaded.dissipation).all() and loaded.dissipation.shape == res.t.shape
    assert np.isnan(loaded.root_moment).all() and loaded.root_moment.shape == res.theta.shape


def test_a_file_from_before_root_moment_loads_and_a_newer_one_without_it_is_refused(res, tmp_path):
    """root_moment came with time.newton: a file whose configuration has time.record but not time.newton
    predates it (root_moment read as NaN, the rest as stored); one that has time.newton must hold it."""
    pytest.importorskip("netCDF4")
    old = res.to_xarray().drop_vars(["root_moment"])
    newer = old.copy()
    old.attrs["config_toml"] = "\n".join(line for line in old.attrs["config_toml"].splitlines()
                                          if not line.startswith("newton ="))
    old.to_netcdf(tmp_path / "old.nc")
    loaded = flexarm.Results.load(tmp_path / "old.nc")
    assert np.isnan(loaded.root_moment).all() and np.array_equal(loaded.dissipation, res.dissipation)
    newer.to_netcdf(tmp_path / "newer.nc")
    with pytest.raises(ValueError, match=r"missing \['root_moment'\]"):
        flexarm.Results.load(tmp_path / "newer.nc")


def test_a_file_from_before_the_tip_records_loads_in_every_format(res, tmp_path):
    """tip_moment and tip_rotation_rate came without a new configuration key: a file of any configuration
    may lack them (read as NaN), in netCDF and in npz; energy() of a rotary run then asks for them."""
    pytest.importorskip("netCDF4")
    tips = ["tip_moment", "tip_rotation_rate"]
    res.to_xarray().drop_vars(tips).to_netcdf(tmp_path / "old.nc")
    loaded = flexarm.Results.load(tmp_path / "old.nc")
    for name in tips:
        assert np.isnan(getattr(loaded, name)).all() and getattr(loaded, name).shape == res.theta.shape
    np.testing.assert_array_equal(loaded.root_moment, res.root_moment)
    res.save(tmp_path / "new.npz")
    with np.load(tmp_path / "new.npz") as z:
        np.savez(tmp_path / "old.npz", **{k: z[k] for k in z.files if k not in tips})
    assert np.isnan(flexarm.Results.load(tmp_path / "old.npz").tip_moment).all()
    rotary = flexarm.Simulator(paper_config().replace(**{"plant.tip_moment": "rotary", "time.duration": 0.01})).run()
    rotary.to_xarray().drop_vars(tips).to_netcdf(tmp_path / "rotary.nc")
    with pytest.raises(ValueError, match=r"needs the recorded tip_moment and tip_rotation_rate in energy\(\)"):
        flexarm.analysis.energy(flexarm.Results.load(tmp_path / "rotary.nc"))


def test_a_file_that_is_not_netcdf_is_named(tmp_path):
    (tmp_path / "x.nc").write_bytes(b"not a netCDF file at all" * 10)
    with pytest.raises(ValueError, match=r"x.nc is not a readable netCDF file"):
        flexarm.Results.load(tmp_path / "x.nc")


# =====================================================================================================
# 3. netCDF follows the CF conventions
# =====================================================================================================
def test_netcdf_files_carry_the_cf_attributes(res, nc):
    import netCDF4

    units = {name: unit for name, _, _, unit, _ in _core.RECORD_FIELDS}
    with netCDF4.Dataset(nc) as ds:
        assert ds.getncattr("Conventions") == CF_CONVENTIONS == "CF-1.10"
        assert "time" in ds.dimensions and "t" not in ds.dimensions and "t" not in ds.variables
        time = ds["time"]
        assert time.dimensions == ("time",)
        assert (time.units, time.standard_name, time.axis) == ("s", "time", "T")
        for x in ("x1", "x2"):
            assert ds[x].dimensions == (x,) and ds[x].units == "m" and ds[x].long_name
        for name, (dims, unit, _, doc) in SCHEMA.items():
            var = ds["time" if name == "t" else name]
            assert var.dimensions == tuple("time" if d == "t" else d for d in dims), name
            assert var.long_name, name
            if unit == "-":                       # entries of different units: said in a comment
                assert "units" not in var.ncattrs() and var.comment, name
            else:
                assert var.units == unit == units.get(name, "m"), name
            if name not in ("t", "x1", "x2"):
                assert var.long_name == doc, name


def test_xarray_opens_the_netcdf_file_with_its_default_decoding_and_no_warning(res, nc):
    """The times stay seconds (no dates nor timedeltas) and units and names come through."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with xr.open_dataset(nc) as ds:
            assert ds["time"].dtype == np.float64 and ds["time"].attrs["units"] == "s"
            np.testing.assert_array_equal(ds["time"].values, res.t)
            np.testing.assert_array_equal(ds["u1"].values, res.u1)
            assert ds.attrs["Conventions"] == "CF-1.10" and ds["tau"].attrs["units"] == "N m"


def test_the_dataset_keeps_its_t_dimension_and_gains_the_cf_attributes(res):
    ds = res.to_xarray()
    assert "t" in ds.dims and ds["t"].attrs["standard_name"] == "time" and ds.attrs["Conventions"] == "CF-1.10"


# =====================================================================================================
# 2. MATLAB .mat export
# =====================================================================================================
@pytest.mark.parametrize("how", ["to_mat", "save"])
def test_a_mat_file_loads_back_in_scipy_with_the_same_arrays(res, tmp_path, how):
    sio = pytest.importorskip("scipy.io")
    path = getattr(res, how)(tmp_path / "run.mat")
    assert path == str(tmp_path / "run.mat") and sorted(p.name for p in tmp_path.iterdir()) == ["run.mat"]
    mat = sio.loadmat(path)
    for name, (dims, _, _, _) in SCHEMA.items():
        value = getattr(res, name)
        expected = value.reshape(-1, 1) if value.ndim == 1 else value        # 1-d arrays as columns
        assert mat[name].dtype == np.float64 and mat[name].shape == expected.shape, name
        np.testing.assert_array_equal(mat[name], expected, err_msg=name)
    assert flexarm.Config.from_toml(str(mat["config_toml"][0])) == res.config
    import json

    assert json.loads(str(mat["diagnostics_json"][0])) == json.loads(json.dumps(res.diagnostics))
    assert str(mat["flexarm_version"][0]) == flexarm.__version__
    cells = sio.loadmat(path, simplify_cells=True)
    cfg = cells["config"]
    assert cfg["controller"]["beta"] == res.config.controller.beta
    assert cfg["controller"]["kind"] == res.config.controller.kind
    np.testing.assert_array_equal(cfg["controller"]["centers"], np.asarray(res.config.to_dict()["controller"]["centers"]))
    assert cfg["time"]["max_step"] == np.inf
    assert cells["units"]["tau"] == "N m" and cells["units"]["t"] == "s"


def test_a_mat_file_of_a_law_without_state_keeps_the_empty_state(tmp_path):
    sio = pytest.importorskip("scipy.io")
    run = flexarm.Simulator(paper_config().replace(**{"time.duration": 0.05, "controller.kind": "pd"})).run()
    mat = sio.loadmat(run.to_mat(tmp_path / "pd"))
    assert mat["W"].shape == (len(run), 0)
    assert (tmp_path / "pd.mat").exists()


def test_a_mat_export_without_scipy_names_the_package_to_install(res, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "scipy", None)
    monkeypatch.setitem(sys.modules, "scipy.io", None)
    with pytest.raises(ImportError, match=r"needs scipy: pip install scipy"):
        res.save(tmp_path / "run.mat")
    assert list(tmp_path.iterdir()) == []


def test_an_interrupted_mat_export_leaves_no_file(res, tmp_path, monkeypatch):
    sio = pytest.importorskip("scipy.io")

    def fail(file, *args, **kwargs):
        file.write(b"MATLAB 5.0 half a file")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(sio, "savemat", fail)
    with pytest.raises(OSError):
        res.to_mat(tmp_path / "run.mat")
    assert list(tmp_path.iterdir()) == []
