"""Plants as data: the registries of the core and of the Python layer agree, a plant's schema is the one
owner of its measurements, inputs and records, and plant.kind selects the plant."""
import numpy as np
import pytest

import flexarm
from flexarm import _core
from flexarm.config import PLANT_KINDS, Config, ConfigError, paper_config
from flexarm.controllers import MEASUREMENTS
from flexarm.plants import PLANTS, get_plant


def test_the_core_and_python_registries_name_the_same_plants_and_laws():
    assert list(_core.PLANTS) == list(PLANTS) == list(PLANT_KINDS) == ["two_link", "single_link"]  # one order
    for kind, plant in PLANTS.items():
        core = _core.plant_schema(kind)
        assert core == _core.PLANTS[kind] and core["name"] == kind == plant.kind
        assert tuple(name for name, _, _ in core["controllers"]) == plant.laws
        assert plant.sections["plant"]().kind == kind


def test_the_module_level_schema_is_the_default_plants():
    two = _core.PLANTS["two_link"]
    assert tuple(m[0] for m in two["measurements"]) == _core.MEASUREMENTS == MEASUREMENTS
    assert two["records"] == _core.RECORD_FIELDS and two["controllers"] == _core.CONTROLLERS
    assert [i[0] for i in two["inputs"]] == ["tau1", "tau2", "f1", "f2"] and two["estimate"] == "a_hat"
    assert [i[3] for i in two["inputs"]] == ["tau_max", "tau_max", "f_max", "f_max"]
    assert [(c[0], c[2]) for c in two["channels"]] == [("tau1", False), ("tau2", False), ("f1", False),
                                                       ("f2", True), ("q1", False), ("q2", True)]


def test_plant_kind_defaults_to_the_paper_arm_and_older_files_load_unchanged(tmp_path):
    assert paper_config().plant.kind == "two_link"
    old = tmp_path / "old.toml"
    old.write_text("[plant]\nL1 = 0.7\n\n[controller]\nkind = \"pd\"\n")   # written before plant.kind existed
    cfg = Config.from_toml(old.read_text())
    assert cfg.plant.kind == "two_link" and cfg.plant.L1 == 0.7
    assert Config.from_toml(cfg.to_toml()) == cfg and 'kind = "two_link"' in cfg.to_toml()
    assert _core.validate_config(cfg.to_dict())["plant"]["kind"] == "two_link"


def test_an_unknown_plant_is_refused_naming_the_registry():
    with pytest.raises(ConfigError, match=r"plant\.kind = 'three_link' is not a valid choice: expected one of 'two_link'"):
        paper_config().replace(**{"plant.kind": "three_link"})
    with pytest.raises(ValueError, match=r"plant\.kind = 'three_link' is not valid: expected one of 'two_link'"):
        _core.validate_config({"plant": {"kind": "three_link"}})
    with pytest.raises(ValueError, match=r"plant\.kind = 'three_link' is not valid"):
        _core.plant_schema("three_link")
    with pytest.raises(KeyError, match="the plants are two_link"):
        get_plant("three_link")


def test_an_unknown_law_is_refused_with_the_plants_laws():
    with pytest.raises(ValueError, match=r"controller\.kind = 'lqr' is not valid: expected one of 'rbf', 'boundary', "
                                         r"'adaptive', 'identifier', 'pd', 'none'"):
        _core.validate_config({"controller": {"kind": "lqr"}})


def test_the_simulator_names_its_plant_and_its_blocks_come_from_the_plant():
    sim = flexarm.Simulator(paper_config())
    assert sim.plant_kind == sim._core.plant_kind == "two_link"
    lay = sim.layout
    n1, n2 = sim._core.N1, sim._core.N2
    assert (n1, n2) == (10, 13)
    assert lay["theta"] == slice(0, 2, 1) and lay["u1"] == slice(2, 2 + n1, 1) and lay["u2"] == slice(12, 25, 1)
    assert lay["rates"] == slice(25, 50, 1) and lay["I"] == slice(50, 52, 1) and lay["W"] == slice(52, 58, 1)
    names = [sim._core.component_name(i) for i in range(sim.n_state)]
    assert names[:3] == ["theta1", "theta2", "u1[1]"] and names[25] == "dtheta1" and names[-1] == "W[5]"
    m = sim.measurements(sim.state)
    assert m.shape == (len(MEASUREMENTS),) and np.all(np.isfinite(m[:-2]))


def test_held_inputs_are_the_plants_inputs():
    sim = flexarm.Simulator(paper_config().replace(**{"controller.kind": "none"}))
    with pytest.raises(ValueError, match=r"expected 4 numbers \(tau1, tau2 in N m, f1, f2 in N\)"):
        sim.hold((1.0, 2.0, 3.0))
    sim.hold((1.0, 2.0, 3.0, 4.0))
    inputs = sim.inputs(sim.state)
    assert [inputs[k] for k in ("tau1", "tau2", "f1", "f2")] == [1.0, 2.0, 3.0, 4.0]


def test_a_python_law_declares_its_plants_and_what_it_reads():
    from flexarm.controllers import Controller, PythonRBFController

    class Elsewhere(Controller):
        plants = ("single_link",)

        def compute(self, m, x):
            return (0.0, 0.0, 0.0, 0.0), 0.0, None

    with pytest.raises(ValueError, match=r"written for plant\.kind in \('single_link',\), not 'two_link'; that "
                                         r"plant's measurements are theta1, theta2, dtheta1"):
        flexarm.Simulator(paper_config(), controller=Elsewhere())

    class Misread(Controller):
        reads = ("theta1", "w_tip")

        def compute(self, m, x):
            return (0.0, 0.0, 0.0, 0.0), 0.0, None

    with pytest.raises(ValueError, match=r"reads 'w_tip', which plant\.kind = 'two_link' does not measure; its "
                                         r"measurements are theta1, "):
        flexarm.Simulator(paper_config(), controller=Misread())

    class Undeclared(Controller):
        reads = ("e1", "de1")

        def compute(self, m, x):
            return (-m.e1 - m.de1 - m.e2, 0.0, 0.0, 0.0), 0.0, None   # e2 is not declared

    with pytest.raises(AttributeError, match=r"no measurement 'e2'; available \(to this law\): e1, de1"):
        flexarm.Simulator(paper_config().replace(**{"time.duration": 0.01}), controller=Undeclared()).run()

    cfg = paper_config().replace(**{"time.duration": 0.05})   # the paper's law, declared, is the built-in one
    a = flexarm.Simulator(cfg, controller=PythonRBFController(cfg)).run()
    b = flexarm.Simulator(cfg).run()
    assert np.abs(a.theta - b.theta).max() < 1e-12 and np.abs(a.a_hat - b.a_hat).max() < 1e-12


def test_a_law_returning_the_wrong_number_of_inputs_is_told_the_plants_inputs():
    from flexarm.controllers import Controller

    class Three(Controller):
        def compute(self, m, x):
            return (0.0, 0.0, 0.0), 0.0, None

    with pytest.raises(TypeError, match=r"expected \(\(tau1, tau2, f1, f2\), a_hat, dx\)"):
        flexarm.Simulator(paper_config().replace(**{"time.duration": 0.01}), controller=Three()).run()


@pytest.mark.parametrize("attr, value", [("plants", "two_link"), ("reads", "theta1"), ("plants", (1,)),
                                         ("reads", 3.0)])
def test_a_laws_declarations_of_the_wrong_type_are_refused(attr, value):
    from flexarm.controllers import Controller

    law = type("Odd", (Controller,), {attr: value, "compute": lambda self, m, x: ((0.0,) * 4, 0.0, None)})()
    with pytest.raises(TypeError, match=rf"Odd\.{attr} = .* has the wrong type: expected a tuple of names"):
        flexarm.Simulator(paper_config(), controller=law)
