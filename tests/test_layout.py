"""The package's layout is its architecture: data flows one way through layers, with no import circles.

Every module of python/flexarm is parsed with ``ast`` (nothing is imported) and its imports of other
flexarm modules are collected: at module level (run on import) and inside functions (run when called).

* no circle of imports, neither at module level nor counting the imports inside functions (an import
  deferred into a function still ties the two modules together);
* no module imports a higher layer of :data:`LAYERS`; inside a function only the few hooks of
  :data:`UPWARD_HOOKS`, each with its reason;
* no module longer than :data:`MAX_LINES` lines unless its docstring says why, on a line starting with
  :data:`REASON_MARKER`.

Not seen here, by design: an import's parent packages (``flexarm.x`` runs ``flexarm/__init__.py``
first), the compiled core ``flexarm._core`` (below every layer) and imports by name through
``importlib`` (the package's lazy attributes, the old paths' aliases, :attr:`flexarm.plants.Plant.twin`).
"""
from __future__ import annotations

import ast
import fnmatch
import os
from typing import Dict, List, Optional, Sequence, Set, Tuple

import pytest

PACKAGE_DIR = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "python", "flexarm")

#: The layers, lowest first: a module may import its own layer and those below.  A module belongs to the
#: layer of the most specific pattern it matches (an exact name before a pattern; more dots first).  The
#: old flat paths (``flexarm.reference``, ``flexarm.plot``, ...) are aliases: the layer of their module.
LAYERS: Sequence[Tuple[str, Sequence[str]]] = (
    ("foundation", ("flexarm._version", "flexarm.errors", "flexarm.progress")),
    ("configuration fields and common sections", ("flexarm.config_fields", "flexarm.config_sections")),
    ("plants: their sections, models, laws and integrators", ("flexarm.plants", "flexarm.plants.*")),
    ("configuration", ("flexarm.config",)),
    ("control laws", ("flexarm.control", "flexarm.control.controllers", "flexarm.control.linear", "flexarm.controllers")),
    ("simulators and results", ("flexarm.accuracy", "flexarm.simulator", "flexarm.results", "flexarm.results_io", "flexarm.plants.*.simulator",
                                "flexarm.plants.*.results",
                                "flexarm.plants.*.twin", "flexarm.reference")),
    ("environments", ("flexarm.control.gym_env", "flexarm.control.vector_env", "flexarm.control.envs",
                      "flexarm.envs", "flexarm.plants.*.env")),
    ("analysis", ("flexarm.analysis", "flexarm.analysis.*", "flexarm.summary", "flexarm.plants.*.analysis")),
    ("figures", ("flexarm.viz", "flexarm.viz.*", "flexarm.plot", "flexarm.animate", "flexarm.plants.*.figures",
                 "flexarm.plants.*.animation")),
    ("studies", ("flexarm.studies", "flexarm.studies.*", "flexarm.batch", "flexarm.sweeps", "flexarm.reproduce")),
    ("command line", ("flexarm.cli", "flexarm.cli.*", "flexarm.__main__")),
    ("the package's face", ("flexarm",)),
)

#: The imports of a higher layer allowed inside a function (never at module level), with the reason.
UPWARD_HOOKS: Dict[Tuple[str, str], str] = {
    ("flexarm.plants.two_link.env", "flexarm.viz.animation"):
        "the arm's environment draws its frames with the figures' code (matplotlib), only when one is asked for",
    ("flexarm.simulator", "flexarm.analysis.linear"):
        "Simulator.linearize is flexarm.analysis.linearize on this simulator (its own law and state), when called",
}

MAX_LINES = 600
#: How a module longer than MAX_LINES states why, at the start of a line of its docstring.
REASON_MARKER = "Longer than 600 lines because"


def modules(root: str = PACKAGE_DIR) -> Dict[str, str]:
    """Dotted module name -> file, for every .py file of the package under ``root``."""
    found = {}
    base = os.path.dirname(root)
    for dirpath, dirnames, filenames in os.walk(root):
        dirnames[:] = sorted(d for d in dirnames if d != "__pycache__")
        for name in sorted(filenames):
            if name.endswith(".py"):
                path = os.path.join(dirpath, name)
                parts = os.path.relpath(path, base)[:-3].split(os.sep)
                if parts[-1] == "__init__":
                    parts = parts[:-1]
                found[".".join(parts)] = path
    return found


class _Imports(ast.NodeVisitor):
    """(target module, line, in a function) of every import of a flexarm module in one module."""

    def __init__(self, name: str, is_package: bool, known: Set[str]) -> None:
        self.package = name if is_package else name.rpartition(".")[0]
        self.known = known
        self.depth = 0
        self.found: List[Tuple[str, int, bool]] = []

    def _add(self, target: str, node: ast.AST) -> None:
        if target in self.known:
            self.found.append((target, getattr(node, "lineno", 0), self.depth > 0))

    def _function(self, node: ast.AST) -> None:
        self.depth += 1
        self.generic_visit(node)
        self.depth -= 1

    visit_FunctionDef = visit_AsyncFunctionDef = visit_Lambda = _function

    def visit_Import(self, node: ast.Import) -> None:
        for alias in node.names:
            self._add(alias.name, node)

    def visit_ImportFrom(self, node: ast.ImportFrom) -> None:
        if node.level:
            base = self.package.split(".")
            base = base[:len(base) - (node.level - 1)]
            module = ".".join(base + ([node.module] if node.module else []))
        else:
            module = node.module or ""
        for alias in node.names:
            if alias.name == "_core":      # the compiled core: below every layer
                continue
            sub = f"{module}.{alias.name}"
            self._add(sub if sub in self.known else module, node)


def import_graph(root: str = PACKAGE_DIR) -> Dict[str, List[Tuple[str, int, bool]]]:
    """Module -> [(imported flexarm module, line, inside a function)] for the package under ``root``."""
    files = modules(root)
    graph = {}
    for name, path in files.items():
        with open(path, encoding="utf-8") as fh:
            tree = ast.parse(fh.read(), path)
        visitor = _Imports(name, path.endswith("__init__.py"), set(files))
        visitor.visit(tree)
        graph[name] = [edge for edge in visitor.found if edge[0] != name]
    return graph


def find_cycle(edges: Dict[str, Set[str]]) -> Optional[List[str]]:
    """A circle of imports as [a, b, ..., a], or None."""
    state: Dict[str, int] = {}      # 1: on the current path, 2: done
    path: List[str] = []

    def visit(node: str) -> Optional[List[str]]:
        state[node] = 1
        path.append(node)
        for nxt in sorted(edges.get(node, ())):
            if state.get(nxt) == 1:
                return path[path.index(nxt):] + [nxt]
            if nxt not in state:
                found = visit(nxt)
                if found:
                    return found
        path.pop()
        state[node] = 2
        return None

    for start in sorted(edges):
        if start not in state:
            found = visit(start)
            if found:
                return found
    return None


def layer_of(name: str) -> int:
    """The index in :data:`LAYERS` of a module (the most specific pattern it matches)."""
    best: Optional[Tuple[Tuple[int, int], int]] = None
    for index, (_, patterns) in enumerate(LAYERS):
        for pattern in patterns:
            if fnmatch.fnmatchcase(name, pattern):
                rank = ("*" not in pattern, pattern.count("."))
                if best is None or rank > best[0]:
                    best = (rank, index)
    if best is None:
        raise AssertionError(f"{name} is in no layer of LAYERS: add it to the test's table")
    return best[1]


def _edges(graph: Dict[str, List[Tuple[str, int, bool]]], in_functions: bool) -> Dict[str, Set[str]]:
    return {src: {dst for dst, _, lazy in targets if (in_functions or not lazy) and (src, dst) not in UPWARD_HOOKS}
            for src, targets in graph.items()}


def test_the_package_has_no_import_circle():
    graph = import_graph()
    cycle = find_cycle(_edges(graph, in_functions=False))
    assert cycle is None, "a circle of module-level imports: " + " -> ".join(cycle or [])
    cycle = find_cycle(_edges(graph, in_functions=True))
    assert cycle is None, "a circle of imports (counting those inside functions): " + " -> ".join(cycle or [])


def test_no_module_imports_a_higher_layer():
    graph = import_graph()
    wrong = []
    for src, targets in sorted(graph.items()):
        for dst, line, lazy in targets:
            if layer_of(dst) > layer_of(src) and not (lazy and (src, dst) in UPWARD_HOOKS):
                where = "inside a function" if lazy else "at module level"
                wrong.append(f"{src} (line {line}, {where}) imports {dst}: layer '{LAYERS[layer_of(dst)][0]}' is "
                             f"above '{LAYERS[layer_of(src)][0]}'")
    assert not wrong, "\n".join(wrong)


def test_the_upward_hooks_exist_and_are_commented():
    """Every allowed hook is still an import inside a function (not a stale entry)."""
    graph = import_graph()
    for (src, dst), reason in UPWARD_HOOKS.items():
        assert reason and any(d == dst and lazy for d, _, lazy in graph[src]), (src, dst)


def test_every_module_is_in_a_layer():
    for name in modules():
        layer_of(name)


def _docstring(path: str) -> str:
    with open(path, encoding="utf-8") as fh:
        return ast.get_docstring(ast.parse(fh.read(), path), clean=False) or ""


def test_long_modules_say_why():
    long = []
    for name, path in sorted(modules().items()):
        with open(path, encoding="utf-8") as fh:
            lines = sum(1 for _ in fh)
        if lines > MAX_LINES and not any(line.strip().startswith(REASON_MARKER)
                                         for line in _docstring(path).splitlines()):
            long.append(f"{name}: {lines} lines, and no line of its docstring starts with {REASON_MARKER!r}")
    assert not long, "\n".join(long)


#: The generic modules that name no plant: what they do for a plant they ask of it (``flexarm.plants.Plant``
#: and the plant's own files, such as ``flexarm.plants.<kind>.analysis``, ``.figures``, ``.results``).  The
#: modules that still name a plant are the public faces that re-export a plant's names under their old paths
#: (``flexarm.envs``, ``flexarm.config``, ``flexarm.results``, the aliases) and the default plant's own
#: modules (``flexarm.results.Results``, the paper's studies).
PLANT_FREE = ("flexarm.analysis.energy_balance", "flexarm.analysis.convergence", "flexarm.analysis.summary",
              "flexarm.control.gym_env", "flexarm.control.vector_env", "flexarm.simulator", "flexarm.viz.plot",
              "flexarm.viz.animation", "flexarm.studies.sweep_spec", "flexarm.studies.sweeps", "flexarm.studies.batch",
              "flexarm.cli", "flexarm.cli.run")


def _plant_words(path: str) -> List[str]:
    """The string constants and names of a module's code (not its docstrings or comments) that name a plant
    kind or a plant's own class."""
    import flexarm.plants as plants

    kinds = set(plants.PLANTS)
    with open(path, encoding="utf-8") as fh:
        tree = ast.parse(fh.read())
    docstrings = {id(node.body[0].value) for node in ast.walk(tree)
                  if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef))
                  and node.body and isinstance(node.body[0], ast.Expr) and isinstance(node.body[0].value, ast.Constant)}
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in docstrings:
            found += [f"line {node.lineno}: {node.value!r}" for k in kinds if k in node.value]
        elif isinstance(node, (ast.Name, ast.Attribute, ast.alias)):
            word = getattr(node, "id", None) or getattr(node, "attr", None) or getattr(node, "name", "")
            if any(k.replace("_", "") in word.lower().replace("_", "") for k in kinds):
                found.append(f"line {getattr(node, 'lineno', '?')}: {word}")
    return found


@pytest.mark.parametrize("name", PLANT_FREE)
def test_the_generic_analyses_name_no_plant(name):
    """A plant's analyses, figures and results class are its own files (found through the plant's registry
    entry); the generic modules dispatch to them and name no plant kind and no plant's class."""
    words = _plant_words(modules()[name])
    assert not words, f"{name} names a plant: " + "; ".join(words)


def test_the_plant_word_check_sees_a_plant():
    """The check itself finds a plant where one is named (the environments' public face names both)."""
    assert _plant_words(modules()["flexarm.control.envs"])


@pytest.mark.parametrize("old, new", [
    ("reference", "plants.two_link.twin"), ("controllers", "control.controllers"), ("envs", "control.envs"),
    ("plot", "viz.plot"), ("animate", "viz.animation"), ("batch", "studies.batch"),
    ("reproduce", "studies.reproduce"), ("sweeps", "studies.sweeps"), ("summary", "analysis.summary"),
])
def test_an_old_path_is_the_moved_module_itself(old, new):
    """The old flat path and the new one are one module object, under its old public name."""
    import importlib
    import pickle

    if old == "envs":
        pytest.importorskip("gymnasium")
    moved = importlib.import_module(f"flexarm.{new}")
    alias = importlib.import_module(f"flexarm.{old}")
    assert alias is moved and alias.__name__ == f"flexarm.{old}"
    public = [n for n in getattr(moved, "__all__", ()) if callable(getattr(moved, n)) and hasattr(getattr(moved, n), "__qualname__")]
    for name in public[:3]:
        obj = getattr(alias, name)
        if isinstance(obj, type) or callable(obj):
            assert pickle.loads(pickle.dumps(obj)) is obj


def test_names_moved_into_a_plants_module_are_found_at_their_old_place():
    """Each plant's part moved to its own module; the old module still gives the old names (old imports and
    pickles of the environments, which name the class by its old module, keep working)."""
    import importlib
    import pickle

    pytest.importorskip("gymnasium")
    envs = importlib.import_module("flexarm.envs")
    gym_env = importlib.import_module("flexarm.control.gym_env")
    vector_env = importlib.import_module("flexarm.control.vector_env")
    for name in ("ENV_ID", "SINGLE_LINK_ENV_ID", "SingleLinkEnv", "PLANT_ENVS"):
        assert getattr(gym_env, name) is getattr(envs, name), name
    assert vector_env.SingleLinkVectorEnv is envs.SingleLinkVectorEnv
    with pytest.raises(AttributeError, match="has no attribute 'NoSuchEnv'"):
        gym_env.NoSuchEnv
    # a pickle written when the class lived in gym_env names it there
    old = pickle.dumps(envs.SingleLinkEnv, protocol=0).replace(b"flexarm.plants.single_link.env", b"flexarm.control.gym_env")
    assert b"flexarm.control.gym_env" in old and pickle.loads(old) is envs.SingleLinkEnv
    convergence = importlib.import_module("flexarm.analysis.convergence")
    spec = importlib.import_module("flexarm.studies.sweep_spec")
    plants = importlib.import_module("flexarm.plants")
    for kind in plants.PLANTS:
        assert getattr(convergence, f"{kind.upper()}_KEY_OUTPUTS") == plants.get_plant(kind).analysis.KEY_OUTPUTS
        assert getattr(spec, f"{kind.upper()}_METRICS") == plants.get_plant(kind).analysis.SWEEP_METRICS
    assert convergence.KEY_OUTPUTS == convergence.TWO_LINK_KEY_OUTPUTS and spec.DEFAULT_METRICS == spec.TWO_LINK_METRICS



def test_the_plants_modules_and_their_dispatchers_import_first_in_a_fresh_interpreter():
    """A plant's own modules reach generic ones and those reach the plant's through its registry entry: each of
    them imported first, in an interpreter of its own, loads (an import-order cycle fails here and nowhere
    else: the static graph above does not see imports by name)."""
    import subprocess
    import sys

    pytest.importorskip("gymnasium")
    import flexarm.plants as plants

    names = [f"flexarm.plants.{kind}.{part}" for kind in plants.PLANTS for part in ("analysis", "env", "twin")]
    names += ["flexarm.analysis", "flexarm.analysis.convergence", "flexarm.analysis.summary", "flexarm.studies",
              "flexarm.studies.sweep_spec", "flexarm.envs", "flexarm.control.gym_env", "flexarm.control.vector_env"]
    code = "; ".join(["import importlib, sys", "importlib.import_module(sys.argv[1])",
                      "from flexarm.plants import PLANTS, get_plant",
                      "[(get_plant(k).analysis, get_plant(k).env) for k in PLANTS]"])
    failed = []
    for name in names:
        proc = subprocess.run([sys.executable, "-c", code, name], capture_output=True, text=True, timeout=120)
        if proc.returncode != 0:
            failed.append(f"{name}: {proc.stderr.strip().splitlines()[-1]}")
    assert not failed, "\n".join(failed)
