"""``flexarm.envs`` is :mod:`flexarm.control.envs` (the Gymnasium environment; importing it registers "flexarm/TwoLinkFlexible-v0"): an old path kept as an alias.

At run time this module IS ``flexarm.control.envs`` (the same module object, under its public name
``flexarm.envs``), so that every name, private ones included, monkeypatching and pickles keep working.
"""
import importlib
import sys

from .control.envs import *  # noqa: F401,F403  (what type checkers see)

_module = importlib.import_module(".control.envs", __package__)
_module.__name__ = __name__  # the public name it had before the move
sys.modules[__name__] = _module
