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
