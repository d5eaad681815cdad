"""Test configuration: headless, deterministic, strict floating point."""
import os

os.environ.setdefault("MPLBACKEND", "Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402


@pytest.fixture(autouse=True)
def _strict_numpy():
    old = np.seterr(all="raise")
    yield
    np.seterr(**old)


@pytest.fixture
def rng():
    return np.random.default_rng(20201116)


@pytest.fixture
def sigint_handled():
    """Python's own SIGINT handler for the duration of a test: a process started with SIGINT ignored
    (a background job, some CI runners) would otherwise never see a simulated Ctrl-C."""
    import signal

    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, old)


EXAMPLES = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "examples")


@pytest.fixture(scope="session")
def import_example():
    """import_example("name") imports examples/name.py (without writing a __pycache__ there)."""
    import importlib
    import sys

    def load(name):
        sys.path.insert(0, EXAMPLES)
        dont_write, sys.dont_write_bytecode = sys.dont_write_bytecode, True
        try:
            return importlib.import_module(name)
        finally:
            sys.path.remove(EXAMPLES)
            sys.dont_write_bytecode = dont_write

    return load


@pytest.fixture(scope="session")
def twin_case():
    """twin_case(case, integrator): the short nominal run the error-controlled schemes' core-against-twin
    tests share (0.25 s, rtol 1e-4, atol 1e-6), "plain", with a payload change at 0.1 s ("payload") or with
    a tip-force step off the grid ("disturbance")."""
    from flexarm.config import paper_config

    def make(case, integrator):
        kw = {"time.rtol": 1e-4, "time.atol": 1e-6, "time.duration": 0.25, "time.integrator": integrator}
        if case == "payload":
            kw["plant.mt_schedule"] = [[0.1, 1.0]]
        if case == "disturbance":
            kw.update({"disturbance.f2_kind": "step", "disturbance.f2_amplitude": 0.5,
                       "disturbance.f2_time": 0.1234})
        return paper_config().replace(**kw)

    return make


@pytest.fixture
def doc_snippets():
    """The code blocks of a documentation page, in order: ``doc_snippets("envs.md")`` gives the Python
    blocks of docs/envs.md (``kind="toml"``, ``"bash"``, ... other kinds; ``"README.md"`` the README's)."""
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

    def snippets(name: str, kind: str = "python"):
        path = os.path.join(root, name) if name == "README.md" else os.path.join(root, "docs", name)
        with open(path, encoding="utf-8") as fh:
            text = fh.read()
        return [block.split("\n", 1)[1] for block in text.split("```")[1::2] if block.startswith(kind + "\n")]

    return snippets


def _central(f, x, h):
    """Central differences of f at x, step h max(1, |x_i|) per column."""
    cols = []
    for i in range(x.size):
        s = h * max(1.0, abs(x[i]))
        xp, xm = x.copy(), x.copy()
        xp[i] += s
        xm[i] -= s
        cols.append((f(xp) - f(xm)) / (xp[i] - xm[i]))
    return np.array(cols).T


@pytest.fixture
def central():
    """central(f, x, h): the central differences of f at x that the Jacobian tests compare with."""
    return _central
