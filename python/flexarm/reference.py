"""``flexarm.reference`` is :mod:`flexarm.plants.two_link.twin` (the NumPy twin of the two-link arm): an old path kept as an alias.

At run time this module IS ``flexarm.plants.two_link.twin`` (the same module object, under its public name
``flexarm.reference``), so that every name, private ones included, monkeypatching and pickles keep working.
"""
import importlib
import sys

from .plants.two_link.twin import *  # noqa: F401,F403  (what type checkers see)

_module = importlib.import_module(".plants.two_link.twin", __package__)
_module.__name__ = __name__  # the public name it had before the move
sys.modules[__name__] = _module
