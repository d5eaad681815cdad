"""A law of your own's parameters in the configuration, [controller.params] (docs/controllers.md): a table
of named numbers in every plant's [controller] section, which no built-in law reads; Config.replace,
TOML, sweeps and the command line (``--controller FILE.py:Class``) carry and vary them."""
from __future__ import annotations

import json
import subprocess
import sys

import pytest

import flexarm
from flexarm import _core
from flexarm.config import ConfigError, Params, ignored_fields, paper_config

LAW = '''
import flexarm
from flexarm.controllers import Controller


class GainPD(Controller):
    """Joint PD whose gains are [controller.params] kp, kd."""

    def __init__(self, cfg):
        self.kp = cfg.controller.params.get("kp", 100.0)
        self.kd = cfg.controller.params.get("kd", 20.0)

    def compute(self, m, xc):
        return [-self.kp * m.e1 - self.kd * m.de1, -self.kp * m.e2 - self.kd * m.de2, 0.0, 0.0], 0.0, None
'''


def test_the_table_in_python_toml_and_the_core():
    cfg = paper_config().replace(**{"controller.params.kp": 150.0, "controller.params.kd": 30})
    assert cfg.controller.params == {"kp": 150.0, "kd": 30.0} and isinstance(cfg.controller.params, Params)
    more = cfg.replace(**{"controller.params.kp": 200.0})  # one entry changed, the others kept
    assert more.controller.params == {"kp": 200.0, "kd": 30.0} and cfg.controller.params["kp"] == 150.0
    assert cfg.replace(**{"controller.params": {}}).controller.params == {}
    assert flexarm.Config.from_toml(cfg.to_toml()) == cfg and "params = {kp = 150.0, kd = 30.0}" in cfg.to_toml()
    assert flexarm.Config.from_toml("[controller.params]\nkp = 150.0\nkd = 30.0\n") == cfg
    assert flexarm.Config.from_dict(cfg.to_dict()) == cfg and hash(cfg.controller) == hash(cfg.replace().controller)
    assert eval(repr(cfg.controller.params), {"Params": Params}) == cfg.controller.params
    assert _core.validate_config(cfg.to_dict())["controller"]["params"] == {"kp": 150.0, "kd": 30.0}
    assert ignored_fields(cfg) == {}  # a law of your own reads them, whatever controller.kind says
    single = paper_config().replace(**{"plant.kind": "single_link", "controller.params.gain": 2.0})
    assert single.controller.params == {"gain": 2.0}
    schema = flexarm.config.json_schema()["properties"]["controller"]["properties"]["params"]
    assert schema["type"] == "object"
    # the built-in laws run as before: the table is only carried
    a = flexarm.Simulator(paper_config().replace(**{"time.duration": 0.05})).run()
    b = flexarm.Simulator(cfg.replace(**{"time.duration": 0.05})).run()
    assert (a.theta == b.theta).all()


@pytest.mark.parametrize("changes,match", [
    ({"controller.params.1x": 2.0}, "controller.params = '1x' has a key that is not a valid name"),
    ({"controller.params.g": "a"}, "controller.params.g = 'a' has the wrong type"),
    ({"controller.params.g": float("nan")}, "controller.params.g"),
    ({"controller.params": [1.0]}, "controller.params = \\[1.0\\] has the wrong type"),
])
def test_bad_tables_name_the_entry(changes, match):
    with pytest.raises(ConfigError, match=match) as err:
        paper_config().replace(**changes)
    assert "after the change" not in str(err.value)


def test_run_and_sweep_build_a_law_of_your_own_from_the_configuration(tmp_path):
    (tmp_path / "mylaw.py").write_text(LAW, encoding="utf-8")
    (tmp_path / "run.toml").write_text("[controller.params]\nkp = 150.0\nkd = 30.0\n[time]\nduration = 0.2\n",
                                       encoding="utf-8")
    run = subprocess.run([sys.executable, "-m", "flexarm", "run", "run.toml", "--controller", "mylaw.py:GainPD",
                          "--out", "o", "--json"], cwd=tmp_path, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    res = flexarm.Results.load(str(tmp_path / "o" / "run.npz"))
    assert res.diagnostics["controller"] == "GainPD"
    (tmp_path / "spec.toml").write_text('[config]\ntime = {duration = 0.3}\n[grid]\n"controller.params.kp" = [50.0, '
                                        '200.0]\n', encoding="utf-8")
    sweep = subprocess.run([sys.executable, "-m", "flexarm", "sweep", "spec.toml", "--controller", "mylaw.py:GainPD",
                            "--out", "sw", "--quiet", "--json"], cwd=tmp_path, capture_output=True, text=True)
    assert sweep.returncode == 0, sweep.stderr
    import csv

    with open(tmp_path / "sw" / "spec.csv", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    errors = [abs(float(r["final_error_theta1"])) for r in rows]
    assert [float(r["controller.params.kp"]) for r in rows] == [50.0, 200.0] and errors[1] < 0.5 * errors[0]
    bad = subprocess.run([sys.executable, "-m", "flexarm", "run", "run.toml", "--controller", "nofile.py:X", "--out",
                          "o2"], cwd=tmp_path, capture_output=True, text=True)
    assert bad.returncode == 2 and "--controller: law 'nofile.py:X': no file 'nofile.py'" in bad.stderr
    json.loads(run.stdout)


def test_replace_merges_entries_into_the_table_it_keeps():
    base = paper_config().replace(**{"controller.params": {"a": 1.0}})
    given = {"x": 1.0}
    with pytest.raises(ConfigError, match="controller.params is given twice"):
        base.replace(**{"controller.params": given, "controller.params.b": 2.0})
    with pytest.raises(ConfigError, match="controller.params is given twice"):
        base.replace(**{"controller.params.b": 2.0, "controller.params": given})
    assert given == {"x": 1.0}  # the caller's mapping is never changed
    other = paper_config().replace(**{"controller.params": {"z": 5.0}})
    merged = base.replace(controller=other.controller, **{"controller.params.b": 2.0})
    assert merged.controller.params == {"z": 5.0, "b": 2.0}
    assert base.replace(**{"controller.params": Params({"q": 1.0})}).controller.params == {"q": 1.0}
