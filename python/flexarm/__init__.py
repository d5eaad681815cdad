"""flexarm: PDE-model simulator of a two-link flexible manipulator under adaptive boundary control.

Implements He, Zhang & Jiang (2020), "Adaptive Boundary Control of Flexible Manipulators with Parameter
Uncertainty Based on RBF Neural Network": two Euler-Bernoulli links with ODE boundary conditions, the
boundary control law (31)-(34) and the RBF network (35)-(41), on a finite-difference grid.

    >>> import flexarm
    >>> res = flexarm.Simulator(flexarm.paper_config()).run()
    >>> res.theta[-1]            # -> close to [0.5, 1.0] rad

The compiled core is ``flexarm.Simulator``; ``flexarm.reference.Simulator`` is an independent NumPy
implementation of the same equations with the same interface.  ``flexarm.run_batch`` runs many
configurations on all cores (threads, the GIL released); ``flexarm.sweep`` runs parameter grids and
Monte Carlo samples, locally or on a Dask cluster.
"""
from typing import TYPE_CHECKING, Any

from .config import (Config, ConfigError, GainConditionWarning,
                     check_gain_condition, comparison_config, describe, paper_config)
from .errors import AccuracyWarning, NumericalInstabilityError
from .results import Results

if TYPE_CHECKING:  # what type checkers see; at run time these load on first use (__getattr__)
    from ._version import __version__
    from .simulator import Simulator
    from .studies.batch import run_batch
    from .studies.sweeps import SweepTable, sweep


#: Submodules that load on first attribute access (``flexarm.analysis.modes`` after ``import flexarm``).
_LAZY_SUBMODULES = ("analysis", "animate", "batch", "cli", "controllers", "envs", "plot", "reference", "reproduce",
                    "summary", "simulator", "sweeps")

#: Names that load with their module on first use: the studies (batches, sweeps) are not needed by a run.
_LAZY_NAMES = {"run_batch": ".studies.batch", "sweep": ".studies.sweeps", "SweepTable": ".studies.sweeps"}


def __getattr__(name: str) -> Any:
    # The compiled core loads on first use, so that `flexarm.reference` (the NumPy twin) and the
    # configuration tools work without it; so do the submodules (matplotlib, gymnasium, the core) and
    # the studies (tqdm, the sweep store): `import flexarm` costs what a plain run needs.
    if name == "Simulator":
        from .simulator import Simulator

        return Simulator
    if name in _LAZY_NAMES:
        import importlib

        return getattr(importlib.import_module(_LAZY_NAMES[name], __name__), name)
    if name == "__version__":  # importlib.metadata costs 0.05 s of import: read when asked for
        from ._version import __version__

        return __version__
    if name in _LAZY_SUBMODULES:
        import importlib

        return importlib.import_module(f".{name}", __name__)
    if name == "_core":  # `from . import _core` asks for the attribute before importing the submodule
        import importlib
        import os

        try:
            return importlib.import_module("._core", __name__)
        except ModuleNotFoundError as err:
            if err.name != "flexarm._core":
                raise
        raise ImportError(
            f"flexarm's compiled core (flexarm._core) is not built in {os.path.dirname(__file__)}: install the "
            "package (pip install .), or build it in place for development (README, Development: pip install "
            "--no-build-isolation -e \".[dev]\"); the configuration tools and flexarm.reference work without it",
            name="flexarm._core")
    raise AttributeError(f"module 'flexarm' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | {"Simulator", "__version__", *_LAZY_SUBMODULES, *_LAZY_NAMES})


__all__ = ["AccuracyWarning", "Config", "ConfigError", "GainConditionWarning", "NumericalInstabilityError", "Results", "Simulator",
           "SweepTable", "check_gain_condition", "comparison_config", "describe", "paper_config", "run_batch",
           "sweep", "__version__"]
