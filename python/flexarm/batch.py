"""``flexarm.batch`` is :mod:`flexarm.studies.batch` (many configurations on all cores): an old path kept as an alias.

At run time this module IS ``flexarm.studies.batch`` (the same module object, under its public name
``flexarm.batch``), so that every name, private ones included, monkeypatching and pickles keep working.
"""
import importlib
import sys

from .studies.batch import *  # noqa: F401,F403  (what type checkers see)

_module = importlib.import_module(".studies.batch", __package__)
_module.__name__ = __name__  # the public name it had before the move
sys.modules[__name__] = _module
