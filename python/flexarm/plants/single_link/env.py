"""The single flexible link in the Gymnasium environments (:mod:`flexarm.envs`): its id, what its reward
reads, its default input scales and configuration, its frames, and its named classes
:class:`SingleLinkEnv` and :class:`SingleLinkVectorEnv`; a module of the environments layer, kept with its
plant (``Plant.env``).
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from ...config import Config
from ...control.gym_env import FlexArmEnv, PlantEnv
from ...control.vector_env import FlexArmVectorEnv

__all__ = ["ENV_ID", "ENV", "SingleLinkEnv", "SingleLinkVectorEnv"]

#: The id under which :class:`SingleLinkEnv` is registered with Gymnasium.
ENV_ID = "flexarm/SingleLinkFlexible-v0"


def render(env: Any) -> np.ndarray:
    """The single link in the plane at true scale: from the hub, turned by θ, deflected by w normal
    to it; the view is the square of half-side L around the hub, whatever the pose."""
    import matplotlib
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    sim = env.simulator
    lay, y = sim.layout, sim.state
    theta = float(y[lay["theta"]][0])
    x = np.asarray(sim._core.grid("x"), dtype=float)
    w = np.concatenate([[0.0], y[lay["w"]]])
    c, s = math.cos(theta), math.sin(theta)
    px, py = x * c - w * s, x * s + w * c        # x along the link, w normal to it
    L = float(x[-1])
    cfg = env.config
    theta_d = float(getattr(cfg.target, "theta_d"))
    half = L + 0.08 * 2.0 * L + 0.05             # the padding of the two-link frames
    with matplotlib.rc_context({"font.size": 11}):
        fig = Figure(figsize=(6.4, 6.9), dpi=80)
        canvas = FigureCanvasAgg(fig)
        ax = fig.add_subplot()
        fig.subplots_adjust(left=0.13, right=0.97, bottom=0.2, top=0.93)
        ax.set_aspect("equal")
        ax.set_xlim(-half, half)
        ax.set_ylim(-half, half)
        ax.set_xlabel("X (m)")
        ax.set_ylabel("Y (m)")
        ax.grid(alpha=0.25)
        ax.plot([0.0, L * math.cos(theta_d)], [0.0, L * math.sin(theta_d)], color="0.6", ls="--", lw=1.2,
                label=f"target θd = {theta_d:g} rad")
        ax.plot(px, py, color="C0", lw=3.5, solid_capstyle="round", label="link")
        ax.plot([0.0], [0.0], marker="o", ms=14, color="0.25", ls="", zorder=5, label="hub")
        ax.plot([px[-1]], [py[-1]], marker="s", ms=13, color="C3", mec="k", ls="", zorder=6, label="payload")
        ax.text(0.03, 0.97, f"t = {sim.time:6.2f} s\nθ = {theta:+7.3f} rad\nw(L) = {w[-1] * 100:+7.2f} cm",
                transform=ax.transAxes, va="top", ha="left", fontfamily="monospace", fontsize=11,
                bbox={"boxstyle": "round", "fc": "white", "ec": "0.7", "alpha": 0.9})
        ax.set_title(f"flexarm single link: {cfg.controller.kind} controller, true scale")
        fig.legend(loc="lower center", ncol=4, fontsize="small", frameon=False)
        canvas.draw()
        return np.asarray(canvas.buffer_rgba())[..., :3].copy()


def _default_config() -> Config:
    return Config.from_dict({"plant": {"kind": "single_link"}})


#: The link's environment: tracking error e, tip deflection w(L), 5 N m and 2 N of input per unit action.
ENV = PlantEnv(ENV_ID, ("e",), ("wL",), {"tau_max": 5.0, "f_max": 2.0}, _default_config, render,
               "flexarm.envs:SingleLinkEnv", "flexarm.envs:SingleLinkVectorEnv")


class SingleLinkEnv(FlexArmEnv):
    """The single flexible link (``plant.kind = "single_link"``, docs/plants.md) as a Gymnasium
    environment, ``"flexarm/SingleLinkFlexible-v0"``: :class:`FlexArmEnv` on that plant (see the module
    docstring).  The same keywords; ``config`` defaults to ``flexarm.Config(plant={"kind":
    "single_link"})`` and must be a single-link configuration; the action is (τ, F) scaled by
    (tau_max, f_max), defaults 5 N m and 2 N (or the configuration's finite ``control.tau_max``,
    ``control.f_max``); ``residual=True`` adds it to the classical law."""

    default_plant = "single_link"
    plants = ("single_link",)


class SingleLinkVectorEnv(FlexArmVectorEnv):
    """:class:`flexarm.envs.FlexArmVectorEnv` of the single flexible link (members :class:`SingleLinkEnv`)."""

    env_class = SingleLinkEnv
