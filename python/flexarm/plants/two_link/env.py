"""The two-link arm in the Gymnasium environments (:mod:`flexarm.envs`): its id, what its reward reads, its
default input scales and configuration, and its frames; a module of the environments layer, kept with its
plant (``Plant.env``).
"""
from __future__ import annotations

from typing import Any

import numpy as np

from ...config import paper_config
from ...control.gym_env import PlantEnv

#: The id under which :class:`flexarm.envs.FlexArmEnv` is registered with Gymnasium.
ENV_ID = "flexarm/TwoLinkFlexible-v0"


def render(env: Any) -> np.ndarray:
    """The arm at the environment's current state in the plane, at true scale, drawn by the same code as
    ``flexarm animate``; the view holds the whole reach of the arm, whatever its pose."""
    from ...viz.animation import _frames
    from ...results import Results

    sim = env.simulator
    lay, y = sim.layout, sim.state
    u1 = np.concatenate([[0.0], y[lay["u1"]]])[None, :]
    u2 = np.concatenate([[0.0], y[lay["u2"]]])[None, :]
    z2 = np.zeros((1, 2))
    snap = Results(t=np.array([sim.time]), theta=y[lay["theta"]][None, :].copy(),
                   dtheta=y[lay["dtheta"]][None, :].copy(), x1=np.asarray(sim._core.x1, dtype=float),
                   x2=np.asarray(sim._core.x2, dtype=float), u1=u1, u2=u2,
                   tip=np.array([[u1[0, -1], u2[0, -1]]]), tip_velocity=z2, tau=z2, f=z2,
                   a=np.zeros(1), a_hat=np.zeros(1), W=np.zeros((1, 0)), b=z2, V=np.zeros(1),
                   config=env.config)
    # the whole reach of the arm, whatever its pose: one view, and one frame size, for every frame
    reach = float(snap.x1[-1] + snap.x2[-1])
    return next(_frames(snap, np.array([0]), 1.0, 80, extent=((-reach, -reach), (reach, reach))))


#: The arm's environment: tracking errors e1, e2, tip deflections u1(L1), u2(L2), 50 N m and 20 N of input
#: per unit action, the paper's nominal case.
ENV = PlantEnv(ENV_ID, ("e1", "e2"), ("u1E", "u2E"), {"tau_max": 50.0, "f_max": 20.0}, paper_config, render,
               "flexarm.envs:FlexArmEnv", "flexarm.envs:FlexArmVectorEnv")
