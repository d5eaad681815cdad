"""``flexarm.reproduce`` is :mod:`flexarm.studies.reproduce` (the paper's claims, rerun and checked): an old path kept as an alias.

At run time this module IS ``flexarm.studies.reproduce`` (the same module object, under its public name
``flexarm.reproduce``), so that every name, private ones included, monkeypatching and pickles keep working.
"""
import importlib
import sys

from .studies.reproduce import *  # noqa: F401,F403  (what type checkers see)

_module = importlib.import_module(".studies.reproduce", __package__)
_module.__name__ = __name__  # the public name it had before the move
sys.modules[__name__] = _module
