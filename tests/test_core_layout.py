"""The C++ core's layout is its architecture: folders by layer, includes only downward, and no file
outside a plant's own folder (and the registry's one line per plant) names a plant.

The layer order is written once, here; docs/architecture.md describes it.
"""
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
INCLUDE = ROOT / "cpp" / "include" / "flexarm"
SOURCES = ROOT / "cpp" / "src"
BINDINGS = ROOT / "cpp" / "bindings"

#: lowest first: a file may include its own layer or lower ones
LAYERS = ["core", "control", "plants", "system", "integrators", "simulator", "batch", "bindings"]
INCLUDE_RE = re.compile(r'^\s*#\s*include\s+"flexarm/([^"]+)"', re.M)


def layer_of(relative: str) -> str:
    """The layer of a path below cpp/include/flexarm or cpp/src ('plants/two_link/plant.hpp' -> 'plants')."""
    first = relative.split("/")[0]
    if first in ("core", "control", "plants", "integrators", "batch"):
        return first
    stem = Path(relative).stem
    if stem in ("system", "simulator"):
        return stem
    raise AssertionError(f"{relative}: not in a layer folder (one of {LAYERS})")


def files(include=INCLUDE, sources=SOURCES, bindings=BINDINGS):
    for base in (include, sources):
        for path in sorted(base.rglob("*.[hc]pp")):
            yield base, path
    for path in sorted(bindings.glob("*.cpp")):
        yield None, path


def upward_includes(include=INCLUDE, sources=SOURCES, bindings=BINDINGS):
    """(file, its layer, the included header, its layer) for every include of a higher layer."""
    found, checked = [], 0
    for base, path in files(include, sources, bindings):
        layer = "bindings" if base is None else layer_of(path.relative_to(base).as_posix())
        for target in INCLUDE_RE.findall(path.read_text()):
            low = layer_of(target)
            checked += 1
            if LAYERS.index(low) > LAYERS.index(layer):
                found.append((path.name, layer, target, low))
    return found, checked


def test_every_core_file_is_in_a_layer_and_includes_only_its_own_or_lower_layers():
    found, checked = upward_includes()
    assert found == [] and checked > 40


def test_the_layer_check_finds_an_upward_include(tmp_path):
    (tmp_path / "inc" / "core").mkdir(parents=True)
    (tmp_path / "src" / "control").mkdir(parents=True)
    (tmp_path / "bind").mkdir()
    (tmp_path / "inc" / "core" / "config.hpp").write_text('#include "flexarm/simulator.hpp"\n')
    (tmp_path / "src" / "control" / "law.cpp").write_text('#include "flexarm/core/config.hpp"\n')
    found, checked = upward_includes(tmp_path / "inc", tmp_path / "src", tmp_path / "bind")
    assert found == [("config.hpp", "core", "simulator.hpp", "simulator")] and checked == 2


def test_only_a_plants_own_files_and_the_registry_name_the_plant():
    plants = sorted(p.name for p in (INCLUDE / "plants").iterdir() if p.is_dir())
    assert "two_link" in plants
    for base, path in files():
        rel = path.relative_to(ROOT).as_posix()
        text = re.sub(r"//[^\n]*|/\*.*?\*/", "", path.read_text(), flags=re.S)  # code, not comments
        for plant in plants:
            own = f"/plants/{plant}/" in rel or rel.endswith("plants/registry.cpp")
            if own:
                continue
            assert f'"flexarm/plants/{plant}/' not in text, f"{rel} includes the plant {plant!r}'s own headers"
            assert not re.search(rf"\b{plant}::", text), f"{rel} names the plant {plant!r}'s namespace"


def test_the_registry_has_one_entry_per_plant_folder():
    text = (SOURCES / "plants" / "registry.cpp").read_text()
    for folder in (INCLUDE / "plants").iterdir():
        if folder.is_dir():
            assert f'{{"{folder.name}",' in text, f"plants/{folder.name} has no registry entry"
            assert (SOURCES / "plants" / folder.name).is_dir()


MAX_LINES = 600
REASON = "// Longer than 600 lines because"


def test_long_core_files_say_why():
    """As in the Python package (tests/test_layout.py): no core file past 600 lines without a comment near
    its top that says why."""
    long = []
    for _, path in files():
        text = path.read_text()
        if text.count("\n") > MAX_LINES and not any(line.startswith(REASON) for line in text.splitlines()[:12]):
            long.append(f"{path.relative_to(ROOT)}: {text.count(chr(10))} lines, and no line {REASON!r} at its top")
    assert not long, "\n".join(long)


SHARED_FIELDS = {"plant": {"kind"}, "controller": {"kind", "params"}, "target": {"profile", "ramp_time"},
                 "disturbance": set()}


def plant_field_names():
    """Every plant's own field names of the sections it owns (its registry entry's defaults), with the
    disturbance channels' names (tau1 for tau1_kind, ...): {name: the plants that have it}."""
    from flexarm import _core

    names = {}
    for kind, entry in _core.PLANTS.items():
        for section, shared in SHARED_FIELDS.items():
            for field in entry["defaults"][section]:
                if field in shared:
                    continue
                name = field[: -len("_kind")] if field.endswith("_kind") else field
                if section == "disturbance" and not field.endswith("_kind"):
                    continue
                names.setdefault(name, set()).add(kind)
    return names


def identifiers(path):
    """The identifiers of a C++ file's code: comments and string literals left out."""
    text = re.sub(r"//[^\n]*|/\*.*?\*/", "", path.read_text(), flags=re.S)
    text = re.sub(r'"(?:\\.|[^"\\])*"', '""', text)
    return set(re.findall(r"\b[A-Za-z_]\w*\b", text))


def test_the_cores_configuration_names_no_plants_parameter():
    """The sections a plant owns are its own files' (plants/<kind>/config.hpp): the core's configuration
    holds the shared sections and a plant's sections behind PlantSections, and names none of their fields."""
    names = {n: k for n, k in plant_field_names().items() if len(n) > 1}  # (one letter: a local's name too)
    assert {"L1", "theta1d", "k1", "W0", "tau1", "q2", "EI", "theta_d", "kp", "m_hat", "tau"} <= set(names)
    core = [INCLUDE / "core" / "config.hpp", SOURCES / "core" / "config.cpp"]
    found = {f"{p.name}: {n} (of {sorted(names[n])})" for p in core for n in identifiers(p) & set(names)}
    assert not found, sorted(found)
    own = identifiers(INCLUDE / "plants" / "two_link" / "config.hpp")
    assert {"L1", "theta1d", "k1", "tau1"} <= own  # the check reads the code it means
