"""Records on demand: ``time.record`` keeps a subset of the record fields (docs/model.md §7).

A kept field is the same array, to the last bit, as in a run that records every field, on every
integrator and both plants; what is left out is no attribute of the results (an error that names
``time.record``), takes no memory, and is neither saved nor loaded; the summary, the figures and the
sweeps use what was kept and refuse what was not.
"""
from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import flexarm
from flexarm import _core
from flexarm.analysis.summary import format_summary, summarize
from flexarm.config import ConfigError
from flexarm.results import Results

SHORT = {"time.duration": 0.3, "time.record_every": 0.01}


def _cfg(kind: str = "two_link", **extra):
    cfg = flexarm.Config(plant={"kind": kind})
    return cfg.replace(**{**SHORT, **extra})


@pytest.mark.parametrize("kind", ["two_link", "single_link"])
@pytest.mark.parametrize("integrator", ["trapezoidal", "explicit", "adaptive", "radau", "dop853"])
def test_kept_fields_equal_the_full_run_bit_for_bit(kind, integrator):
    extra = {"time.integrator": integrator}
    if integrator == "explicit":
        extra["time.dt"] = 1e-4
    full = flexarm.Simulator(_cfg(kind, **extra)).run()
    kept = ["theta", "tip", "inputs", "V"]
    sub = flexarm.Simulator(_cfg(kind, **extra, **{"time.record": kept})).run()
    names = ("t", "theta", "tip", "tau", "f", "V")
    assert set(sub.recorded) == set(names) | set(type(sub).GRIDS)
    for name in names:
        assert np.array_equal(getattr(sub, name), getattr(full, name)), name
    assert sub.diagnostics["steps"] == full.diagnostics["steps"]


def test_groups_all_and_order():
    cfg = _cfg(**{"time.record": ["inputs", "theta"]})
    assert cfg.recorded == ("t", "theta", "tau", "f")  # the plant's order, whatever the order given
    assert _cfg().recorded == tuple(r[0] for r in _core.RECORD_FIELDS)
    assert _cfg(**{"time.record": ["t"]}).recorded == ("t",)
    groups = _core.PLANTS["single_link"]["record_groups"]
    assert groups == {"inputs": ("tau", "f")}
    assert _cfg("single_link", **{"time.record": ["inputs"]}).recorded == ("t", "tau", "f")


@pytest.mark.parametrize("value, words", [
    (["thetaa"], ["time.record[0] = 'thetaa' is not valid", "'inputs'", "'tip'"]),
    (["theta", "theta"], ["time.record[1]", "appears twice"]),
    ([], ["time.record = [] is empty", "'all'"]),
    (["V", "all"], ["time.record[1] = 'all' is not valid beside other names"]),
    ("theta", ["time.record = 'theta' has the wrong type (str)"]),
    ([3], ["time.record[0] = 3 has the wrong type (int)"]),
    (["w"], ["'w' is not valid for plant.kind = 'two_link'"]),
])
def test_bad_record_lists_are_refused_naming_the_field(value, words):
    with pytest.raises(ConfigError) as err:
        _cfg(**{"time.record": value})
    assert err.value.field == "time.record"
    for w in words:
        assert w in str(err.value)


def test_the_core_refuses_them_too():
    for bad, words in ((["u9"], "time.record[0] = 'u9' is not valid"), ([], "time.record = [] is not valid")):
        with pytest.raises(ValueError, match=words.replace("[", r"\[").replace("]", r"\]")):
            _core.validate_config({"time": {"record": bad}})


def test_memory_counts_only_the_kept_fields():
    full = _cfg()
    sub = _cfg(**{"time.record": ["theta", "tip"]})
    assert sub.memory_estimate()[1] == 8.0 * (2 + 2 + 1)
    for cfg in (full, sub, _cfg("single_link", **{"time.record": ["w", "W"]}), _cfg(**{"time.record": ["W", "u2"]})):
        assert cfg.memory_estimate()[1] == _core.record_row_bytes(cfg.to_dict())
    # a long fine run whose full records break the memory limit fits when it keeps the angles alone
    long = {"time.duration": 50.0, "time.record_every": 5e-4, "grid.dx": 0.01, "time.memory_limit": 5e7}
    with pytest.raises(ConfigError, match="time.memory_limit"):
        _cfg(**long)
    assert _cfg(**long, **{"time.record": ["theta"]}).memory_estimate()[1] == 8.0 * 3


def test_left_out_fields_are_no_attributes_and_say_why(tmp_path):
    res = flexarm.Simulator(_cfg(**{"time.record": ["theta"]})).run()
    with pytest.raises(AttributeError, match=r"Results.u1 was not recorded: time.record = \['theta'\]"):
        res.u1
    assert not hasattr(res, "V") and hasattr(res, "theta")
    assert set(res.arrays()) == {"t", "theta", "x1", "x2"}
    with pytest.raises(AttributeError, match="has no attribute 'nothing'"):
        res.nothing
    # the file holds what was kept, and reads back as such; netCDF and MATLAB likewise
    back = Results.load(res.save(tmp_path / "sub.npz"))
    assert back.recorded == res.recorded and np.array_equal(back.theta, res.theta)
    with np.load(tmp_path / "sub.npz") as data:
        assert "u1" not in data.files and "V" not in data.files
    pytest.importorskip("scipy")
    from scipy.io import loadmat

    mat = loadmat(res.to_mat(tmp_path / "sub.mat"))
    assert "theta" in mat and "u1" not in mat


@pytest.mark.parametrize("field", ["tip", "dissipation"])
def test_a_file_that_lacks_a_kept_field_is_refused(tmp_path, field):
    """(dissipation too: only a file written before time.record existed may lack it, read as NaN.)"""
    res = flexarm.Simulator(_cfg(**{"time.record": ["theta", "tip", "dissipation"]})).run()
    path = res.save(tmp_path / "sub.npz")
    with np.load(path) as data:
        members = {k: data[k] for k in data.files if k != field}
    np.savez(tmp_path / "damaged.npz", **members)
    with pytest.raises(ValueError, match=rf"missing \['{field}'\]"):
        Results.load(tmp_path / "damaged.npz")


def test_netcdf_round_trip(tmp_path):
    pytest.importorskip("xarray")
    pytest.importorskip("netCDF4")
    res = flexarm.Simulator(_cfg("single_link", **{"time.record": ["w", "E"]})).run()
    back = type(res).load(res.to_netcdf(tmp_path / "sub.nc"))
    assert back.recorded == res.recorded and np.array_equal(back.w, res.w)
    assert set(res.to_xarray().data_vars) == {"w", "E"}


def test_the_twin_keeps_the_same_fields():
    cfg = _cfg(**{"time.record": ["theta", "inputs", "b"]})
    core = flexarm.Simulator(cfg).run()
    twin = flexarm.reference.Simulator(cfg).run()
    assert twin.recorded == core.recorded
    for name in ("theta", "tau", "f", "b"):
        np.testing.assert_allclose(getattr(twin, name), getattr(core, name), rtol=1e-9, atol=1e-12)


def test_the_summary_has_the_metrics_of_the_kept_fields():
    full = summarize(flexarm.Simulator(_cfg()).run())
    sub = summarize(flexarm.Simulator(_cfg(**{"time.record": ["theta", "f"]})).run())
    for key in ("settling_time_theta1", "final_error_theta2", "peak_f1", "peak_f2_after_0.01s"):
        np.testing.assert_equal(sub[key], full[key])  # (NaN: not settled within the run)
    assert "peak_tau1" not in sub and "V_final" not in sub and "final_a_hat" not in sub
    text = format_summary(sub)
    assert "peak tip forces" in text and "Lyapunov" not in text and "peak torques" not in text
    only_v = format_summary(summarize(flexarm.Simulator(_cfg(**{"time.record": ["V"]})).run()))
    assert only_v.splitlines()[0].startswith("Lyapunov V") and "explicit step limit" not in only_v
    single = format_summary(summarize(flexarm.Simulator(_cfg("single_link", **{"time.record": ["tip"]})).run()))
    assert single.splitlines()[0].startswith("peak tip deflection    w(L)")


def test_figure_sets_draw_what_was_kept():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from flexarm.viz.plot import comparison_figures, paper_figures

    res = flexarm.Simulator(_cfg(**{"time.record": ["theta", "inputs"]})).run()
    assert list(paper_figures(res)) == ["fig3_joint_angles", "fig7_joint_torques", "fig8_tip_forces"]
    other = flexarm.Simulator(_cfg(**{"time.record": ["tip"], "controller.kind": "boundary"})).run()
    assert list(comparison_figures(res, other)) == []
    heavier = flexarm.Simulator(_cfg(**{"time.record": ["tip"], "plant.mt": 2.5})).run()
    with pytest.raises(ValueError, match="must share the plant and the target"):  # before what they recorded
        comparison_figures(res, heavier)
    single = flexarm.Simulator(_cfg("single_link", **{"time.record": ["theta", "tip", "V", "E", "inputs"]})).run()
    assert list(paper_figures(single)) == ["hub_angle", "tip_deflection", "inputs", "dashboard"]
    plt.close("all")


def _cli(*args, cwd):
    return subprocess.run([sys.executable, "-m", "flexarm", *args], cwd=cwd, capture_output=True, text=True)


def test_the_cli_refuses_figures_it_cannot_draw(tmp_path):
    (tmp_path / "sub.toml").write_text('[time]\nduration = 0.2\nrecord = ["theta"]\n')
    run = _cli("run", "sub.toml", "--out", "out", "--quiet", cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    anim = _cli("animate", "out/sub.npz", "--out", "a.gif", "--quiet", cwd=tmp_path)
    assert anim.returncode != 0 and "they lack u1, u2, tip, which time.record left out" in anim.stderr
    assert not (tmp_path / "a.gif").exists()
    (tmp_path / "v.toml").write_text('[time]\nduration = 0.2\nrecord = ["V"]\n')
    assert _cli("run", "v.toml", "--out", "out", "--quiet", cwd=tmp_path).returncode == 0
    plot = _cli("plot", "paper", "out/v.npz", "--out", "figs", cwd=tmp_path)
    assert plot.returncode != 0 and "no figure can be drawn from these results, which hold only V, t" in plot.stderr
    plots = _cli("run", "v.toml", "--out", "out2", "--plots", "--quiet", cwd=tmp_path)
    assert plots.returncode == 0 and "note: --plots drew no figure" in plots.stderr


def test_sweeps_ask_only_for_metrics_the_records_give():
    from flexarm.studies.sweep_spec import SpecError

    base = _cfg(**{"time.record": ["theta"], "time.duration": 0.2})
    table = flexarm.sweep(base, grid={"plant.mt": [0.5, 1.0]}, progress=False)
    assert [c for c in table.columns if "theta" in c] == ["settling_time_theta1", "settling_time_theta2",
                                                          "final_error_theta1", "final_error_theta2"]
    assert "peak_tip_deflection_1" not in table.columns
    with pytest.raises(SpecError, match="'peak_tau1' needs a field that the base configuration's time.record"):
        flexarm.sweep(base, grid={"plant.mt": [0.5]}, metrics=["peak_tau1"], progress=False)
    with pytest.raises(SpecError, match="keeps none of the fields of the default metrics"):
        flexarm.sweep(base.replace(**{"time.record": ["b"]}), grid={"plant.mt": [0.5]}, progress=False)


def test_toml_round_trip_and_partial_results():
    cfg = _cfg(**{"time.record": ["tip", "inputs"]})
    assert flexarm.Config.from_toml(cfg.to_toml()).time.record == ("tip", "inputs")
    bad = cfg.replace(**{"controller.k1": 1e12, "time.integrator": "explicit", "time.dt": 1e-4})
    sim = flexarm.Simulator(bad, check_stability=False)
    with pytest.raises(flexarm.NumericalInstabilityError) as err:
        sim.run()
    part = err.value.partial_results
    assert part.recorded == ("t", "x1", "x2", "tip", "tau", "f") and len(part) >= 1


def test_the_schema_says_what_the_validator_says():
    from flexarm.config import json_schema

    schema = json_schema()["properties"]["time"]["properties"]["record"]
    assert schema["minItems"] == 1 and schema["uniqueItems"] and schema["default"] == ["all"]


@pytest.mark.parametrize("integrator", ["trapezoidal", "adaptive", "radau", "dop853"])
@pytest.mark.parametrize("impl", ["core", "twin"])
def test_records_count_from_a_new_start(integrator, impl):
    """set_state(y0, time=0) three steps into a run (off the record grid of 10 steps): the records are
    those of a new simulator, at 0, 5, 10, ... ms."""
    cfg = flexarm.paper_config().replace(**{"time.integrator": integrator})
    make = flexarm.Simulator if impl == "core" else flexarm.reference.Simulator
    sim = make(cfg)
    y0 = sim.state.copy()
    sim.step(3)
    sim.set_state(y0, time=0.0)
    a, b = sim.run(0.02), make(cfg).run(0.02)
    np.testing.assert_allclose(a.t, [0.0, 0.005, 0.01, 0.015, 0.02], rtol=0, atol=1e-15)
    np.testing.assert_allclose(a.theta, b.theta, rtol=1e-9, atol=1e-12)


def test_results_made_by_hand_need_the_kept_fields():
    cfg = _cfg(**{"time.record": ["theta", "tip"]})
    z = np.zeros
    ok = Results(t=z(2), x1=z(cfg.N1 + 1), x2=z(cfg.N2 + 1), theta=z((2, 2)), tip=z((2, 2)), config=cfg)
    assert ok.recorded == ("t", "theta", "x1", "x2", "tip")
    with pytest.raises(TypeError, match=r"Results: missing tip, which the configuration's time.record"):
        Results(t=z(2), x1=z(cfg.N1 + 1), x2=z(cfg.N2 + 1), theta=z((2, 2)), config=cfg)


def test_animations_and_single_link_comparisons_need_what_they_draw(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    from flexarm.animate import animate
    from flexarm.viz.single_link import comparison_figures

    res = flexarm.Simulator(_cfg(**{"time.record": ["theta", "u1", "u2"]})).run()
    with pytest.raises(ValueError, match="they lack tip, which time.record left out"):
        animate(res, str(tmp_path / "a.gif"))
    keep = {"time.record": ["theta", "tip", "inputs", "V"]}
    classical = flexarm.Simulator(_cfg("single_link", **keep)).run()
    adaptive = flexarm.Simulator(_cfg("single_link", **keep, **{"controller.kind": "adaptive"})).run()
    assert list(comparison_figures(classical, adaptive)) == ["comparison_tip_deflections"]  # (its m̂ panel)
    assert "comparison" in comparison_figures(classical, classical)
    matplotlib.pyplot.close("all")


def test_the_summary_text_keeps_what_a_partly_recorded_line_has():
    """A run that keeps a but not â (or â but not a) still prints the final value it has."""
    from flexarm.analysis.summary import format_summary, summarize

    cfg = flexarm.paper_config().replace(**{"time.duration": 0.2})
    full = format_summary(summarize(flexarm.Simulator(cfg).run()))
    assert "â tracks a (2 %) from" in full and "final a = " in full
    only_a = format_summary(summarize(flexarm.Simulator(cfg.replace(**{"time.record": ["theta", "a"]})).run()))
    assert "final                  a = " in only_a and "â" not in only_a
    only_hat = format_summary(summarize(flexarm.Simulator(cfg.replace(**{"time.record": ["theta", "a_hat"]})).run()))
    assert "â = " in only_hat and "a = " not in only_hat.replace("â = ", "")
