"""Labelled data: Results as an xarray Dataset, netCDF and a DataFrame; sweep tables as DataFrames."""
import numpy as np
import pytest

import flexarm
from flexarm import _core
from flexarm.config import paper_config
from flexarm.results import SCHEMA
from flexarm.sweeps import known_metrics

xr = pytest.importorskip("xarray")
pd = pytest.importorskip("pandas")


@pytest.fixture(scope="module")
def run():
    return flexarm.Simulator(paper_config().replace(**{"time.duration": 0.5, "time.record_every": 0.01})).run()


def test_the_dataset_has_the_dimensions_coordinates_and_units_of_the_schema(run):
    ds = run.to_xarray()
    assert dict(ds.sizes) == {"t": len(run), "joint": 2, "link": 2, "b_entry": 2, "x1": run.x1.size,
                              "x2": run.x2.size, "state": run.W.shape[1]}
    np.testing.assert_array_equal(ds["x1"].values, run.x1)            # node positions in metres
    np.testing.assert_array_equal(ds["u2"].sel(x2=run.x2[-1]).values, run.tip[:, 1])
    np.testing.assert_array_equal(ds["theta"].sel(joint=2).values, run.theta[:, 1])
    core_units = {name: unit for name, _, _, unit, _ in _core.RECORD_FIELDS}
    for name, (dims, unit, symbol, doc) in SCHEMA.items():
        assert ds[name].dims == dims, name
        assert ds[name].attrs.get("units", "-") == unit == core_units.get(name, unit), name
        if name not in ("t", "x1", "x2"):
            assert ds[name].attrs["symbol"] == symbol and ds[name].attrs["long_name"] == doc
    assert flexarm.Config.from_toml(ds.attrs["config_toml"]) == run.config
    assert ds.attrs["flexarm_version"] == flexarm.__version__


def test_netcdf_round_trip_equals_the_npz_one(run, tmp_path):
    pytest.importorskip("netCDF4")
    nc = flexarm.Results.load(run.to_netcdf(tmp_path / "run"))
    npz = flexarm.Results.load(run.save(tmp_path / "run"))
    for name in flexarm.Results.FIELDS:
        np.testing.assert_array_equal(getattr(nc, name), getattr(npz, name), err_msg=name)
        np.testing.assert_array_equal(getattr(nc, name), getattr(run, name), err_msg=name)
    assert nc.config == npz.config == run.config and nc.diagnostics == npz.diagnostics
    # a law without a state (pd): the empty state dimension survives too
    pd_run = flexarm.Simulator(paper_config().replace(**{"time.duration": 0.05, "controller.kind": "pd"})).run()
    assert flexarm.Results.load(pd_run.to_netcdf(tmp_path / "pd.nc")).W.shape == (len(pd_run), 0)


def test_the_dataframe_holds_the_scalar_and_per_joint_series(run):
    df = run.to_dataframe()
    assert df.index.name == "t" and np.array_equal(df.index.values, run.t)
    assert list(df.columns) == ["theta1", "theta2", "dtheta1", "dtheta2", "tip1", "tip2", "tip_velocity1",
                                "tip_velocity2", "tau1", "tau2", "f1", "f2", "a", "a_hat", "b1", "b2", "V",
                                "dissipation", "disturbance_power", "root_moment1", "root_moment2",
                                "tip_moment1", "tip_moment2", "tip_rotation_rate1", "tip_rotation_rate2"]
    np.testing.assert_array_equal(df["tau2"].values, run.tau[:, 1])
    np.testing.assert_array_equal(df["V"].values, run.V)
    assert df.attrs["units"]["tau1"] == "N m" and df.attrs["units"]["b1"] == "s/m²" and df.attrs["units"]["V"] == "J"


def test_a_sweep_table_is_a_dataframe_with_units():
    base = paper_config().replace(**{"time.duration": 0.2, "time.record_every": 0.05})
    table = flexarm.sweep(base, grid={"plant.mt": [1.5, -1.0]},
                          metrics=["settling_time_theta1", "peak_tau1", "final_a", "steps", "backend"])
    df = table.to_pandas()
    assert list(df.columns) == table.columns and len(df) == 2
    assert df["plant.mt"].dtype == float and df["unstable"].dtype == bool
    assert df["steps"][0] == 400 and np.isnan(df["steps"][1])            # no result: NaN
    assert df["status"].tolist() == ["ok", "invalid"]
    assert df.attrs["units"] == {"run": "", "plant.mt": "kg", "status": "", "unstable": "", "settling_time_theta1": "s",
                                 "peak_tau1": "N m", "final_a": "kg", "steps": "1", "backend": "", "failure_time": "s",
                                 "error": ""}
    assert df.attrs["meta"]["parameters"] == ["plant.mt"]
    assert pd.DataFrame(list(table)).equals(pd.DataFrame(table.to_dict()))


def test_every_summary_key_has_a_unit():
    from flexarm.summary import unit

    for key in known_metrics():
        assert isinstance(unit(key), str), key
    with pytest.raises(KeyError, match="no unit known"):
        unit("nonsense")
