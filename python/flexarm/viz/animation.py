"""Animation of a run: the deformed arm in the plane of motion, from its saved Results.

Joint 1 sits at the origin.  Link 1 points along θ1 and its deflection u1(x1) is drawn transverse to
it; link 2 starts at the deformed tip of link 1 and points along θ1 + θ2 (θ2 is relative to link 1,
with the paper's simplification θ2 = θm2, i.e. without the tip slope u1'(L1)), with u2(x2) transverse
to it; the payload is a marker at the tip of link 2.  Deflections can be exaggerated by a factor.

    from flexarm.animate import animate
    animate(Results.load("nominal.npz"), "arm.gif", exaggerate=1.0, fps=25, duration=5.0)

A run of the single link (``plant.kind = "single_link"``) is drawn the same way: the hub at the origin, the
link along θ with its deflection w(x) normal to it (:func:`link_shape`), the undeformed link at θ dotted,
the target pose dashed and the payload at the tip.

Frames are drawn with matplotlib's Agg canvas (the static parts once, the moving artists on top);
GIFs are written with Pillow (a matplotlib dependency), MP4 by piping the frames to the ``ffmpeg``
program, which must be on the PATH.  No simulation happens here.
"""
from __future__ import annotations

import math
import os
from typing import Any, Callable, Dict, Iterator, Optional, Tuple

import numpy as np

from ..results import Results

__all__ = ["arm_shape", "link_shape", "frame_indices", "animate", "FORMATS"]

#: File extensions :func:`animate` can write, and the encoder used for each.
FORMATS = {".gif": "pillow", ".mp4": "ffmpeg"}


def arm_shape(theta1, theta2, x1: np.ndarray, u1: np.ndarray, x2: np.ndarray, u2: np.ndarray,
              exaggerate: float = 1.0) -> Tuple[np.ndarray, np.ndarray]:
    """Plane coordinates (m) of the nodes of both deformed links.

    ``theta1``, ``theta2`` are scalars or arrays of shape (n,); ``u1``, ``u2`` the node deflections,
    shape (N1+1,) / (N2+1,) or (n, N1+1) / (n, N2+1).  Returns ``(p1, p2)`` of shape (..., N1+1, 2)
    and (..., N2+1, 2): p1[..., j] = x1_j e(θ1) + s u1_j n(θ1), p2[..., j] = p1[..., -1] +
    x2_j e(θ1+θ2) + s u2_j n(θ1+θ2), with e(φ) = (cos φ, sin φ), n(φ) = (-sin φ, cos φ) and s the
    exaggeration factor.
    """
    th1 = np.asarray(theta1, dtype=float)[..., None]
    th12 = th1 + np.asarray(theta2, dtype=float)[..., None]
    s = float(exaggerate)
    u1 = s * np.asarray(u1, dtype=float)
    u2 = s * np.asarray(u2, dtype=float)
    p1 = np.stack([x1 * np.cos(th1) - u1 * np.sin(th1), x1 * np.sin(th1) + u1 * np.cos(th1)], axis=-1)
    tip1 = p1[..., -1:, :]
    p2 = tip1 + np.stack([x2 * np.cos(th12) - u2 * np.sin(th12),
                          x2 * np.sin(th12) + u2 * np.cos(th12)], axis=-1)
    return p1, p2


def link_shape(theta, x: np.ndarray, w: np.ndarray, exaggerate: float = 1.0) -> np.ndarray:
    """Plane coordinates (m) of the nodes of the single link's deformed link, shape (..., N+1, 2).

    ``theta`` is a scalar or an array of shape (n,); ``w`` the node deflections, (N+1,) or (n, N+1):
    p[..., j] = x_j e(θ) + s w_j n(θ), with e(φ) = (cos φ, sin φ), n(φ) = (-sin φ, cos φ) and s the
    exaggeration factor (the tip: (L cos θ - s w(L) sin θ, L sin θ + s w(L) cos θ))."""
    th = np.asarray(theta, dtype=float)[..., None]
    w = float(exaggerate) * np.asarray(w, dtype=float)
    x = np.asarray(x, dtype=float)
    return np.stack([x * np.cos(th) - w * np.sin(th), x * np.sin(th) + w * np.cos(th)], axis=-1)


def frame_indices(t: np.ndarray, fps: float, duration: Optional[float] = None) -> np.ndarray:
    """Record indices of the frames of a real-time animation at ``fps`` frames per second over the
    first ``duration`` seconds of the run (default: all of it): the record nearest each frame time."""
    t = np.asarray(t, dtype=float)
    span = float(t[-1] - t[0]) if duration is None else min(float(duration), float(t[-1] - t[0]))
    n = int(math.floor(span * fps + 1e-9)) + 1
    times = t[0] + np.arange(n) / float(fps)
    idx = np.clip(np.searchsorted(t, times), 0, len(t) - 1)
    left = np.clip(idx - 1, 0, len(t) - 1)
    nearer_left = np.abs(t[left] - times) < np.abs(t[idx] - times)
    return np.where(nearer_left, left, idx)


def _check(name: str, value: float, lo: float, hi: float) -> float:
    x = float(value)
    if not math.isfinite(x) or not lo < x <= hi:
        raise ValueError(f"{name} = {value!r} is out of range: expected {lo:g} < {name} <= {hi:g}")
    return x


def animate(res: Results, out: str = "arm.gif", exaggerate: float = 1.0, fps: float = 25.0,
            duration: Optional[float] = None, dpi: int = 90,
            progress: Optional[Callable[[int, int], None]] = None) -> str:
    """Write an animation of the deformed arm to ``out`` (``.gif`` or ``.mp4``); return the path.

    ``exaggerate`` multiplies the deflections (1 = true scale); ``fps`` is the frame rate and the
    animation runs in real time over the first ``duration`` seconds of the run (default: all of it);
    ``progress(i, n)`` is called after each frame.  Raises ``ValueError`` for a bad argument or
    extension and ``RuntimeError`` when the encoder (ffmpeg for MP4) is not available.
    """
    ext = os.path.splitext(out)[1].lower()
    if ext not in FORMATS:
        raise ValueError(f"cannot write {out!r}: expected a file name ending in "
                         + " or ".join(FORMATS))
    s = _check("exaggerate", exaggerate, 0.0, 1e6)
    fps = _check("fps", fps, 0.0, 120.0)
    if duration is not None:
        duration = _check("duration", duration, 0.0, 1e9)
    if len(res) < 1:
        raise ValueError("these results hold no records")
    from ..plants import PLANTS

    entry = PLANTS.get(getattr(res, "PLANT", ""))  # its angles, its links' deflection fields and its tips (the stamp)
    needs = ("theta",) + tuple(f for f, _ in entry.fields) + ("tip",) if entry else ("theta", "tip")
    missing = [name for name in needs if name not in res.recorded]
    if missing:
        raise ValueError(f"cannot animate these results: they lack {', '.join(missing)}, which time.record left out "
                         f"(an animation draws {', '.join(needs)}: record them, or 'all')")
    ffmpeg = None
    if FORMATS[ext] == "ffmpeg":
        ffmpeg = _ffmpeg()
        if ffmpeg is None:
            raise RuntimeError(f"cannot write {out!r}: MP4 needs the ffmpeg program on the PATH, which "
                               "was not found; install ffmpeg or write a GIF (--out arm.gif)")
    idx = frame_indices(res.t, fps, duration) if len(res) > 1 else np.array([0])
    directory = os.path.dirname(os.path.abspath(out))
    os.makedirs(directory, exist_ok=True)
    frames = _frames(res, idx, s, dpi)
    if ffmpeg is None:
        _write_gif(out, frames, len(idx), fps, progress)
    else:
        _write_mp4(out, frames, len(idx), fps, ffmpeg, progress)
    return out


def _ffmpeg() -> Optional[str]:
    """The ffmpeg executable matplotlib would use, or None when there is none."""
    import shutil

    import matplotlib

    name = matplotlib.rcParams.get("animation.ffmpeg_path", "ffmpeg") or "ffmpeg"
    return shutil.which(name)


def _frame_axes(pts: np.ndarray, extent: Any, dpi: int) -> Tuple[Any, Any, Any]:
    """(figure, canvas, axes) of an animation frame, equal scales in metres: the box around ``pts`` (or
    ``extent``, the same for every frame), padded; its aspect sets the frame's size."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    lo, hi = pts.min(axis=0), pts.max(axis=0)
    if extent is not None:
        lo, hi = np.asarray(extent[0], dtype=float), np.asarray(extent[1], dtype=float)
    pad = 0.08 * float(max(hi - lo)) + 0.05
    lo, hi = lo - pad, hi + pad
    aspect = min(1.25, max(0.6, (hi[1] - lo[1]) / (hi[0] - lo[0])))
    fig = Figure(figsize=(6.4, 6.4 * aspect + 0.5), dpi=dpi)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    fig.subplots_adjust(left=0.13, right=0.97, bottom=0.2, top=0.93)
    ax.set_aspect("equal")
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_xlabel("X (m)")
    ax.set_ylabel("Y (m)")
    ax.grid(alpha=0.25)
    return fig, canvas, ax


def _plant_frames(res: Any) -> Any:
    """The ``frames`` of the figures module of the plant of ``res`` (its registry entry's), or None where the
    plant's figures module has none (the two-link arm's, whose frames this module draws)."""
    from ..plants import PLANTS

    entry = PLANTS.get(getattr(res, "PLANT", ""))
    return None if entry is None else vars(entry.figures).get("frames")


def _frames(res: Results, idx: np.ndarray, s: float, dpi: int,
            extent: Optional[Tuple[Tuple[float, float], Tuple[float, float]]] = None) -> Iterator[np.ndarray]:
    """RGB frames (h, w, 3) of the arm at records ``idx``: the static parts are drawn once and only
    the moving artists are redrawn on top of them (blitting).  ``extent`` ((x0, y0), (x1, y1)), in m,
    fixes the region shown (padded like the default), and with it the frame size; by default it is
    the box around the drawn poses, the origin and the target."""
    own = _plant_frames(res)
    if own is not None:  # another plant's run: its figures module draws its frames
        yield from own(res, idx, s, dpi, extent)
        return
    import matplotlib

    p1, p2 = arm_shape(res.theta[idx, 0], res.theta[idx, 1], res.x1, res.u1[idx], res.x2,
                       res.u2[idx], s)
    cfg = res.config
    L1, L2 = float(res.x1[-1]), float(res.x2[-1])
    target = None
    if cfg is not None:
        th1d, th2d = cfg.target.theta1d, cfg.target.theta2d
        target = np.array([[0.0, 0.0], [L1 * math.cos(th1d), L1 * math.sin(th1d)],
                           [L1 * math.cos(th1d) + L2 * math.cos(th1d + th2d),
                            L1 * math.sin(th1d) + L2 * math.sin(th1d + th2d)]])
    pts = np.concatenate([p1.reshape(-1, 2), p2.reshape(-1, 2), np.zeros((1, 2))]
                         + ([target] if target is not None else []))

    with matplotlib.rc_context({"font.size": 11}):
        fig, canvas, ax = _frame_axes(pts, extent, dpi)
        if target is not None:
            ax.plot(target[:, 0], target[:, 1], color="0.6", ls="--", lw=1.2,
                    label=f"target θ1d = {th1d:g}, θ2d = {th2d:g} rad")
        ax.plot([0], [0], marker="s", ms=12, color="0.25", zorder=5)
        moving: Dict[str, Any] = dict(
            path=ax.plot([], [], color="C3", lw=0.8, alpha=0.6, label="payload path" if s == 1.0 else f"payload path (deflections × {s:g})")[0],
            link1=ax.plot([], [], color="C0", lw=3.5, solid_capstyle="round", label="link 1")[0],
            link2=ax.plot([], [], color="C1", lw=3.5, solid_capstyle="round", label="link 2")[0],
            joint2=ax.plot([], [], marker="o", ms=9, color="0.25", zorder=5)[0],
            payload=ax.plot([], [], marker="s", ms=13, color="C3", mec="k", ls="", zorder=6,
                            label="payload")[0],
            stamp=ax.text(0.03, 0.97, "", transform=ax.transAxes, va="top", ha="left",
                          fontfamily="monospace", fontsize=11,
                          bbox={"boxstyle": "round", "fc": "white", "ec": "0.7", "alpha": 0.9}),
        )
        kind = cfg.controller.kind if cfg is not None else "?"
        scale = "true scale" if s == 1.0 else f"deflections × {s:g}"
        ax.set_title(f"flexarm: {kind} controller, {scale}")
        fig.legend(loc="lower center", ncol=3, fontsize="small", frameon=False)
        for artist in moving.values():
            artist.set_animated(True)
        canvas.draw()
        background = canvas.copy_from_bbox(fig.bbox)
        tips = p2[:, -1, :]
        for k, j in enumerate(idx):
            canvas.restore_region(background)
            moving["link1"].set_data(p1[k, :, 0], p1[k, :, 1])
            moving["link2"].set_data(p2[k, :, 0], p2[k, :, 1])
            moving["joint2"].set_data([p1[k, -1, 0]], [p1[k, -1, 1]])
            moving["payload"].set_data([tips[k, 0]], [tips[k, 1]])
            moving["path"].set_data(tips[: k + 1, 0], tips[: k + 1, 1])
            moving["stamp"].set_text(f"t = {res.t[j]:6.2f} s\nu1(L1) = {res.tip[j, 0] * 100:+7.2f} cm\n"
                                     f"u2(L2) = {res.tip[j, 1] * 100:+7.2f} cm")
            for name in ("path", "link1", "link2", "joint2", "payload", "stamp"):
                ax.draw_artist(moving[name])
            yield np.asarray(canvas.buffer_rgba())[..., :3].copy()


def _write_gif(out: str, frames: Iterator[np.ndarray], n: int, fps: float,
               progress: Optional[Callable[[int, int], None]]) -> None:
    from PIL import Image

    images = []
    palette = None
    for i, rgb in enumerate(frames):
        img = Image.fromarray(rgb)
        if palette is None:  # one palette for the whole animation, from the first frame
            palette = img.quantize(colors=255, method=Image.Quantize.MEDIANCUT)
        images.append(img.quantize(palette=palette, dither=Image.Dither.NONE))
        if progress:
            progress(i + 1, n)
    tmp = out + ".part"
    try:
        images[0].save(tmp, format="GIF", save_all=True, append_images=images[1:],
                       duration=max(1, int(round(1000.0 / fps))), loop=0, optimize=False)
        os.replace(tmp, out)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def _write_mp4(out: str, frames: Iterator[np.ndarray], n: int, fps: float, ffmpeg: str,
               progress: Optional[Callable[[int, int], None]]) -> None:
    import subprocess

    first = next(frames)
    h, w = first.shape[:2]
    cmd = [ffmpeg, "-y", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "rgb24",
           "-s", f"{w}x{h}", "-r", f"{fps:g}", "-i", "-", "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2",
           "-c:v", "libx264", "-pix_fmt", "yuv420p", "-movflags", "+faststart", out]
    proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stderr=subprocess.PIPE)
    assert proc.stdin is not None and proc.stderr is not None
    try:
        for i, rgb in enumerate(_chain(first, frames)):
            proc.stdin.write(np.ascontiguousarray(rgb).tobytes())
            if progress:
                progress(i + 1, n)
        proc.stdin.close()
        err = proc.stderr.read().decode(errors="replace").strip()
        if proc.wait() != 0:
            raise RuntimeError(f"ffmpeg failed writing {out!r}: {err.splitlines()[-1] if err else 'no message'}")
    except BrokenPipeError:
        proc.wait()
        raise RuntimeError(f"ffmpeg stopped while writing {out!r}") from None
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def _chain(first: np.ndarray, rest: Iterator[np.ndarray]) -> Iterator[np.ndarray]:
    yield first
    yield from rest
