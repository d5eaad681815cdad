"""``flexarm.viz.single_link`` is :mod:`flexarm.plants.single_link.figures` (the single link's figures, its
registry entry's ``figures_module``): an older path kept as an alias, the same module object."""
import importlib
import sys

from ..plants.single_link.figures import *  # noqa: F401,F403  (what type checkers see)

sys.modules[__name__] = importlib.import_module("flexarm.plants.single_link.figures")
