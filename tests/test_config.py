"""Tests of flexarm.config: paper values, derived grid, round trips, replace, validation errors."""
import copy
import dataclasses
import math
import pickle
import warnings

import pytest

from flexarm import config as config_module
from flexarm.config import Params
from flexarm.config import (
    Config,
    ConfigError,
    ControllerConfig,
    GainConditionWarning,
    GridConfig,
    PlantConfig,
    SECTIONS,
    TargetConfig,
    TimeConfig,
    check_gain_condition,
    comparison_config,
    describe,
    field_info,
    paper_config,
)

NOMINAL_CENTERS = (
    (1, 1, 0, 0, 1, 1),
    (2, 1, 0, 0, 1, 2),
    (1, 1, 0, 0, 3, 2),
    (3, 1, 1, 2, 0, 1),
    (2, 1, 2, 2, 1, 0),
    (1, 1, 0, 0, 2, 1),
)


def raises_config_error(match_field, func, *args, **kwargs):
    """Call func, expect ConfigError whose message and .field name ``match_field``; return it."""
    with pytest.raises(ConfigError) as info:
        func(*args, **kwargs)
    assert match_field in str(info.value)
    assert info.value.field is not None and info.value.field.startswith(match_field)
    assert isinstance(info.value, ValueError)
    return info.value


# ------------------------------------------------------------------------------ paper values


def test_defaults_are_the_nominal_case():
    cfg = Config()
    assert cfg == paper_config()
    p = cfg.plant
    assert (p.L1, p.L2, p.EI1, p.EI2, p.rho1, p.rho2) == (0.6, 0.8, 3.5, 4.0, 0.2, 0.2)
    assert (p.Jm1, p.Jm2, p.Jt1, p.Jt2) == (0.2, 0.2, 0.6, 2.0)
    assert (p.m1, p.m2, p.mt, p.tip_moment) == (0.55, 0.65, 2.0, "free")
    assert (cfg.target.theta1d, cfg.target.theta2d) == (0.5, 1.0)
    c = cfg.controller
    assert c.kind == "rbf"
    assert (c.k1, c.k2, c.k3, c.k4, c.k5, c.k6) == (600, 350, 600, 520, 10, 8)
    assert (c.alpha, c.beta) == (7.3, 0.21)
    assert c.sigma == (2000.0,) * 6
    assert c.centers == tuple(tuple(float(v) for v in row) for row in NOMINAL_CENTERS)
    assert c.W0 == (0.05,) * 6
    assert (c.m2_hat, c.mt_hat, c.m2_min, c.mt_max) == (0.58, 2.5, 0.58, 2.5)
    assert cfg.grid.dx == 0.06
    t = cfg.time
    assert (t.integrator, t.dt, t.duration, t.record_every, t.newton_tol) == (
        "trapezoidal", 5e-4, 15.0, 5e-3, 1e-10)


def test_field_types_are_normalised():
    cfg = Config()
    for name in SECTIONS:
        section = getattr(cfg, name)
        for f in dataclasses.fields(section):
            value = getattr(section, f.name)
            if isinstance(value, tuple) and f.name == "record":  # names of record fields
                assert all(type(v) is str for v in value)
            elif isinstance(value, tuple):
                assert all(isinstance(v, (float, tuple)) for v in value)
            elif f.name == "seed" or f.name.endswith("_seed"):
                assert type(value) is int
            elif f.name in ("params", "rtol_blocks", "atol_blocks"):
                assert isinstance(value, Params) and all(type(v) is float for v in value.values())
            else:
                assert type(value) in (float, str), (name, f.name)
    assert all(type(v) is float for row in cfg.controller.centers for v in row)


def test_comparison_case_tables_1_2():
    cfg = comparison_config()
    p = cfg.plant
    assert (p.L1, p.L2, p.EI1, p.EI2, p.rho1, p.rho2) == (0.6, 0.6, 2.0, 4.0, 0.2, 0.2)
    assert (p.Jm1, p.Jm2, p.Jt1, p.Jt2) == (0.05, 0.06, 0.1, 2.0)
    assert (p.m1, p.m2, p.mt) == (0.6, 0.7, 2.0)
    nominal = paper_config()
    for name in ("target", "controller", "grid", "time"):
        assert getattr(cfg, name) == getattr(nominal, name)


def test_every_field_has_metadata():
    for name, cls in SECTIONS.items():
        for f in dataclasses.fields(cls):
            md = f.metadata
            for key in ("unit", "symbol", "doc", "constraint"):
                assert key in md, (name, f.name, key)
            assert md["doc"] and "\n" not in md["doc"]
            assert md["constraint"].describe(f.name)
    plant = {f.name: f.metadata for f in dataclasses.fields(PlantConfig)}
    assert plant["EI1"]["symbol"] == "EI₁" and plant["EI1"]["unit"] == "N m²"
    assert plant["rho2"]["symbol"] == "ρ₂"
    ctrl = {f.name: f.metadata for f in dataclasses.fields(ControllerConfig)}
    assert ctrl["k5"]["symbol"] == "k₅" and "(72)" in ctrl["k5"]["doc"]
    assert "(41)" in ctrl["beta"]["doc"]
    target = {f.name: f.metadata for f in dataclasses.fields(TargetConfig)}
    assert target["theta1d"]["symbol"] == "θ₁d"


def test_field_info():
    info = field_info("controller.beta")
    assert info["symbol"] == "β" and info["default"] == 0.21
    assert info["allowed"] == "0 < beta < 1"
    assert field_info("controller.centers")["default"][0] == [1.0, 1.0, 0.0, 0.0, 1.0, 1.0]
    raises_config_error("plant.EI3", field_info, "plant.EI3")


# ------------------------------------------------------------------------------ derived values


def test_derived_grid_nominal():
    cfg = paper_config()
    assert (cfg.N1, cfg.N2) == (10, 13)
    assert cfg.h1 == pytest.approx(0.06, rel=1e-15)
    assert cfg.h2 == 0.8 / 13
    assert (cfg.grid.N1, cfg.grid.N2, cfg.grid.h1, cfg.grid.h2) == (cfg.N1, cfg.N2, cfg.h1, cfg.h2)
    assert isinstance(cfg.N1, int) and isinstance(cfg.N2, int)
    assert cfg.K == 6
    assert cfg.record_stride == 10 and isinstance(cfg.record_stride, int)
    assert cfg.n_state == 2 * (2 + 10 + 13) + 2 + 6


def test_derived_grid_comparison():
    cfg = comparison_config()
    assert (cfg.N1, cfg.N2) == (10, 10)
    assert cfg.h1 == pytest.approx(0.06) and cfg.h2 == pytest.approx(0.06)
    assert cfg.grid.N2 == 10


def test_state_size_by_kind_and_tip():
    cfg = paper_config()
    assert cfg.replace(**{"controller.kind": "pd"}).n_state == 52
    assert cfg.replace(**{"plant.tip_moment": "rotary"}).n_state == 2 * 27 + 2 + 6


def test_grid_properties_need_lengths():
    grid = GridConfig(dx=0.05)
    assert grid.cells(0.6) == 12 and grid.spacing(0.8) == 0.8 / 16
    with pytest.raises(AttributeError):
        grid.N1
    cfg = Config(grid=grid)
    assert cfg.grid.N1 == 12 and cfg.grid.N2 == 16
    assert cfg.grid == grid
    with pytest.raises(AttributeError):  # the caller's grid was not modified
        grid.N1
    other = cfg.replace(**{"plant.L1": 1.2})
    assert other.grid.N1 == 24 and cfg.grid.N1 == 12


# ------------------------------------------------------------------------------ round trips


def test_dict_round_trip():
    for cfg in (paper_config(), comparison_config()):
        d = cfg.to_dict()
        assert set(d) == {"plant", "target", "controller", "grid", "time", "control", "disturbance", "linear"}
        assert isinstance(d["controller"]["sigma"], list)
        assert isinstance(d["controller"]["centers"][0], list)
        assert Config.from_dict(d) == cfg
    d = paper_config().to_dict()
    d["controller"]["centers"][0][0] = 99.0  # a fresh copy: editing it changes nothing
    assert paper_config().controller.centers[0][0] == 1.0


def test_from_dict_partial_and_does_not_mutate():
    d = {"plant": {"L2": 0.6, "EI1": 2}, "controller": {"W0": [0.1] * 6}}
    snapshot = copy.deepcopy(d)
    cfg = Config.from_dict(d)
    assert d == snapshot
    assert cfg.plant.L2 == 0.6 and cfg.plant.EI1 == 2.0 and type(cfg.plant.EI1) is float
    assert cfg.controller.W0 == (0.1,) * 6
    assert cfg.target == TargetConfig() and cfg.time == TimeConfig()
    assert Config.from_dict({}) == paper_config()


def test_toml_round_trip(tmp_path):
    for cfg in (paper_config(), comparison_config(),
                paper_config().replace(**{"controller.kind": "boundary", "time.dt": 1e-4,
                                          "target.theta1d": -0.25})):
        text = cfg.to_toml()
        back = Config.from_toml(text)
        assert back == cfg
        assert back.to_toml() == text
        path = tmp_path / "cfg.toml"
        cfg.save(path)
        assert Config.load(path) == cfg
        assert Config.load(str(path)) == cfg


def test_toml_has_a_comment_per_field():
    text = paper_config().to_toml()
    lines = text.splitlines()
    for name, cls in SECTIONS.items():
        assert f"[{name}]" in lines
        start = lines.index(f"[{name}]")  # field names repeat across sections (kind): look in this one
        for f in dataclasses.fields(cls):
            idx = next(i for i, line in enumerate(lines) if i > start and line.startswith(f"{f.name} = "))
            assert lines[idx - 1].startswith("# ")
            assert f.metadata["doc"] in lines[idx - 1]
    assert "# EI₁ [N m²]" in text


def test_toml_partial_and_int_values():
    cfg = Config.from_toml('[plant]\nL1 = 1\n\n[controller]\nkind = "pd"\n')
    assert cfg.plant.L1 == 1.0 and type(cfg.plant.L1) is float
    assert cfg.controller.kind == "pd"
    assert cfg.plant.L2 == 0.8


def test_invalid_toml_and_file_errors(tmp_path):
    with pytest.raises(ConfigError, match="invalid TOML"):
        Config.from_toml("[plant\nL1 = ")
    path = tmp_path / "bad.toml"
    path.write_text("[plant]\nEI3 = 1.0\n", encoding="utf-8")
    err = raises_config_error("plant.EI3", Config.load, path)
    assert str(path) in str(err) and "did you mean 'plant.EI2'?" in str(err)


def test_repr_round_trip():
    namespace = {name: getattr(config_module, name) for name in config_module.__all__}
    for cfg in (paper_config(), comparison_config()):
        assert eval(repr(cfg), namespace) == cfg


def test_hash_pickle_copy():
    cfg = paper_config()
    assert hash(cfg) == hash(paper_config())
    again = pickle.loads(pickle.dumps(cfg))
    assert again == cfg and again.grid.N2 == 13
    assert copy.deepcopy(cfg) == cfg


# ------------------------------------------------------------------------------ replace


def test_dotted_replace():
    cfg = paper_config()
    new = cfg.replace(**{"plant.mt": 2.5, "controller.k5": 12})
    assert new.plant.mt == 2.5 and new.controller.k5 == 12.0
    assert type(new.controller.k5) is float
    assert cfg.plant.mt == 2.0 and cfg.controller.k5 == 10.0  # unchanged
    assert new.plant.L1 == cfg.plant.L1 and new.time == cfg.time


def test_replace_sections():
    cfg = paper_config()
    new = cfg.replace(time={"dt": 1e-4}, grid=GridConfig(dx=0.03), **{"time.duration": 2})
    assert new.time.dt == 1e-4 and new.time.duration == 2.0 and new.time.record_every == 5e-3
    assert (new.N1, new.N2) == (20, 27)
    assert dataclasses.replace(cfg, target=TargetConfig(theta1d=0.1)).target.theta1d == 0.1
    assert cfg.plant.replace(EI1=2).EI1 == 2.0
    assert dataclasses.replace(cfg.plant, EI1=2).EI1 == 2.0


def test_replace_validates():
    cfg = paper_config()
    raises_config_error("controller.beta", cfg.replace, **{"controller.beta": 1.5})
    raises_config_error("plant.EI3", cfg.replace, **{"plant.EI3": 1.0})
    raises_config_error("controller.beta", cfg.controller.replace, beta=-1)
    raises_config_error("controller.beta", dataclasses.replace, cfg.controller, beta=2)
    err = raises_config_error("plnt", cfg.replace, **{"plnt.L1": 1.0})
    assert "did you mean 'plant.L1'?" in str(err)
    err = raises_config_error("time.dtt", cfg.replace, time={"dtt": 1e-4})
    assert "did you mean 'time.dt'?" in str(err)


# ------------------------------------------------------------------------------ errors


def test_beta_message_names_field_range_and_value():
    with pytest.raises(ConfigError) as info:
        ControllerConfig(beta=1.5)
    assert str(info.value) == ("controller.beta = 1.5 is out of range: expected 0 < beta < 1 "
                               "(learning rate of (41))")


@pytest.mark.parametrize("dotted, value, words", [
    ("plant.L1", "0.6", "wrong type"),
    ("plant.EI2", None, "wrong type"),
    ("plant.L1", True, "wrong type"),
    ("controller.k5", False, "wrong type"),
    ("plant.rho1", float("nan"), "not finite"),
    ("plant.Jm1", float("inf"), "not finite"),
    ("target.theta1d", float("-inf"), "not finite"),
    ("plant.mt", 0.0, "out of range"),
    ("plant.L2", -0.8, "out of range"),
    ("controller.k1", 0, "out of range"),
    ("controller.alpha", -0.1, "out of range"),
    ("controller.beta", 0.0, "out of range"),
    ("controller.beta", 1.0, "out of range"),
    ("controller.m2_min", 0.0, "out of range"),
    ("controller.mt_max", -2.5, "out of range"),
    ("time.dt", 0.0, "out of range"),
    ("time.dt", 0.2, "out of range"),
    ("time.newton_tol", 1e-2, "out of range"),
    ("time.newton_tol", 0.0, "out of range"),
    ("grid.dx", 0.0, "out of range"),
    ("controller.sigma", "2000", "wrong type"),
    ("controller.sigma", 2000.0, "wrong type"),
    ("controller.sigma", [], "empty"),
    ("controller.sigma", [2000.0] * 5 + [-1.0], "out of range"),
    ("controller.sigma", [2000.0] * 5 + [0.0], "out of range"),
    ("controller.W0", [0.05] * 5 + [float("nan")], "not finite"),
    ("controller.W0", [0.05] * 5 + [True], "wrong type"),
    ("controller.centers", [[1, 1, 0, 0, 1, float("inf")]] * 6, "not finite"),
    ("controller.centers", [[1, 1, 0, 0, 1]] * 6, "has 5 entries"),
    ("controller.centers", [[1, 1, 0, 0, 1, 1, 1]] * 6, "has 7 entries"),
    ("controller.centers", [1.0] * 6, "wrong type"),
    ("controller.kind", "rbff", "not a valid choice"),
    ("controller.kind", 1, "wrong type"),
    ("time.integrator", "rk4", "not a valid choice"),
    ("plant.tip_moment", "clamped", "not a valid choice"),
])
def test_bad_values_raise(dotted, value, words):
    err = raises_config_error(dotted, paper_config().replace, **{dotted: value})
    assert words in str(err)
    assert "expected" in str(err)
    section, _, name = dotted.partition(".")
    err2 = raises_config_error(dotted, SECTIONS[section], **{name: value})
    assert str(err2) == str(err)


def test_out_of_range_message_shows_range_and_value():
    err = raises_config_error("time.dt", TimeConfig, dt=0.25)
    assert "0.25" in str(err) and "0 < dt <= 0.1" in str(err)
    err = raises_config_error("controller.alpha", ControllerConfig, alpha=-1)
    assert "alpha >= 0" in str(err) and "-1" in str(err)


def test_choice_suggestion():
    err = raises_config_error("controller.kind", ControllerConfig, kind="rbff")
    assert "did you mean 'rbf'?" in str(err)
    err = raises_config_error("time.integrator", TimeConfig, integrator="trapezoid")
    assert "did you mean 'trapezoidal'?" in str(err)


def test_neuron_counts_must_agree():
    err = raises_config_error("controller.W0", ControllerConfig, W0=(0.05,) * 5)
    assert "5" in str(err) and "6" in str(err)
    raises_config_error("controller.sigma", ControllerConfig, sigma=(2000.0,) * 7)
    raises_config_error("controller.centers", ControllerConfig, centers=NOMINAL_CENTERS[:3])
    small = ControllerConfig(sigma=[1.0], centers=[[0, 0, 0, 0, 0, 0]], W0=[2.0])
    assert small.K == 1 and small.centers == ((0.0,) * 6,)
    assert Config(controller=small).n_state == 2 * 25 + 2 + 1


def test_numpy_inputs_are_accepted():
    np = pytest.importorskip("numpy")
    c = ControllerConfig(sigma=np.full(6, 2000.0), centers=np.array(NOMINAL_CENTERS),
                         W0=np.full(6, 0.05), k5=np.float64(10), k6=np.int64(8))
    assert c == ControllerConfig()
    assert type(c.k6) is float and type(c.sigma) is tuple


def test_time_cross_checks():
    err = raises_config_error("time.record_every", TimeConfig, record_every=1.2e-3)
    assert "multiple" in str(err) and "time.dt" in str(err)
    raises_config_error("time.record_every", TimeConfig, dt=1e-3, record_every=5e-4)
    err = raises_config_error("time.duration", TimeConfig, duration=1e-4)
    assert "duration >= dt" in str(err)
    raises_config_error("time.record_every", TimeConfig, duration=1.0, record_every=2.0)
    assert TimeConfig(dt=1e-3, duration=1e-3, record_every=1e-3).record_stride == 1
    # multiples within the relative tolerance are accepted
    t = TimeConfig(dt=1e-4, record_every=0.0030000000000000005)
    assert t.record_stride == 30
    assert TimeConfig(dt=1e-4, record_every=3e-3).record_stride == 30


def test_grid_cells_per_link():
    err = raises_config_error("grid.dx", Config, grid=GridConfig(dx=0.5))
    assert "too coarse" in str(err) and "N1 = 1" in str(err)
    err = raises_config_error("grid.dx", Config, grid=GridConfig(dx=1e-5))
    assert "too fine" in str(err) and "5000" in str(err)
    # the limits: 4 cells on the shorter link, 5000 on the longer one
    assert Config(grid=GridConfig(dx=0.6 / 4)).N1 == 4
    raises_config_error("grid.dx", Config, grid=GridConfig(dx=0.6 / 3))
    assert Config(grid=GridConfig(dx=0.8 / 5000)).N2 == 5000
    raises_config_error("grid.dx", Config, grid=GridConfig(dx=0.8 / 5001))
    raises_config_error("grid.dx", paper_config().replace, **{"plant.L2": 0.1})


def test_unknown_keys_and_sections_suggest():
    with pytest.raises(ConfigError) as info:
        Config.from_dict({"plant": {"EI3": 1.0}})
    assert str(info.value) == "unknown key 'plant.EI3'; did you mean 'plant.EI2'?"
    with pytest.raises(ConfigError, match=r"unknown key 'target\.theta_d': it is a field of plant\.kind = "
                                          r"'single_link', not of this plant's \[target\]"):
        Config.from_dict({"target": {"theta_d": 1.0}})
    err = raises_config_error("plnt", Config.from_dict, {"plnt": {}})
    assert "did you mean 'plant'?" in str(err)
    err = raises_config_error("plant.k5", Config.from_dict, {"plant": {"k5": 1.0}})
    assert "did you mean 'controller.k5'?" in str(err)
    err = raises_config_error("controller.xyz", Config.from_dict, {"controller": {"xyz": 1}})
    assert "valid keys" in str(err) and "k5" in str(err)
    raises_config_error("plant", Config.from_dict, {"plant": 3.0})
    with pytest.raises(ConfigError):
        Config.from_dict([("plant", {})])


def test_wrong_section_type():
    raises_config_error("plant", Config, plant=TargetConfig())
    assert Config(plant={"L1": 0.9}).plant.L1 == 0.9


def test_config_is_frozen():
    cfg = paper_config()
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.plant.L1 = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.time = TimeConfig()


# ------------------------------------------------------------------------------ gain condition


def test_gain_condition_values():
    k5, bound, ok = paper_config().gain_condition()
    assert k5 == 10.0 and ok
    assert bound == pytest.approx((0.2 * 0.8 + 2.5) / (2 * 0.58), rel=1e-15)
    assert round(bound, 2) == 2.29
    _, bound_cmp, ok_cmp = comparison_config().gain_condition()
    assert bound_cmp == pytest.approx((0.2 * 0.6 + 2.5) / 1.16) and ok_cmp


def test_check_gain_condition_warns_only_when_violated():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert check_gain_condition(paper_config())[2]
        low_pd = paper_config().replace(**{"controller.k5": 1.0, "controller.kind": "pd"})
        assert not check_gain_condition(low_pd)[2]  # not meaningful for "pd": no warning
    for kind in ("rbf", "boundary"):
        low = paper_config().replace(**{"controller.k5": 2.0, "controller.kind": kind})
        with pytest.warns(GainConditionWarning, match=r"controller\.k5 = 2\.0.*\(72\).*2\.29"):
            k5, bound, ok = check_gain_condition(low)
        assert (k5, ok) == (2.0, False) and bound == pytest.approx(2.2931, abs=1e-4)
    assert issubclass(GainConditionWarning, UserWarning)


def test_describe():
    text = describe(paper_config())
    assert "N1 = 10" in text and "N2 = 13" in text
    assert "h1 = 0.06" in text and "h2 = 0.0615385" in text
    assert "58 entries" in text
    assert "(72)" in text and "2.293" in text and "satisfied" in text
    assert len(text.splitlines()) <= 8
    low = describe(paper_config().replace(**{"controller.k5": 1.0}))
    assert "NOT satisfied" in low
    assert "not used" in describe(paper_config().replace(**{"controller.kind": "none"}))
    assert not math.isnan(paper_config().h2)


def test_replace_takes_the_sub_table_forms_toml_takes_and_refuses_one_field_in_two_forms():
    cfg = paper_config()
    want = cfg.replace(**{"disturbance.f2_kind": "sine", "disturbance.f2_amplitude": 1.0, "disturbance.f2_frequency": 2.0})
    for changes in ({"disturbance.f2.kind": "sine", "disturbance.f2.amplitude": 1.0, "disturbance.f2.frequency": 2.0},
                    {"disturbance.f2": {"kind": "sine", "amplitude": 1.0, "frequency": 2.0}},
                    {"disturbance": {"f2": {"kind": "sine", "amplitude": 1.0, "frequency": 2.0}}},
                    {"disturbance.f2": {"kind": "sine"}, "disturbance.f2.amplitude": 1.0,
                     "disturbance": {"f2_frequency": 2.0}}):
        assert cfg.replace(**changes) == want, changes
    assert Config.from_toml('[disturbance]\nf2.kind = "sine"\nf2.amplitude = 1.0\nf2.frequency = 2.0\n') == want
    twice = [({"plant.L1": 0.7, "plant": {"L1": 0.9}}, r"plant\.L1 is given twice"),
             ({"disturbance.f2_kind": "sine", "disturbance.f2.kind": "step"}, r"disturbance\.f2_kind is given twice"),
             ({"disturbance.f2": {"kind": "sine"}, "disturbance": {"f2": {"kind": "step"}}},
              r"disturbance\.f2_kind is given twice"),
             ({"disturbance.f2.kind": "sine", "disturbance.f2": {"kind": "step"}}, r"disturbance\.f2\.kind is given twice")]
    for changes, message in twice:
        with pytest.raises(ConfigError, match=message):
            cfg.replace(**changes)
    with pytest.raises(ConfigError, match=r"unknown channel 'disturbance\.f9'"):
        cfg.replace(**{"disturbance.f9.kind": "sine"})
    assert cfg.replace(**{"plant.L1": 0.7, "plant": {"L2": 0.9}}).plant.L2 == 0.9   # two fields, two forms: fine


def test_a_check_across_fields_names_the_change_that_broke_it():
    """time.dt = 0.05 leaves record_every = 5e-3 off the new step grid: the message names the field
    that is now wrong and the change that made it so (the user set dt, not record_every)."""
    with pytest.raises(ConfigError, match=r"time\.record_every = 0\.005 is not a multiple of time\.dt = 0\.05 s.*"
                                          r"\(after the change of time\.dt: change time\.record_every with it") as info:
        paper_config().replace(**{"time.dt": 0.05})
    assert info.value.field == "time.record_every"
    with pytest.raises(ConfigError) as info:                  # the field set is the one at fault: no note
        paper_config().replace(**{"time.record_every": 1e-4})
    assert "after the change" not in str(info.value)
    with pytest.raises(ConfigError, match=r"after the change of time\.duration"):
        paper_config().replace(**{"time.duration": 1e-3})     # record_every > duration now


def test_fields_the_chosen_kinds_ignore_are_reported(tmp_path):
    import subprocess
    import sys

    from flexarm.config import ignored_fields

    assert ignored_fields(paper_config()) == {}
    cfg = paper_config().replace(**{"controller.kind": "pd", "controller.alpha": 0.5, "controller.k1": 500.0,
                                    "disturbance.f2_kind": "step", "disturbance.f2_frequency": 3.0,
                                    "disturbance.f2_time": 0.1, "disturbance.q1_shape": [[0.0, 1.0], [1.0, 2.0]],
                                    "time.rtol": 1e-3, "target.ramp_time": 2.0, "linear.measurements": ["e1"],
                                    "control.seed": 4})
    found = ignored_fields(cfg)
    assert set(found) == {"controller.alpha", "disturbance.f2_frequency", "disturbance.q1_shape", "time.rtol",
                          "target.ramp_time", "linear.measurements", "control.seed"}
    assert found["controller.alpha"] == "controller.kind = 'pd' does not read it"
    assert found["disturbance.f2_frequency"] == "disturbance.f2_kind = 'step' does not read it"
    sl = paper_config().replace(**{"plant.kind": "single_link", "controller.kind": "pd", "controller.ks": 3.0})
    assert set(ignored_fields(sl)) == {"controller.ks"}
    from flexarm.config import describe

    assert "ignored: controller.alpha (controller.kind = 'pd' does not read it)" in describe(cfg)
    path = tmp_path / "pd.toml"
    path.write_text('[controller]\nkind = "pd"\nalpha = 0.5\n[time]\nduration = 0.01\n', encoding="utf-8")
    run = subprocess.run([sys.executable, "-m", "flexarm", "run", str(path), "--out", str(tmp_path / "o"), "--quiet"],
                         capture_output=True, text=True)
    assert run.returncode == 0 and "note: controller.alpha is ignored" in run.stderr, run.stderr
