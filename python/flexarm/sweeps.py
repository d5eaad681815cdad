"""``flexarm.sweeps`` is :mod:`flexarm.studies.sweeps` (parameter grids and Monte Carlo samples: the engine): an old path kept as an alias.

At run time this module IS ``flexarm.studies.sweeps`` (the same module object, under its public name
``flexarm.sweeps``), so that every name, private ones included, monkeypatching and pickles keep working.
"""
import importlib
import sys

from .studies.sweeps import *  # noqa: F401,F403  (what type checkers see)

_module = importlib.import_module(".studies.sweeps", __package__)
_module.__name__ = __name__  # the public name it had before the move
sys.modules[__name__] = _module
