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
