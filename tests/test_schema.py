"""One schema, owned by the core: measurements, record fields, laws and the state layout.

Python, the NumPy twin and the docs read or are checked against what the compiled module exports.
"""
import os
import re

import numpy as np
import pytest

import flexarm
from flexarm import _core, reference
from flexarm.config import CONTROLLER_KINDS, paper_config
from flexarm.controllers import MEASUREMENTS, MEASUREMENT_UNITS, ORACLE
from flexarm.results import FIELDS

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
LAWS = [name for name, _, _ in _core.CONTROLLERS]
#: What a law needs besides its kind: the linear law its matrices (two states, three measurements).
LAW_FIELDS = {"linear": {"linear.measurements": ["e1", "u2E", "z2E_dot"], "linear.A": [[-5.0, 1.0], [0.0, -2.0]],
                         "linear.B": [[1.0, 0.0, 0.5], [0.0, 2.0, 0.0]], "linear.C": [[-3.0, 0.0], [0.0, 1.0],
                                                                                     [0.0, 0.0], [1.0, 1.0]],
                         "linear.x0": [0.1, -0.2]}}


def law_config(kind, **fields):
    return paper_config().replace(**{"controller.kind": kind, **LAW_FIELDS.get(kind, {}), **fields})


def test_measurements_are_the_cores_in_python_and_in_the_twin():
    assert MEASUREMENTS == tuple(_core.MEASUREMENTS) == reference.MEASUREMENTS
    assert ORACLE == ("a", "a_dot") and set(MEASUREMENT_UNITS) == set(MEASUREMENTS)


@pytest.mark.parametrize("kind", LAWS)
@pytest.mark.parametrize("tip", ["free", "rotary"])
def test_the_measurement_vector_agrees_with_the_twin_on_random_states(kind, tip, rng):
    cfg = law_config(kind, **{"plant.tip_moment": tip})
    cpp, ref = flexarm.Simulator(cfg), reference.Simulator(cfg)
    for _ in range(5):
        y = cpp.state.copy()
        y[: cpp.layout["I"].stop] = rng.normal(0, 1e-2, cpp.layout["I"].stop)
        y[cpp.layout["theta"]] = rng.uniform(-1.5, 1.5, 2)
        y[cpp.layout["dtheta"]] = rng.uniform(-1, 1, 2)
        a, b = cpp.measurements(y), ref.measurements(y)
        np.testing.assert_allclose(a, b, rtol=1e-13, atol=1e-13 * np.max(np.abs(b)))
        # and each entry is what Simulator.inputs reports under its name
        named = cpp.inputs(y)
        np.testing.assert_array_equal(a, [named[n] for n in MEASUREMENTS])


def test_the_record_schema_is_the_cores():
    core = [(name, width, scalar) for name, width, scalar, _, _ in _core.RECORD_FIELDS]
    assert [name for name in FIELDS if name not in ("x1", "x2")] == [name for name, _, _ in core]
    assert flexarm.Results.FIELDS is FIELDS
    cfg = paper_config().replace(**{"time.duration": 0.02})
    for res in (flexarm.Simulator(cfg).run(), reference.Simulator(cfg).run()):
        n = res.t.shape[0]
        sizes = {"1": None, "2": 2, "N1+1": cfg.N1 + 1, "N2+1": cfg.N2 + 1, "nc": cfg.K}
        for name, width, scalar in core:
            expected = (n,) if scalar else (n, sizes[width])
            assert getattr(res, name).shape == expected, name
        # the documented unit of each field appears in its description
        for name, _, _, unit, _ in _core.RECORD_FIELDS:
            if unit not in ("-",):
                assert f"({unit}" in FIELDS[name] or f"{unit})" in FIELDS[name], (name, unit, FIELDS[name])


def test_the_law_registry_is_the_one_list():
    assert tuple(LAWS) == CONTROLLER_KINDS == tuple(reference.CONTROLLERS)
    for name, description, oracle in _core.CONTROLLERS:
        assert description and oracle == (name == "rbf")
    with pytest.raises(ValueError, match=r"controller.kind = 'lqr' is not valid: expected one of "
                                         r"'rbf', 'boundary', 'adaptive', 'identifier', 'pd', 'none', 'linear'"):
        _core.validate_config({"controller": {"kind": "lqr"}})


@pytest.mark.parametrize("kind", LAWS)
@pytest.mark.parametrize("tip", ["free", "rotary"])
def test_state_size_and_layout_agree_for_every_law(kind, tip):
    cfg = law_config(kind, **{"plant.tip_moment": tip})
    cpp, ref = flexarm.Simulator(cfg), reference.Simulator(cfg)
    assert cfg.n_state == cpp.n_state == ref.n_state
    assert _core.controller_state_size(cfg.to_dict()) == cpp.layout["W"].stop - cpp.layout["W"].start
    assert {k: (v.start, v.stop) for k, v in cpp.layout.items()} == \
           {k: (v.start, v.stop) for k, v in ref.layout.items() if k in cpp.layout}
    assert [cpp._core.component_name(i) for i in range(cpp.n_state)] == ref.component_names


def test_the_controller_guide_lists_every_measurement_and_law():
    with open(os.path.join(ROOT, "docs", "controllers.md"), encoding="utf-8") as f:
        text = f.read()
    lines = text.splitlines()
    start = lines.index("| name | quantity | unit |") + 2
    rows = []
    for line in lines[start:]:
        if not line.startswith("|"):
            break
        rows.append(line)
    table = [re.match(r"^\| `([a-zA-Z0-9_]+)` \| .* \| (.*) \|$", row).groups() for row in rows]
    assert [name for name, _ in table] == list(MEASUREMENTS)
    assert all(MEASUREMENT_UNITS[name] in unit for name, unit in table)
    for name in LAWS:
        assert f"`{name}`" in text


def test_every_citation_of_the_model_document_names_one_of_its_sections():
    with open(os.path.join(ROOT, "docs", "model.md"), encoding="utf-8") as f:
        sections = set(re.findall(r"^## (\d+)\. ", f.read(), flags=re.M))
    cited = set()
    for folder in ("cpp", "python", "tests"):
        for dirpath, _, files in os.walk(os.path.join(ROOT, folder)):
            for name in files:
                if name.endswith((".py", ".cpp", ".hpp")):
                    with open(os.path.join(dirpath, name), encoding="utf-8") as f:
                        for group in re.findall(r"docs/model\.md ((?:§\d+(?:[-–, ]+)?)+)", f.read()):
                            cited.update(re.findall(r"§(\d+)", group))
    assert cited and cited <= sections, sorted(cited - sections)


@pytest.mark.parametrize("changes, sizes", [
    ({}, (10, 13, 6)),
    ({"plant.L1": 0.004, "plant.L2": 5.0, "grid.dx": 0.001, "controller.kind": "none"}, (4, 5000, 0)),
    ({"grid.dx": 0.015, "controller.kind": "adaptive"}, (40, 53, 2)),
])
def test_the_record_row_size_is_the_cores(changes, sizes):
    from flexarm.config import record_row_bytes

    cfg = paper_config().replace(**changes)
    N1, N2, nc = sizes
    assert (cfg.N1, cfg.N2, _core.controller_state_size(cfg.to_dict())) == sizes
    assert record_row_bytes(N1, N2, nc) == _core.record_row_bytes(cfg.to_dict())
    widths = {"1": 1, "2": 2, "N1+1": N1 + 1, "N2+1": N2 + 1, "nc": nc}
    assert _core.record_row_bytes(cfg.to_dict()) == 8 * sum(widths[w] for _, w, _, _, _ in _core.RECORD_FIELDS)


def test_submodules_are_attributes_and_load_lazily():
    """After `import flexarm`, every documented submodule is an attribute (loaded on first access):
    `import flexarm` itself loads neither matplotlib nor gymnasium, nor the studies (batches, sweeps)
    and their progress bars (tqdm), which a plain run does not need."""
    import subprocess
    import sys
    code = ("import sys, flexarm\n"
            "assert 'matplotlib' not in sys.modules and 'gymnasium' not in sys.modules\n"
            "assert 'tqdm' not in sys.modules and 'flexarm.studies' not in sys.modules\n"
            "assert 'importlib.metadata' not in sys.modules and flexarm.__version__\n"
            "from flexarm import run_batch, sweep, SweepTable\n"
            "assert run_batch is flexarm.batch.run_batch and SweepTable is flexarm.sweeps.SweepTable\n"
            "assert {'run_batch', 'sweep', 'SweepTable'} <= set(dir(flexarm))\n"
            "for name in ('reference', 'analysis', 'plot', 'summary', 'controllers', 'animate', 'envs', "
            "'reproduce'):\n"
            "    assert getattr(flexarm, name).__name__ == 'flexarm.' + name, name\n"
            "assert flexarm.reference.Simulator and flexarm.plot.comparison and flexarm.analysis.energy\n"
            "assert 'analysis' in dir(flexarm)\n"
            "try:\n    flexarm.no_such_thing\nexcept AttributeError as e:\n    assert 'no_such_thing' in str(e)\n"
            "else:\n    raise SystemExit('no AttributeError')\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr


def test_a_source_tree_without_the_built_core_says_how_to_build_it(tmp_path):
    """A copy of python/flexarm without the compiled extension: the configuration tools and the twin
    import; flexarm.Simulator raises an ImportError that says how to build the core."""
    import shutil
    import subprocess
    import sys
    import sysconfig

    src = os.path.dirname(flexarm.__file__)
    shutil.copytree(src, tmp_path / "flexarm", ignore=shutil.ignore_patterns("_core*", "__pycache__"))
    code = ("import flexarm\n"
            "from flexarm import reference\n"
            "cfg = flexarm.paper_config()\n"
            "try:\n    flexarm.Simulator\nexcept ImportError as e:\n    print('HINT', e)\n")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(tmp_path), sysconfig.get_paths()["purelib"],
                                                       sysconfig.get_paths()["platlib"]]))
    proc = subprocess.run([sys.executable, "-S", "-c", code], env=env, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert "HINT flexarm's compiled core (flexarm._core) is not built" in proc.stdout
    assert "pip install ." in proc.stdout and "-e \".[dev]\"" in proc.stdout


def test_the_type_stub_of_the_core_names_what_the_core_exports():
    """python/flexarm/_core.pyi (for type checkers) against the compiled module: the same public
    module-level names, and the same methods and properties of Simulator."""
    import ast

    path = os.path.join(os.path.dirname(flexarm.__file__), "_core.pyi")
    with open(path, encoding="utf-8") as fh:
        tree = ast.parse(fh.read())
    top, methods = set(), set()
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            top.add(node.name)
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            top.add(node.target.id)
        if isinstance(node, ast.ClassDef) and node.name == "Simulator":
            methods = {n.name for n in node.body if isinstance(n, ast.FunctionDef)}
    public = {name for name in dir(_core) if not name.startswith("_")}
    assert top - {"__all__"} == public
    exported = {name for name in dir(_core.Simulator) if not name.startswith("_")} | {"__init__"}
    assert methods == exported
    assert os.path.exists(os.path.join(os.path.dirname(flexarm.__file__), "py.typed"))


def test_the_version_has_one_source():
    """__version__ is the installed distribution's, i.e. pyproject.toml's; CITATION.cff cites it."""
    tomllib = pytest.importorskip("tomllib")

    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    with open(os.path.join(root, "pyproject.toml"), "rb") as fh:
        version = tomllib.load(fh)["project"]["version"]
    assert flexarm.__version__ == version
    with open(os.path.join(root, "CITATION.cff"), encoding="utf-8") as fh:
        assert f'version: "{version}"' in fh.read()
