"""Figures of a run: pure functions from :class:`~flexarm.results.Results` to matplotlib figures.

No simulation happens here.  Each function draws a figure of its own and returns it (a
:class:`matplotlib.figure.Figure`, which the caller saves or shows; :func:`save_figures` writes several
PNGs and closes them), or, given ``ax=`` (the single-panel figures) or ``fig=`` (the multi-panel ones: a
Figure or a SubFigure from ``Figure.subfigures``), draws there and returns the list of artists it drew
(lines, surfaces, colorbars, legends), so that panels compose into one figure of the caller's.

* :func:`joint_angles` (the paper's Fig. 3), :func:`uncertain_function` (Fig. 4),
  :func:`deflection_surface` (Figs. 5, 6), :func:`joint_torques` (Fig. 7), :func:`tip_forces` (Fig. 8);
* :func:`comparison` (Fig. 9 (a)-(d): the ``rbf`` run against the pure-boundary run) and
  :func:`tip_deflection_comparison` (both runs' tip deflections on one plot, linear and log);
* :func:`dashboard` -- angles, a/â, tip deflections and the Lyapunov function on one page;
* :func:`paper_figures`, :func:`comparison_figures` -- the above by file stem.

Every one of them draws the other plants too: given the results of a plant whose registry entry names a
figures module of its own (``Plant.figures_module``; the single link's is
:mod:`flexarm.plants.single_link.figures`), it hands them over to that module's figure of the same name or
of the name its ``ANALOGUES`` give, or refuses them with what its ``INSTEAD`` says (``joint_torques`` and
``tip_forces`` draw the two-link arm's τ1, τ2 and f1, f2: the single link's τ and F are
:func:`hub_inputs`').  Those modules' own figures are here as well, by name (``flexarm.plot.hub_angle``,
:func:`tip_deflection`, :func:`hub_inputs`, :func:`payload_estimate`, :func:`energy` of the single link).
:func:`bode` (:mod:`flexarm.viz.linear`) draws a linear model's frequency response (docs/linear.md).

The set-point step at t = 0 gives τ1(0) = k1 θ1d and τ2(0) = k3 θ2d (hundreds of N m) for about a
millisecond and would flatten every input plot, so the input figures have a zoom panel on the first
milliseconds and a main panel that starts after them.  A record interval of 5 ms cannot resolve that
step: pass ``zoom=`` a run of the same configuration over the first few milliseconds recorded at every
step to draw the zoom panel from it.
"""
from __future__ import annotations

import functools
import math
import os
from typing import Any, Dict, List, Optional, Sequence

import numpy as np

from ..results import Results
from ._common import (_artists, _check_ax, _drawable, _fmt_s, _nice_ceil, _own_figure, _plt, _running_max, _time_panel,  # noqa: F401
                      _t_max_of)
from .linear import bode

__all__ = ["joint_angles", "uncertain_function", "deflection_surface", "joint_torques", "tip_forces",
           "comparison", "tip_deflection_comparison", "dashboard", "paper_figures",
           "comparison_figures", "save_figures", "active_time", "bode"]

_BAND = 0.02  # the 2 % band of the settling and tracking times (as in flexarm.summary)
_COLORS = ("C0", "C1")


def _own_figures(res: Any) -> Any:
    """The figures module of the plant of ``res`` when it has one of its own (one with ``ANALOGUES``), else None:
    this module draws the default plant's."""
    from ..plants import PLANTS

    entry = PLANTS.get(getattr(res, "PLANT", ""))
    module = entry.figures if entry is not None else None
    return module if module is not None and "ANALOGUES" in vars(module) else None


def _either_plant(fn):
    """Hand the results of a plant with a figures module of its own (the first argument) to that module's
    figure of the same name, or of the name its ``ANALOGUES`` give, or refuse them with its ``INSTEAD``."""
    @functools.wraps(fn)
    def dispatch(res, *args, **kwargs):
        own = _own_figures(res)
        if own is None:
            return fn(res, *args, **kwargs)
        name = own.ANALOGUES.get(fn.__name__, fn.__name__)
        if name is None or not hasattr(own, name):
            instead = getattr(own, "INSTEAD", {}).get(fn.__name__)
            raise TypeError(f"{fn.__name__} {instead}" if instead else
                            f"{fn.__name__} has no analogue for these results of plant.kind = {res.PLANT!r}: its "
                            f"figures are {', '.join(own.__all__)}")
        return getattr(own, name)(res, *args, **kwargs)
    return dispatch


def _plant_exports() -> Dict[str, Any]:
    """The figures the plants' own figures modules export here (their ``EXPORTS``), by name."""
    from ..plants import PLANTS

    out: Dict[str, Any] = {}
    for entry in PLANTS.values():
        module = entry.figures
        if "ANALOGUES" in vars(module):
            out.update((name, getattr(module, name)) for name in vars(module).get("EXPORTS", ()))
    return out


def __dir__() -> List[str]:
    return sorted(set(globals()) | set(__all__))


def __getattr__(name: str) -> Any:
    """The figures of the plants' own figures modules, by name (``flexarm.plot.hub_angle``: their ``EXPORTS``)."""
    figures = _plant_exports()
    if name in figures:
        return figures[name]
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _ids(ax) -> frozenset:
    return frozenset(id(a) for a in ax.get_children())


def _t_max(res: Results, t_max: Optional[float]) -> float:
    return _t_max_of(res, t_max, active_time)


def _label(res: Results) -> str:
    kind = res.diagnostics.get("controller") or (res.config.controller.kind if res.config is not None else "?")
    return {"rbf": "RBF", "boundary": "pure boundary (fixed â)", "adaptive": "adaptive boundary",
            "identifier": "identifier (no oracle)", "pd": "PD", "none": "no control"}.get(kind, kind)


def _short_label(res: Results) -> str:
    kind = res.diagnostics.get("controller") or (res.config.controller.kind if res.config is not None else "?")
    return {"rbf": "RBF", "boundary": "fixed"}.get(kind, _label(res).split(" (")[0])


#: Line styles and colours of the runs of a comparison, in order (rbf first).
_RUN_STYLES = ("-", "--", "-.", (0, (1, 1.5)))
_RUN_COLORS = ("C3", "C2", "C0", "C1")


@_either_plant
def active_time(res: Results, fraction: float = 0.01) -> float:
    """A round time that covers the motion: past it, both links' deflections stay below ``fraction``
    of their peak.  Never beyond the end of the run."""
    t = res.t
    kept = res.recorded
    profiles = ([res.u1, res.u2] if {"u1", "u2"} <= set(kept) else
                [res.tip[:, :1], res.tip[:, 1:]] if "tip" in kept else [])  # time.record may leave them out
    if not profiles:
        return float(t[-1])
    amp = np.maximum(*[np.max(np.abs(u), axis=1) / max(np.max(np.abs(u)), 1e-300) for u in profiles])
    above = np.flatnonzero(amp > fraction)
    if above.size == 0 or above[-1] + 1 >= len(t):
        return float(t[-1])
    return float(min(t[-1], _nice_ceil(1.25 * t[above[-1]])))


# ------------------------------------------------------------------------------------- angles, a

def _angles(ax, runs: Sequence[Results], styles=_RUN_STYLES) -> None:
    cfg = runs[0].config
    targets = (cfg.target.theta1d, cfg.target.theta2d)
    for i, (lab, col) in enumerate(zip(("θ1", "θ2"), _COLORS)):
        for res, ls in zip(runs, styles):
            name = lab if len(runs) == 1 else f"{lab}, {_label(res)}" if len(runs) == 2 else \
                (_label(res) if i == 0 else None)
            ax.plot(res.t, res.theta[:, i], color=col, ls=ls, lw=1.6, label=name)
        ax.axhline(targets[i], color=col, ls=":", lw=1.0, label=f"{lab}d = {targets[i]:g} rad")
    _time_panel(ax, runs, "joint angle (rad)")


@_either_plant
def joint_angles(res: Results, ax: Any = None):
    """Joint angles θ1, θ2 with their targets θ1d, θ2d (the paper's Fig. 3).

    With ``ax``, drawn there and the artists returned; else a new figure, returned."""
    own = ax is None
    if own:
        fig, ax = _plt().subplots(figsize=(7, 4), layout="constrained")
    _check_ax(ax)
    before = _ids(ax)
    _angles(ax, [res])
    ts = [_settling(res, i) for i in range(2)]
    for i, t_s in enumerate(ts):
        if math.isfinite(t_s):
            ax.axvline(t_s, color=_COLORS[i], lw=0.8, alpha=0.6)
    ax.set_title("Joint angles (2 % settling: θ1 " + _fmt_s(ts[0]) + ", θ2 " + _fmt_s(ts[1]) + ")")
    return fig if own else _artists(ax, before)


def _settling(res: Results, i: int) -> float:
    from ..analysis.summary import settling_time

    target = (res.config.target.theta1d, res.config.target.theta2d)[i]
    return settling_time(res.t, res.theta[:, i], target, _BAND)


def _tracking(res: Results) -> float:
    from ..analysis.summary import stays_within_after

    return stays_within_after(res.t, np.abs(res.a - res.a_hat) <= _BAND * np.abs(res.a))


def _a(ax, runs: Sequence[Results], styles=("--", "-.", (0, (5, 1.5)), (0, (1, 1.5)))) -> None:
    ax.plot(runs[0].t, runs[0].a, color="k", lw=2.0, label="a(t), true value (17)")
    for res, ls, col in zip(runs, styles, _RUN_COLORS):
        ax.plot(res.t, res.a_hat, color=col, ls=ls, lw=1.6, label=f"â(t), {_label(res)}")
    _time_panel(ax, runs, "a (kg)")


def _a_error(ax, runs: Sequence[Results], styles=("-",) * 4) -> None:
    low = _BAND * 100
    for res, ls, col in zip(runs, styles, _RUN_COLORS):
        rel = np.abs(res.a - res.a_hat) / np.abs(res.a) * 100.0
        positive = rel[rel > 0]
        if positive.size:
            low = min(low, float(np.min(positive)))
        t_tr = _tracking(res)
        ax.semilogy(res.t, np.maximum(rel, 1e-12), color=col, ls=ls, lw=1.4,
                    label=f"{_label(res)}: within 2 % from {_fmt_s(t_tr)}")
        if math.isfinite(t_tr):
            ax.axvline(t_tr, color=col, lw=0.8, alpha=0.7)
    ax.axhline(_BAND * 100, color="k", ls=":", lw=1.0, label="2 % band")
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("|a − â| / a (%)")
    ax.set_xlim(runs[0].t[0], runs[0].t[-1])
    ax.set_ylim(max(1e-10, 10.0 ** math.floor(math.log10(low))), 200)  # the whole error, not clipped
    ax.legend(loc="upper right", fontsize="small")
    ax.grid(alpha=0.3, which="both")


@_either_plant
def uncertain_function(res: Results, fig: Any = None):
    """The uncertain function a(t) (17) and its estimate â(t) (the paper's Fig. 4), with the
    relative error on a log scale and the 2 % band below.

    With ``fig`` (a Figure or SubFigure), drawn there and the artists returned; else a new figure."""
    fig, own = _own_figure(fig, figsize=(7, 5.5))
    ax0, ax1 = fig.subplots(2, 1, sharex=True, gridspec_kw={"height_ratios": [2, 1]})
    _a(ax0, [res])
    ax0.set_xlabel("")
    ax0.set_title(f"Uncertain function a(t) and its estimate, {_label(res)} controller")
    _a_error(ax1, [res])
    return fig if own else _artists(ax0) + _artists(ax1)


# ------------------------------------------------------------------------------------- deflections

def _surface(ax, res: Results, link: int, t_max: float, max_rows: int = 200, zoom: float = 0.95):
    x = res.x1 if link == 1 else res.x2
    u = res.u1 if link == 1 else res.u2
    keep = res.t <= t_max + 1e-12
    t, u = res.t[keep], u[keep]
    stride = max(1, int(math.ceil(len(t) / max_rows)))
    t, u = t[::stride], u[::stride]
    T, X = np.meshgrid(t, x, indexing="ij")
    surf = ax.plot_surface(T, X, u, cmap="viridis", linewidth=0, antialiased=False,
                           rcount=u.shape[0], ccount=u.shape[1], shade=False)
    ax.plot(t, np.full_like(t, x[-1]), u[:, -1], color="k", lw=0.9)  # the tip trace u(L, t)
    ax.set_xlabel("time t (s)", labelpad=8)
    ax.set_ylabel(f"x{link} (m)", labelpad=8)
    ax.set_zlabel(f"u{link}(x{link}, t) (m)", labelpad=10)
    ax.set_xlim(t[0], t_max)
    ax.set_ylim(x[0], x[-1])
    ax.view_init(elev=24, azim=-125)
    try:
        ax.set_box_aspect((2.0, 1.25, 1.0), zoom=zoom)
    except TypeError:  # pragma: no cover - matplotlib < 3.6 has no zoom
        ax.set_box_aspect((2.0, 1.25, 1.0))
    return surf


@_either_plant
def deflection_surface(res: Results, link: int = 1, t_max: Optional[float] = None, ax: Any = None):
    """Deflection u_link(x, t) as a surface over (t, x) (the paper's Figs. 5 and 6).

    ``t_max`` (s) limits the time axis; by default :func:`active_time`, after which the deflection
    stays below 1 % of its peak (the title states the bound over the rest of the run). With ``ax`` (a
    3D axes, ``projection="3d"``), drawn there with its colorbar beside it and the artists returned.
    """
    if link not in (1, 2):
        raise ValueError(f"link must be 1 or 2, got {link!r}")
    if ax is not None:
        _check_ax(ax)
        if getattr(ax, "name", "") != "3d":
            raise ValueError(f"ax must be a 3D axes (projection='3d'), got a {ax.name!r} axes")
    t_max = _t_max(res, t_max)
    title = f"Deflection of link {link}, u{link}(x{link}, t), {_label(res)} controller{_rest(res, link, t_max)}"
    if ax is None:
        fig = _plt().figure(figsize=(8.6, 5.5))
        ax = fig.add_axes((0.0, 0.0, 0.9, 0.9), projection="3d")
        surf = _surface(ax, res, link, t_max)
        cax = fig.add_axes((0.9, 0.18, 0.018, 0.55))
        fig.colorbar(surf, cax=cax, label=f"u{link} (m)")
        fig.suptitle(title)
        return fig
    before = _ids(ax)
    surf = _surface(ax, res, link, t_max)
    bar = ax.figure.colorbar(surf, ax=ax, shrink=0.6, pad=0.1, label=f"u{link} (m)")
    ax.set_title(title, fontsize="medium")
    return _artists(ax, before) + [bar]


def _rest(res: Results, link: int, t_max: float) -> str:
    u = res.u1 if link == 1 else res.u2
    later = res.t > t_max + 1e-12
    if not later.any():
        return ""
    return f"\nfirst {t_max:g} s shown; afterwards |u{link}| ≤ {_fmt_len(float(np.max(np.abs(u[later]))))}"


def _fmt_len(m: float) -> str:
    """A length in metres, the one deflection unit of every figure (``0.00159`` -> ``1.59e-03 m``)."""
    return f"{m:.3g} m"


# ------------------------------------------------------------------------------------- inputs

def _inputs(res: Results, name: str, labels, quantity: str, unit: str, title: str,
            zoom: Optional[Results], skip: float = 0.01, fig: Any = None):
    arr = getattr(res, name)
    fig, own = _own_figure(fig, figsize=(11, 4))
    ax0, ax1 = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1, 2.2]})
    src = zoom if zoom is not None else res
    z_arr = getattr(src, name)
    z_end = min(float(src.t[-1]), 0.02)
    early = src.t <= z_end + 1e-12
    step = float(np.median(np.diff(src.t))) if len(src) > 1 else 0.0
    late = res.t >= res.t[0] + skip
    for i, lab in enumerate(labels):
        ax0.plot(src.t[early] * 1e3, z_arr[early, i], color=_COLORS[i], marker="o", ms=2.5, lw=1.2,
                 label=f"{lab}(0) = {z_arr[0, i] + 0.0:.4g} {unit}")
        ax1.plot(res.t[late], arr[late, i], color=_COLORS[i], lw=1.0,
                 label=f"{lab}, max |{lab}| = {np.max(np.abs(arr[late, i])):.3g} {unit}")
    ax0.set_xlabel("time t (ms)")
    ax0.set_title(f"first {z_end * 1e3:g} ms, a point every {step * 1e3:g} ms",
                  fontsize="medium")
    ax1.set_xlabel("time t (s)")
    ax1.set_xlim(res.t[0], res.t[-1])
    ax1.set_title(f"after the first {skip * 1e3:g} ms", fontsize="medium")
    for ax in (ax0, ax1):
        ax.set_ylabel(f"{quantity} ({unit})")
        ax.grid(alpha=0.3)
        ax.axhline(0.0, color="k", lw=0.5)
        ax.legend(loc="best", fontsize="small")
    fig.suptitle(f"{title}, {_label(res)} controller")
    fig.supxlabel("The ripple is the arm's lightly damped flexible modes, which the law's boundary terms "
                  "read and feed back (flexarm check lists the modes and their damping).",
                  fontsize="small", color="0.3")
    return fig if own else _artists(ax0) + _artists(ax1)


@_either_plant
def joint_torques(res: Results, zoom: Optional[Results] = None, fig: Any = None):
    """Joint torques τ1, τ2 (31)-(32) (the paper's Fig. 7), with a zoom on the t = 0 step.

    ``zoom``: optional Results of the same configuration recorded densely over the first ms.
    With ``fig`` (a Figure or SubFigure), drawn there and the artists returned."""
    return _inputs(res, "tau", ("τ1", "τ2"), "torque", "N m", "Joint torques (31)-(32)", zoom, fig=fig)


@_either_plant
def tip_forces(res: Results, zoom: Optional[Results] = None, fig: Any = None):
    """Tip forces f1, f2 (33)-(34) (the paper's Fig. 8), with a zoom on the first milliseconds.

    With ``fig`` (a Figure or SubFigure), drawn there and the artists returned."""
    return _inputs(res, "f", ("f1", "f2"), "force", "N", "Tip forces (33)-(34)", zoom, fig=fig)


# ------------------------------------------------------------------------------------- comparison

def _check_pair(rbf: Results, *others: Results) -> None:
    if len(others) + 1 > len(_RUN_STYLES):
        raise ValueError(f"{len(others) + 1} runs to compare: at most {len(_RUN_STYLES)}")
    if rbf.config is None or any(o.config is None for o in others):
        raise ValueError("every result needs its configuration")
    for o in others:
        if rbf.config.plant != o.config.plant or rbf.config.target != o.config.target:
            raise ValueError("the runs to compare must share the plant and the target")


@_either_plant
def comparison(rbf: Results, boundary: Results, *others: Results, t_max: Optional[float] = None,
               fig: Any = None):
    """The paper's Fig. 9: (a) joint angles and (b) a(t) with every run's estimate, for the ``rbf``
    run, the pure-boundary run and up to two more (``reproduce`` adds the oracle-free ``adaptive``
    and ``identifier`` laws); (c), (d) the deflection surfaces u1, u2 of the ``rbf`` run. One line
    style per law in every panel (and one colour per law where the panel has one curve per law).

    With ``fig`` (a Figure or SubFigure), drawn there and the artists returned."""
    runs = [rbf, boundary, *others]
    _check_pair(*runs)
    fig, own = _own_figure(fig, figsize=(13, 10))
    grid = fig.add_gridspec(2, 2, height_ratios=(1.0, 1.25))
    drawn: List[Any] = []
    sub = grid[0, 0].subgridspec(2, 1, height_ratios=(2.0, 1.0), hspace=0.05)
    axa = fig.add_subplot(sub[0])
    _angles(axa, runs)
    axa.set_title("(a) joint angles θ1 (blue), θ2 (orange); line style: the law", fontsize="medium")
    axa.set_xlabel("")
    # the curves overlap: each law's difference from the paper's law, below
    axd = fig.add_subplot(sub[1], sharex=axa)
    for res, ls in zip(runs[1:], _RUN_STYLES[1:]):
        for i, col in enumerate(_COLORS):
            diff = np.interp(rbf.t, res.t, res.theta[:, i]) - rbf.theta[:, i]
            axd.plot(rbf.t, diff, color=col, ls=ls, lw=1.2, label=f"θ{i + 1}, {_short_label(res)} − {_short_label(rbf)}")
    axd.axhline(0.0, color="k", lw=0.6)
    axd.set_xlabel("time t (s)")
    axd.set_ylabel("Δθ (rad)")
    axd.grid(alpha=0.3)
    axd.legend(fontsize="x-small", ncol=2, loc="upper right")
    axb = fig.add_subplot(grid[0, 1])
    _a(axb, runs, styles=_RUN_STYLES)
    tracking = [f"{_short_label(r)} {_fmt_s(_tracking(r))}" for r in runs]
    half = (len(tracking) + 1) // 2
    axb.set_title("(b) uncertain function a(t) and the estimates\n|a − â| ≤ 2 % a from: " + ", ".join(tracking[:half])
                  + ("\n" + ", ".join(tracking[half:]) if len(tracking) > 2 else
                     (", " + ", ".join(tracking[half:]) if tracking[half:] else "")), fontsize="medium")
    t_max = _t_max(rbf, t_max)
    for k, (link, tag) in enumerate(((1, "c"), (2, "d"))):
        ax = fig.add_subplot(grid[1, k], projection="3d")
        _surface(ax, rbf, link, t_max, max_rows=150, zoom=1.0)   # (the z axis gives u in m: no colorbar, no room)
        drawn += _artists(ax)
        ax.set_title(f"({tag}) deflection u{link}(x{link}, t), {_short_label(rbf)}{_rest(rbf, link, t_max)}",
                     fontsize="medium")
    fig.suptitle(("Comparison with pure boundary control" if not others else
                  "The paper's law against fixed, adaptive and identified estimates") +
                 f" (Tables 1-2: L1 = {rbf.config.plant.L1:g} m, "
                 f"L2 = {rbf.config.plant.L2:g} m, m2 = {rbf.config.plant.m2:g} kg, "
                 f"mt = {rbf.config.plant.mt:g} kg)")
    return fig if own else _artists(axa) + _artists(axd) + _artists(axb) + drawn


@_either_plant
def tip_deflection_comparison(rbf: Results, boundary: Results, *others: Results, fig: Any = None):
    """Tip deflections u1(L1, t), u2(L2, t) of every run: linear (top) and |u| on a log scale
    (bottom), which shows the residual vibration that the linear scale hides.

    With ``fig`` (a Figure or SubFigure), drawn there and the artists returned."""
    runs = [rbf, boundary, *others]
    _check_pair(*runs)
    fig, own = _own_figure(fig, figsize=(12, 6.5))
    axes = fig.subplots(2, 2)
    t_max = active_time(rbf)
    for j in range(2):
        for res, ls, col in zip(runs, _RUN_STYLES, _RUN_COLORS):
            u = res.tip[:, j]
            axes[0, j].plot(res.t, u, ls=ls, color=col, lw=1.3, label=_label(res))
            axes[1, j].semilogy(res.t, np.maximum(_running_max(np.abs(u), 0.1, res.t), 1e-12),
                                ls=ls, color=col, lw=1.2,
                                label=f"{_label(res)}: max over the last 1 s "
                                      f"{_fmt_len(float(np.max(np.abs(u[res.t >= res.t[-1] - 1.0]))))}")
        axes[0, j].set_xlim(0, t_max)
        axes[0, j].set_ylabel(f"u{j + 1}(L{j + 1}, t) (m)")
        axes[0, j].set_title(f"tip of link {j + 1}, first {t_max:g} s")
        axes[1, j].set_xlim(rbf.t[0], rbf.t[-1])
        axes[1, j].set_ylabel(f"|u{j + 1}(L{j + 1}, t)| (m)")
        axes[1, j].set_xlabel("time t (s)")
        axes[1, j].set_title(f"tip of link {j + 1}, whole run, log scale (max over 0.1 s windows)")
        axes[1, j].set_ylim(1e-8, 1.0)
        for ax in axes[:, j]:
            ax.grid(alpha=0.3, which="both")
        axes[0, j].legend(loc="lower right", fontsize="small")
        axes[1, j].legend(loc="upper right", fontsize="small")
    for ax in axes[0]:
        ax.set_xlabel("time t (s)")
    fig.suptitle("Tip deflections: " + " vs ".join(_label(r) for r in runs))
    return fig if own else [a for ax in axes.flat for a in _artists(ax)]


# ------------------------------------------------------------------------------------- dashboard

@_either_plant
def dashboard(res: Results, fig: Any = None):
    """One figure with angles, a/â, tip deflections and the Lyapunov function.

    With ``fig`` (a Figure or SubFigure), drawn there and the artists returned."""
    fig, own = _own_figure(fig, figsize=(12, 7))
    axes = fig.subplots(2, 2)
    _angles(axes[0, 0], [res])
    axes[0, 0].set_title("Joint angles")
    _a(axes[0, 1], [res])
    axes[0, 1].set_title("Uncertain function")
    ax = axes[1, 0]
    ax.plot(res.t, res.tip[:, 0], label="u1(L1)")
    ax.plot(res.t, res.tip[:, 1], label="u2(L2)")
    ax.set_xlim(0, active_time(res))
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("tip deflection (m)")
    ax.set_title("Tip deflections")
    ax.legend(loc="lower right")
    ax.grid(alpha=0.3)
    ax = axes[1, 1]
    ax.semilogy(res.t, np.maximum(res.V, 1e-300))
    ax.set_xlim(res.t[0], res.t[-1])
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("V (J)")
    ax.set_title("Lyapunov function (65)-(68), without network terms")
    ax.grid(alpha=0.3, which="both")
    cfg = res.config
    fig.suptitle(f"flexarm: {cfg.controller.kind} controller, {res.diagnostics.get('integrator', cfg.time.integrator)} "
                 f"integrator, dt = {cfg.time.dt:g} s, N1 = {cfg.N1}, N2 = {cfg.N2}")
    return fig if own else [a for ax in axes.flat for a in _artists(ax)]


# ------------------------------------------------------------------------------------- sets

@_either_plant
def paper_figures(res: Results, zoom: Optional[Results] = None) -> Dict[str, object]:
    """The analogues of the paper's Figures 3-8 plus the dashboard, by file stem (of a single link: its
    figures, :func:`flexarm.plants.single_link.figures.figures`): those whose fields the run recorded (all of them
    unless ``time.record`` left some out)."""
    return _drawable(res, {
        "fig3_joint_angles": (("theta",), lambda: joint_angles(res)),
        "fig4_uncertain_function": (("a", "a_hat"), lambda: uncertain_function(res)),
        "fig5_deflection_link1": (("u1",), lambda: deflection_surface(res, 1)),
        "fig6_deflection_link2": (("u2",), lambda: deflection_surface(res, 2)),
        "fig7_joint_torques": (("tau",), lambda: joint_torques(res, zoom)),
        "fig8_tip_forces": (("f",), lambda: tip_forces(res, zoom)),
        "dashboard": (("theta", "a", "a_hat", "tip", "V"), lambda: dashboard(res)),
    })


@_either_plant
def comparison_figures(rbf: Results, boundary: Results, *others: Results) -> Dict[str, object]:
    """The paper's Fig. 9 and the tip-deflection comparison, by file stem (those whose fields every run
    recorded)."""
    runs = [rbf, boundary, *others]
    _check_pair(*runs)  # runs that cannot be compared are refused whatever they recorded
    return _drawable(runs, {
        "fig9_comparison": (("theta", "u1", "u2", "a", "a_hat"), lambda: comparison(*runs)),
        "fig9_tip_deflections": (("tip",), lambda: tip_deflection_comparison(*runs)),
    })


def save_figures(figures: Dict[str, Any], directory: str, prefix: str = "",
                 dpi: int = 110) -> List[str]:
    """Save each figure as ``directory/<prefix><stem>.png``, close it, and return the paths."""
    plt = _plt()
    os.makedirs(directory, exist_ok=True)
    paths = []
    for stem, fig in figures.items():
        path = os.path.join(directory, f"{prefix}{stem}.png")
        fig.savefig(path, dpi=dpi)
        plt.close(fig)
        paths.append(path)
    return paths


__all__ += [name for name in _plant_exports() if name not in __all__]  # (the single link's hub_angle, ...)
