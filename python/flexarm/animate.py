"""``flexarm.animate`` is :mod:`flexarm.viz.animation` (the animations of a run): an old path kept as an alias.

At run time this module IS ``flexarm.viz.animation`` (the same module object, under its public name
``flexarm.animate``), so that every name, private ones included, monkeypatching and pickles keep working.
"""
import importlib
import sys

from .viz.animation import *  # noqa: F401,F403  (what type checkers see)

_module = importlib.import_module(".viz.animation", __package__)
_module.__name__ = __name__  # the public name it had before the move
sys.modules[__name__] = _module
