"""Figures: :mod:`flexarm.viz.plot` (``flexarm.plot``, the paper's figures and a dashboard of a run) and
:mod:`flexarm.viz.animation` (``flexarm.animate``, the arm in motion as GIF or MP4).  Both draw from
:class:`flexarm.Results` alone; matplotlib is imported when a figure is drawn.
"""
from .animation import FORMATS, animate, arm_shape, frame_indices
from .plot import (active_time, comparison, comparison_figures, dashboard, deflection_surface, joint_angles,
                   joint_torques, paper_figures, save_figures, tip_deflection_comparison, tip_forces,
                   uncertain_function)

__all__ = ["joint_angles", "uncertain_function", "deflection_surface", "joint_torques", "tip_forces",
           "comparison", "tip_deflection_comparison", "dashboard", "paper_figures",
           "comparison_figures", "save_figures", "active_time", "arm_shape", "frame_indices", "animate", "FORMATS"]
