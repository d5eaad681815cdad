"""The single link (plant.kind = "single_link") through every layer: its configuration (sections, checks,
TOML, replace), the core's and the Python layer's agreement on it, its results (files and labelled data),
its laws (built-in, Python, compiled), the command line, summaries and sweeps.  Its physics is in
tests/test_single_link_physics.py, its twin in tests/test_single_link_twin.py."""
import json
import math
import subprocess
import sys

import numpy as np
import pytest

import flexarm
from flexarm import _core
from flexarm.config import (Config, ConfigError, SingleLinkControllerConfig, SingleLinkPlantConfig, json_schema,
                            paper_config, sections_of)
from flexarm.controllers import CompiledController, Controller
from flexarm.results import Results, SingleLinkResults

SHORT = {"time": {"duration": 0.5}}


def single(**sections):
    d = {"plant": {"kind": "single_link"}, **SHORT}
    for name, fields in sections.items():
        d[name] = {**d.get(name, {}), **fields}
    return Config.from_dict(d)


# ------------------------------------------------------------------------------------ configuration
def test_the_plants_sections_and_defaults_are_the_cores():
    """Each plant's Python sections hold the same fields and defaults as the core's (one owner: the core's
    registry checks against the Python field list)."""
    for kind in ("two_link", "single_link"):
        core = _core.PLANTS[kind]["defaults"]
        ours = Config.from_dict({"plant": {"kind": kind}}).to_dict()
        assert set(core) == set(ours) == set(sections_of(kind))
        for name in core:
            assert core[name] == ours[name], (kind, name)
        assert _core.validate_config(ours) == ours


def test_state_sizes_and_record_bytes_agree_with_the_core():
    for cfg in (single(), single(plant={"Jt": 0.01}), single(controller={"kind": "adaptive"}),
                single(grid={"dx": 0.02})):
        sim = flexarm.Simulator(cfg)
        assert cfg.n_state == sim.n_state
        assert cfg.memory_estimate()[1] == _core.record_row_bytes(cfg.to_dict())
        assert cfg.n_positions == sim.layout["q"].stop


def test_kind_selects_the_sections_and_toml_round_trips(tmp_path):
    cfg = single(plant={"mt": 1.25, "Jt": 0.02}, controller={"kind": "adaptive", "gamma": 2.0},
                 disturbance={"f": {"kind": "sine", "amplitude": 0.1, "frequency": 2.0}})
    assert isinstance(cfg.plant, SingleLinkPlantConfig) and isinstance(cfg.controller, SingleLinkControllerConfig)
    assert (cfg.N, cfg.h) == (13, pytest.approx(0.8 / 13)) and cfg.cells == {"N": 13}
    assert cfg.disturbance.active() == ("f",)
    path = tmp_path / "sl.toml"
    cfg.save(path)
    assert Config.load(path) == cfg and Config.from_dict(cfg.to_dict()) == cfg
    assert eval(repr(cfg), vars(flexarm.config)) == cfg
    # switching the plant brings its own sections at their defaults; the common ones stay
    two = cfg.replace(**{"plant.kind": "two_link"})
    assert two.plant == paper_config().plant and two.grid == cfg.grid and two.controller.kind == "rbf"
    back = paper_config().replace(**{"plant.kind": "single_link", "plant.L": 1.0, "time.dt": 2.5e-4})
    assert back.plant.L == 1.0 and back.target.profile == "quintic" and back.time.dt == 2.5e-4


@pytest.mark.parametrize("changes, field, words", [
    ({"plant.L1": 0.5}, "plant.L1", "it is a field of plant.kind = 'two_link', not of this plant's [plant]; did you "
                                    "mean 'plant.L'"),
    ({"controller.k1": 5.0}, "controller.k1", "it is a field of plant.kind = 'two_link', not of this plant's "
                                              "[controller]"),
    ({"plant.EI": -1.0}, "plant.EI", "EI > 0"),
    ({"plant.mt": math.nan}, "plant.mt", "mt"),
    ({"controller.kind": "rbf"}, "controller.kind", "expected one of 'classical', 'pd', 'adaptive', 'none', 'linear'"),
    ({"controller.m_hat": 9.0}, "controller.m_hat", "within [m_min, m_max]"),
    ({"controller.m_max": 0.01}, "controller.m_max", "greater than controller.m_min"),
    ({"grid.dx": 0.5}, "grid.dx", "N = 2 cells"),
    ({"disturbance.f1_kind": "sine"}, "disturbance.f1_kind", "unknown key"),
    ({"disturbance.f.kind": "sine", "disturbance.f.amplitude": 1.0, "disturbance.f.frequency": 5000.0},
     "disturbance.f_frequency", "Nyquist"),
    ({"plant.mt_schedule": [[0.00025, 1.0]]}, "plant.mt_schedule", "multiple of time.dt"),
    ({"target.theta1d": 1.0}, "target.theta1d", "did you mean 'target.theta_d'"),
])
def test_bad_values_name_the_field_the_range_and_the_value(changes, field, words):
    with pytest.raises(ConfigError) as err:
        single().replace(**changes)
    assert err.value.field.startswith(field) and words in str(err.value)


def test_the_core_refuses_what_the_python_layer_refuses():
    for d, field in (({"plant": {"kind": "single_link", "L": 0.0}}, "plant.L"),
                     ({"plant": {"kind": "single_link"}, "controller": {"kind": "boundary"}}, "controller.kind"),
                     ({"plant": {"kind": "single_link", "Jt": -1.0}}, "plant.Jt"),
                     ({"plant": {"kind": "single_link"}, "disturbance": {"q_shape": [[0.5, 1.0]]}}, "disturbance.q_shape")):
        with pytest.raises(ValueError, match=field.replace(".", r"\.")):
            _core.validate_config(d)


def test_json_schema_and_field_info_of_the_single_link():
    schema = json_schema("single_link")
    assert set(schema["properties"]["plant"]["properties"]) == set(SingleLinkPlantConfig.field_names())
    assert schema["properties"]["target"]["properties"]["profile"]["default"] == "quintic"
    assert flexarm.config.field_info("plant.Jh", "single_link")["unit"] == "kg m²"


# ------------------------------------------------------------------------------------------ results
def test_a_run_returns_the_plants_results_and_they_persist(tmp_path):
    cfg = single(controller={"kind": "adaptive"}, plant={"mt_schedule": [[0.25, 1.0]]})
    res = flexarm.Simulator(cfg).run()
    assert isinstance(res, SingleLinkResults) and not isinstance(res, Results)
    n = len(res)
    assert res.theta.shape == res.tip.shape == res.m_hat.shape == (n,) and res.w.shape == (n, cfg.N + 1)
    assert np.all(res.w[:, 0] == 0.0) and np.array_equal(res.w[:, -1], res.tip)
    assert res.x[-1] == pytest.approx(cfg.plant.L) and res.W.shape == (n, 3)
    assert res.payload[0] == 0.5 and res.payload[-1] == 1.0
    np.testing.assert_array_equal(res.m_hat, res.W[:, 2])
    back = Results.load(res.save(tmp_path / "run.npz"))
    assert type(back) is SingleLinkResults and back.config == cfg
    for name in res.SCHEMA:
        np.testing.assert_array_equal(getattr(back, name), getattr(res, name))
    pytest.importorskip("xarray")
    ds = res.to_xarray()
    assert ds["w"].dims == ("t", "x") and ds["theta"].attrs["units"] == "rad"
    df = res.to_dataframe()
    assert {"theta", "tip", "tau", "f", "m_hat"} <= set(df.columns)
    pytest.importorskip("scipy")
    from scipy.io import loadmat

    mat = loadmat(res.to_mat(tmp_path / "run.mat"))
    np.testing.assert_array_equal(mat["w"], res.w)


def test_a_damaged_single_link_file_is_named(tmp_path):
    res = flexarm.Simulator(single()).run()
    arrays = {k: getattr(res, k) for k in res.SCHEMA}
    arrays["w"] = arrays["w"][:, :-1]
    np.savez(tmp_path / "bad.npz", **arrays, config_toml=np.array(res.config.to_toml()),
             diagnostics_json=np.array("{}"))
    with pytest.raises(ValueError, match=r"bad\.npz: w has shape \(101, 13\), expected \(101, 14\).*the configuration's grid"):
        Results.load(tmp_path / "bad.npz")


# --------------------------------------------------------------------------------------------- laws
def test_a_python_law_and_a_compiled_law_reproduce_the_builtin_classical_law():
    cfg = single(target={"theta_d": 0.3})
    ref = flexarm.Simulator(cfg).run()
    g = cfg.controller

    class Classical(Controller):
        plants = ("single_link",)
        reads = ("e", "de", "yL_dot")

        def compute(self, m, x):
            return (-g.kp * m.e - g.kd * m.de, -g.ks * m.yL_dot), 0.0, None

    names = [m[0] for m in _core.PLANTS["single_link"]["measurements"]]
    ie, ide, iv = names.index("e"), names.index("de"), names.index("yL_dot")

    def law(m, x, p, u, dx):
        u[0] = -p[0] * m[ie] - p[1] * m[ide]
        u[1] = -p[2] * m[iv]
        u[2] = 0.0

    for ctrl in (Classical(), CompiledController(law, params=[g.kp, g.kd, g.ks])):
        res = flexarm.Simulator(cfg, controller=ctrl).run()
        np.testing.assert_allclose(res.w, ref.w, rtol=0, atol=1e-13)
        np.testing.assert_allclose(res.tau, ref.tau, rtol=0, atol=1e-12)


def test_a_law_of_the_other_plant_is_refused_listing_this_plants_signals():
    class TwoLinkLaw(Controller):
        plants = ("two_link",)

        def compute(self, m, x):
            return (0.0, 0.0, 0.0, 0.0), 0.0, None

    with pytest.raises(ValueError, match="not 'single_link'.*theta, dtheta, e, de, wL, yL_dot"):
        flexarm.Simulator(single(), controller=TwoLinkLaw())
    # a built-in law of the other plant, by name: through the configuration's every path
    refused = r"controller.kind = 'rbf' is not valid for plant.kind = 'single_link': it is a law of plant.kind = " \
              r"'two_link'; expected one of 'classical', .* signals theta, dtheta, e, de, wL, yL_dot"
    with pytest.raises(flexarm.ConfigError, match=refused):
        single(controller={"kind": "rbf"})
    with pytest.raises(flexarm.ConfigError, match=refused):
        single().replace(**{"controller.kind": "rbf"})
    with pytest.raises(flexarm.ConfigError, match=r"'classical' is not valid for plant.kind = 'two_link'.*theta1, "):
        flexarm.Config.from_dict({"controller": {"kind": "classical"}})
    sim = flexarm.Simulator(single(controller={"kind": "none"}))
    with pytest.raises(ValueError, match=r"expected 2 numbers \(tau in N m, f in N\)"):
        sim.hold((1.0, 2.0, 3.0, 4.0))


# ------------------------------------------------------------------------------ analysis and studies
def test_modes_summary_and_sweep_of_the_single_link():
    from flexarm.analysis import modes
    from flexarm.analysis.summary import format_summary, summarize
    from flexarm.studies import sweep

    m = modes(single())
    assert not m.unstable and set(m.shapes) == {"w"} and m.u1 is None
    assert m.shapes["w"].shape == (m.omega.size, 14)
    res = flexarm.Simulator(single(controller={"kind": "adaptive"}, time={"duration": 3.0})).run()
    s = summarize(res)
    assert s["final_payload"] == 0.5 and abs(s["final_m_hat"] - 0.5) < 0.02
    assert "m̂ =" in format_summary(s)
    table = sweep(grid={"plant.mt": [0.2, 1.0]}, base_config=single(), workers=1)
    assert list(table["status"]) == ["ok", "ok"]
    assert "settling_time_theta" in table.columns


def test_the_command_line_writes_runs_and_checks_a_single_link(tmp_path):
    out = subprocess.run([sys.executable, "-m", "flexarm", "config", "--plant", "single_link"], capture_output=True,
                         text=True, check=True).stdout
    path = tmp_path / "sl.toml"
    path.write_text(out.replace("duration = 15.0", "duration = 0.5"))
    assert Config.load(path).kind == "single_link"
    run = subprocess.run([sys.executable, "-m", "flexarm", "run", str(path), "--out", str(tmp_path / "o"), "--json"],
                         capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    report = json.loads(run.stdout)
    assert "settling_time_theta" in report["summary"]
    check = subprocess.run([sys.executable, "-m", "flexarm", "check", "--json", str(path)], capture_output=True,
                           text=True)
    assert check.returncode == 0, check.stderr
    assert json.loads(check.stdout)["grid"]["N"] == 13
    bad = subprocess.run([sys.executable, "-m", "flexarm", "config", "--plant", "three_link"], capture_output=True,
                         text=True)
    assert bad.returncode == 2 and "expected one of two_link, single_link" in bad.stderr


def test_the_plants_page_snippets_run(capsys):
    import os
    import re

    path = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "docs", "plants.md")
    with open(path, encoding="utf-8") as fh:
        snippets = re.findall(r"```python\n(.*?)```", fh.read(), flags=re.S)
    assert snippets
    for k, code in enumerate(snippets):
        exec(compile(code, f"plants.md[{k}]", "exec"), {})
    printed = capsys.readouterr().out.split()
    assert abs(float(printed[0]) - 0.5) < 1e-3 and float(printed[1]) < 0.08   # at the target, the tip small


def test_a_law_without_an_estimate_has_none_in_the_summary():
    """pd and classical estimate nothing: the summary's estimate is NaN (null in JSON), its tracking time too,
    and the text says so, instead of an estimate of 0 kg that never tracks."""
    from flexarm.analysis.summary import format_summary, jsonable, summarize

    s = summarize(flexarm.Simulator(single(controller={"kind": "classical"})).run())
    assert np.isnan(s["final_m_hat"]) and np.isnan(s["m_hat_tracking_time"]) and s["final_payload"] == 0.5
    assert "no estimate (m̂ stayed 0 throughout)" in format_summary(s)
    assert jsonable(s)["final_m_hat"] is None
    arm = summarize(flexarm.Simulator(flexarm.paper_config().replace(
        **{"controller.kind": "pd", "time.duration": 0.2})).run())
    assert np.isnan(arm["final_a_hat"]) and np.isnan(arm["a_hat_tracking_time"]) and arm["final_a"] > 0.5
    assert "â                      none (â stayed 0 throughout: no estimate)" in format_summary(arm)
    estimated = summarize(flexarm.Simulator(single(controller={"kind": "adaptive"})).run())
    assert 0.0 < estimated["final_m_hat"] and "m̂ = " in format_summary(estimated)
