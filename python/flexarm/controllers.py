"""``flexarm.controllers`` is :mod:`flexarm.control.controllers` (the control laws written in Python or compiled): an old path kept as an alias.

At run time this module IS ``flexarm.control.controllers`` (the same module object, under its public name
``flexarm.controllers``), so that every name, private ones included, monkeypatching and pickles keep working.
"""
import importlib
import sys

from .control.controllers import *  # noqa: F401,F403  (what type checkers see)

_module = importlib.import_module(".control.controllers", __package__)
_module.__name__ = __name__  # the public name it had before the move
sys.modules[__name__] = _module
