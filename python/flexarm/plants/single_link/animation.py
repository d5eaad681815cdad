"""The single link's animation frames (``plant.kind = "single_link"``): the hub at the origin, the link along θ
with its deflection w(x) normal to it (:func:`flexarm.viz.animation.link_shape`), the undeformed link at θ
dotted, the target pose dashed and the payload at the tip.  :func:`flexarm.viz.animation.animate` draws a
run of the link with :func:`frames`, which the plant's figures module (:mod:`flexarm.plants.single_link.figures`)
hands on.
"""
from __future__ import annotations

import math
from typing import Any, Dict, Iterator, Optional, Tuple

import numpy as np

__all__ = ["frames"]


def _link_scene(res: Any, idx: np.ndarray, s: float, dpi: int,
                extent: Optional[Tuple[Tuple[float, float], Tuple[float, float]]] = None):
    """The single link's figure: (canvas, moving artists by name, draw(k) that sets the moving artists
    to frame k, i.e. record ``idx[k]``, and returns the RGB frame).  ``extent`` as in :func:`frames`."""
    import matplotlib

    from ...viz.animation import _frame_axes, link_shape

    p = link_shape(res.theta[idx], res.x, res.w[idx], s)
    L = float(res.x[-1])
    chords = np.stack([np.zeros((len(idx), 2)), L * np.stack([np.cos(res.theta[idx]), np.sin(res.theta[idx])], -1)], 1)
    cfg = res.config
    target = None
    if cfg is not None:
        th_d = cfg.target.theta_d
        target = np.array([[0.0, 0.0], [L * math.cos(th_d), L * math.sin(th_d)]])
    pts = np.concatenate([p.reshape(-1, 2), chords.reshape(-1, 2), np.zeros((1, 2))]
                         + ([target] if target is not None else []))
    with matplotlib.rc_context({"font.size": 11}):
        fig, canvas, ax = _frame_axes(pts, extent, dpi)
        if target is not None:
            ax.plot(target[:, 0], target[:, 1], color="0.6", ls="--", lw=1.2, label=f"target θd = {th_d:g} rad")
        from matplotlib.patches import Circle

        r_hub = 0.06 * L                                 # the hub, with a spoke that shows its rotation
        ax.add_patch(Circle((0.0, 0.0), r_hub, color="0.25", zorder=5))
        moving: Dict[str, Any] = dict(
            path=ax.plot([], [], color="C3", lw=0.8, alpha=0.6, label="payload path" if s == 1.0 else f"payload path (deflections × {s:g})")[0],
            chord=ax.plot([], [], color="0.35", ls=":", lw=1.2, label="undeformed link (θ)")[0],
            link=ax.plot([], [], color="C0", lw=3.5, solid_capstyle="round", label="link")[0],
            hub=ax.plot([], [], color="w", lw=2.0, solid_capstyle="round", zorder=6)[0],
            payload=ax.plot([], [], marker="s", ms=13, color="C3", mec="k", ls="", zorder=6, label="payload")[0],
            stamp=ax.text(0.03, 0.97, "", transform=ax.transAxes, va="top", ha="left", fontfamily="monospace",
                          fontsize=11, bbox={"boxstyle": "round", "fc": "white", "ec": "0.7", "alpha": 0.9}),
        )
        kind = cfg.controller.kind if cfg is not None else "?"
        scale = "true scale" if s == 1.0 else f"deflections × {s:g}"
        ax.set_title(f"flexarm single link: {kind} law, {scale}")
        fig.legend(loc="lower center", ncol=3, fontsize="small", frameon=False)
        for artist in moving.values():
            artist.set_animated(True)
        canvas.draw()
        background = canvas.copy_from_bbox(fig.bbox)

    def draw(k: int) -> np.ndarray:
        j = idx[k]
        canvas.restore_region(background)
        moving["link"].set_data(p[k, :, 0], p[k, :, 1])
        moving["chord"].set_data(chords[k, :, 0], chords[k, :, 1])
        moving["hub"].set_data([0.0, 0.8 * r_hub * math.cos(res.theta[j])], [0.0, 0.8 * r_hub * math.sin(res.theta[j])])
        moving["payload"].set_data([p[k, -1, 0]], [p[k, -1, 1]])
        moving["path"].set_data(p[: k + 1, -1, 0], p[: k + 1, -1, 1])
        moving["stamp"].set_text(f"t = {res.t[j]:6.2f} s\nθ = {res.theta[j]:+7.3f} rad\n"
                                 f"w(L) = {res.tip[j] * 100:+6.2f} cm")
        for name in ("path", "chord", "link", "hub", "payload", "stamp"):
            fig.axes[0].draw_artist(moving[name])
        return np.asarray(canvas.buffer_rgba())[..., :3].copy()

    return canvas, moving, draw


def frames(res: Any, idx: np.ndarray, s: float, dpi: int,
           extent: Optional[Tuple[Tuple[float, float], Tuple[float, float]]] = None) -> Iterator[np.ndarray]:
    """RGB frames (h, w, 3) of the single link at records ``idx``, deflections × ``s``, at ``dpi``
    (:func:`flexarm.viz.animation.animate` calls it; ``extent`` as there)."""
    _, _, draw = _link_scene(res, idx, s, dpi, extent)
    for k in range(len(idx)):
        yield draw(k)
