"""Control: the laws that close the loop and the environment an agent closes it through.

* :mod:`flexarm.control.controllers` (``flexarm.controllers``) -- a controller of your own, written in
  Python (:class:`Controller`) or compiled (:class:`CompiledController`, numba), and the paper's law
  written as one (:class:`PythonRBFController`); the built-in laws are the plant's (``controller.kind``);
* :mod:`flexarm.control.linear` -- the built-in linear law's fields from a linear design
  (:func:`linear_law`: python-control, SciPy, matrices, ``.npz``; docs/linear.md);
* :mod:`flexarm.control.envs` (``flexarm.envs``) -- the Gymnasium environments, single and vector, imported on its own
  (it needs gymnasium): ``import flexarm.envs`` registers ``"flexarm/TwoLinkFlexible-v0"``.

Both need the compiled core.
"""
from .controllers import (INPUTS, MAX_STATE, MEASUREMENT_UNITS, MEASUREMENTS, ORACLE, CompiledController, Controller,
                          Measurements, PythonRBFController, boundary_law)
from .linear import linear_law, save_linear_law

__all__ = ["MEASUREMENTS", "MEASUREMENT_UNITS", "ORACLE", "Measurements", "Controller", "CompiledController",
           "boundary_law", "PythonRBFController", "INPUTS", "MAX_STATE", "linear_law", "save_linear_law"]
