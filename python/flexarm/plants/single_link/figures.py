"""Figures of a run of the single link (``plant.kind = "single_link"``): pure functions from
:class:`~flexarm.results.SingleLinkResults` to matplotlib figures, in the style of :mod:`flexarm.viz.plot`
(the plant's figures module, its registry entry's ``figures_module``; ``flexarm.viz.single_link`` is the
same module by its older name).

:mod:`flexarm.viz.plot` (``flexarm.plot``) hands the single link's results to these functions (by the
names of :data:`ANALOGUES`; :data:`INSTEAD` says what to use for a figure the link has no analogue of),
and :mod:`flexarm.viz.animation` its frames (:func:`frames`), so that
``flexarm.plot.paper_figures(res)``, ``dashboard``, ``deflection_surface``, ``comparison`` ... draw either
plant.  Each function draws a figure of its own and returns it, or, given ``ax=`` (single-panel figures)
or ``fig=`` (multi-panel ones: a Figure or SubFigure), draws there and returns the artists it drew.

* :func:`hub_angle` -- θ(t) against the reference θd(t), with the 2 % settling time and the overshoot;
* :func:`tip_deflection` -- w(L, t) over the motion, and |w(L, t)| on a log scale over the whole run;
* :func:`hub_inputs` -- the hub torque τ and the tip force F, with a zoom on the first milliseconds;
* :func:`payload_estimate` -- the adaptive law's m̂(t) against the payload m(t), and the relative error;
* :func:`energy` -- E, V = E + ½ kp e² (log scale) and the power balance Ė = τ θ̇ + F ẏ(L) + P_d − D;
* :func:`deflection_surface` -- w(x, t) as a surface over (t, x);
* :func:`dashboard` -- angle, estimate (adaptive) or inputs, tip deflection, V and E on one page;
* :func:`comparison`, :func:`tip_deflection_comparison` -- 2 to 4 runs of one target on one figure;
* :func:`figures`, :func:`comparison_figures` -- the above by file stem.
"""
from __future__ import annotations

import math
from typing import Any, Dict, List, Optional, Sequence

import numpy as np

from .animation import frames  # noqa: F401  (the plant's frames, which flexarm.viz.animation draws)
from ...viz._common import (_artists, _check_ax, _drawable, _fmt_s, _nice_ceil, _own_figure, _plt, _running_max,
                            _t_max_of, _time_panel)

__all__ = ["hub_angle", "tip_deflection", "hub_inputs", "payload_estimate", "energy", "deflection_surface",
           "dashboard", "comparison", "tip_deflection_comparison", "figures", "comparison_figures",
           "active_time", "reference", "is_single_link", "frames"]

#: The figures :mod:`flexarm.viz.plot` (``flexarm.plot``) offers by their names here, beside its own.
EXPORTS = ("hub_angle", "tip_deflection", "hub_inputs", "payload_estimate", "energy")
#: The names of :mod:`flexarm.viz.plot`'s figures whose analogue here has another name (the others: the same
#: name); None: no analogue (:data:`INSTEAD` says what draws it).
ANALOGUES: Dict[str, Optional[str]] = {"joint_angles": "hub_angle", "uncertain_function": "payload_estimate",
                                       "paper_figures": "figures", "joint_torques": None, "tip_forces": None}
#: What to draw instead of a figure of the two-link arm's the single link has no analogue of.
INSTEAD: Dict[str, str] = {  # (each follows the figure's name in the message)
    "joint_torques": "draws the two-link arm's joint torques τ1, τ2; these results are of the single link: "
                     "flexarm.plot.hub_inputs draws its hub torque τ and tip force F",
    "tip_forces": "draws the two-link arm's tip forces f1, f2; these results are of the single link: "
                  "flexarm.plot.hub_inputs draws its hub torque τ and tip force F",
}

_BAND = 0.02  # the 2 % band of the settling and tracking times (as in flexarm.summary)
_RUN_STYLES = ("-", "--", "-.", (0, (1, 1.5)))
_RUN_COLORS = ("C3", "C2", "C0", "C1")
_LAWS = {"classical": "classical boundary", "pd": "hub PD", "adaptive": "adaptive boundary",
         "none": "no control"}


def is_single_link(res: Any) -> bool:
    """Whether ``res`` is a run of the single link (a :class:`~flexarm.results.SingleLinkResults`)."""
    return getattr(res, "PLANT", "two_link") == "single_link"


def _require(res: Any, name: str, instead: str) -> None:
    if not is_single_link(res):
        raise TypeError(f"{name} draws a run of the single link (plant.kind = 'single_link'); got "
                        f"{type(res).__name__} (the two-link arm: use flexarm.plot.{instead})")
    if res.config is None:
        raise ValueError(f"{name}: these results carry no configuration (the target and the law come from it)")


# ------------------------------------------------------------------------------------- helpers

def _kind(res) -> str:
    return res.diagnostics.get("controller") or res.config.controller.kind


def _label(res) -> str:
    return _LAWS.get(_kind(res), _kind(res))


def active_time(res, fraction: float = 0.01) -> float:
    """A round time that covers the motion: past it, the deflection stays below ``fraction`` of its
    peak (and the hub within 2 % of its target).  Never beyond the end of the run."""
    t = res.t
    kept = res.recorded
    w = res.w if "w" in kept else res.tip[:, None] if "tip" in kept else np.zeros((len(t), 1))  # (time.record)
    amp = np.max(np.abs(w), axis=1) / max(float(np.max(np.abs(w))), 1e-300)
    above = np.flatnonzero(amp > fraction)
    last = above[-1] if above.size else 0
    t_s = _settling(res) if "theta" in kept else math.nan
    if math.isfinite(t_s):
        last = max(last, int(np.searchsorted(t, t_s)))
    if last + 1 >= len(t) or (above.size == 0 and not math.isfinite(t_s)):
        return float(t[-1])
    return float(min(t[-1], _nice_ceil(1.25 * max(t[last], t[min(1, len(t) - 1)]))))


def _t_max(res, t_max: Optional[float]) -> float:
    return _t_max_of(res, t_max, active_time)


def reference(res) -> np.ndarray:
    """The reference θd(t) at the records' times: the set-point ``target.theta_d``, or the quintic
    from 0 to it over ``target.ramp_time`` (as the plant's model, flexarm.plants.single_link.model)."""
    tg = res.config.target
    if tg.profile != "quintic":
        return np.full_like(res.t, tg.theta_d)
    tau = np.clip(res.t / tg.ramp_time, 0.0, 1.0)
    return tg.theta_d * tau ** 3 * (10.0 + tau * (-15.0 + 6.0 * tau))


def _settling(res) -> float:
    from ...analysis.summary import settling_time

    return settling_time(res.t, res.theta, res.config.target.theta_d, _BAND)


# ------------------------------------------------------------------------------------- hub angle

def _angle(ax, runs: Sequence[Any], labels: Sequence[str]) -> None:
    single = len(runs) == 1
    for res, lab, ls, col in zip(runs, labels, _RUN_STYLES, _RUN_COLORS):
        ax.plot(res.t, res.theta, color="C0" if single else col, ls=ls, lw=1.6, label="θ" if single else lab)
    tg = runs[0].config.target
    if tg.profile == "quintic":
        ax.plot(runs[0].t, reference(runs[0]), color="k", ls=":", lw=1.2,
                label=f"θd(t): quintic to {tg.theta_d:g} rad over {tg.ramp_time:g} s")
    else:
        ax.axhline(tg.theta_d, color="k", ls=":", lw=1.2, label=f"θd = {tg.theta_d:g} rad")
    _time_panel(ax, runs, "hub angle θ (rad)")


def hub_angle(res, ax: Any = None):
    """The hub angle θ(t) against its reference θd(t), with the 2 % settling time and the overshoot.

    With ``ax``, drawn there and the artists returned; else a new figure, returned."""
    _require(res, "hub_angle", "joint_angles")
    own = ax is None
    if own:
        fig, ax = _plt().subplots(figsize=(7, 4), layout="constrained")
    _check_ax(ax)
    before = frozenset(id(a) for a in ax.get_children())
    _angle(ax, [res], [_label(res)])
    t_s = _settling(res)
    if math.isfinite(t_s):
        ax.axvline(t_s, color="C0", lw=0.8, alpha=0.6)
    th_d = res.config.target.theta_d
    over = (f", overshoot {max(0.0, (np.max(res.theta * np.sign(th_d)) - abs(th_d)) / abs(th_d)) * 100:.2g} %"
            if th_d != 0 else "")
    ax.set_title(f"Hub angle, {_label(res)} law (2 % settling {_fmt_s(t_s)}{over})")
    return fig if own else _artists(ax, before)


# ------------------------------------------------------------------------------------- tip deflection

def _tip(ax, runs, labels, t_max: float) -> None:
    single = len(runs) == 1
    for res, lab, ls, col in zip(runs, labels, _RUN_STYLES, _RUN_COLORS):
        ax.plot(res.t, res.tip, color="C1" if single else col, ls=ls, lw=1.3,
                label=f"w(L, t), peak {np.max(np.abs(res.tip)):.3g} m" if single else lab)
    ax.axhline(0.0, color="k", lw=0.5)
    ax.set_xlim(runs[0].t[0], t_max)
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("tip deflection w(L, t) (m)")
    ax.legend(loc="lower right", fontsize="small")
    ax.grid(alpha=0.3)


def _tip_log(ax, runs, labels) -> None:
    single = len(runs) == 1
    for res, lab, ls, col in zip(runs, labels, _RUN_STYLES, _RUN_COLORS):
        late = float(np.max(np.abs(res.tip[res.t >= res.t[-1] - 1.0])))
        ax.semilogy(res.t, np.maximum(_running_max(np.abs(res.tip), 0.1, res.t), 1e-12),
                    color="C1" if single else col, ls=ls, lw=1.2,
                    label=("" if single else f"{lab}: ") + f"max over the last 1 s {late:.3g} m")
    ax.set_xlim(runs[0].t[0], runs[0].t[-1])
    ax.set_ylim(1e-8, 1.0)
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("|w(L, t)| (m)")
    ax.legend(loc="upper right", fontsize="small")
    ax.grid(alpha=0.3, which="both")


def tip_deflection(res, fig: Any = None):
    """The tip deflection w(L, t) over the motion (top) and |w(L, t)| over the whole run on a log
    scale (bottom; the maximum over 0.1 s windows), which shows the residual vibration.

    With ``fig`` (a Figure or SubFigure), drawn there and the artists returned."""
    _require(res, "tip_deflection", "tip_deflection_comparison")
    fig, own = _own_figure(fig, figsize=(8, 6))
    ax0, ax1 = fig.subplots(2, 1)
    t_max = active_time(res)
    _tip(ax0, [res], [_label(res)], t_max)
    ax0.set_title(f"first {t_max:g} s", fontsize="medium")
    _tip_log(ax1, [res], [_label(res)])
    ax1.set_title("whole run, log scale (max over 0.1 s windows)", fontsize="medium")
    fig.suptitle(f"Tip deflection, {_label(res)} law (L = {res.config.plant.L:g} m, "
                 f"payload {res.config.plant.mt:g} kg)")
    return fig if own else _artists(ax0) + _artists(ax1)


# ------------------------------------------------------------------------------------- inputs

def hub_inputs(res, zoom: Any = None, fig: Any = None):
    """The hub torque τ (top) and the tip force F (bottom): the first 20 ms (left; from ``zoom``, a run
    of the same configuration recorded at every step, when given) and the motion (right).

    With ``fig`` (a Figure or SubFigure), drawn there and the artists returned."""
    _require(res, "hub_inputs", "joint_torques and flexarm.plot.tip_forces")
    fig, own = _own_figure(fig, figsize=(11, 6))
    axes = fig.subplots(2, 2, gridspec_kw={"width_ratios": [1, 2.2]})
    src = zoom if zoom is not None else res
    z_end = min(float(src.t[-1]), 0.02)
    early = src.t <= z_end + 1e-12
    step = float(np.median(np.diff(src.t))) if len(src.t) > 1 else 0.0
    t_max = active_time(res)
    for row, (name, lab, quantity, unit, col) in enumerate((("tau", "τ", "hub torque", "N m", "C0"),
                                                             ("f", "F", "tip force", "N", "C1"))):
        arr, z_arr = getattr(res, name), getattr(src, name)
        axes[row, 0].plot(src.t[early] * 1e3, z_arr[early], color=col, marker="o", ms=2.5, lw=1.2,
                          label=f"{lab}(0) = {z_arr[0] + 0.0:.4g} {unit}")
        axes[row, 1].plot(res.t, arr, color=col, lw=1.0, label=f"{lab}, max |{lab}| = {np.max(np.abs(arr)):.3g} {unit}")
        axes[row, 1].set_xlim(res.t[0], t_max)
        for ax in axes[row]:
            ax.set_ylabel(f"{quantity} {lab} ({unit})")
            ax.axhline(0.0, color="k", lw=0.5)
            ax.grid(alpha=0.3)
            ax.legend(loc="best", fontsize="small")
    axes[0, 0].set_title(f"first {z_end * 1e3:g} ms, a point every {step * 1e3:g} ms", fontsize="medium")
    axes[0, 1].set_title(f"first {t_max:g} s", fontsize="medium")
    axes[1, 0].set_xlabel("time t (ms)")
    axes[1, 1].set_xlabel("time t (s)")
    fig.suptitle(f"Hub torque and tip force, {_label(res)} law")
    return fig if own else [a for ax in axes.flat for a in _artists(ax)]


# ------------------------------------------------------------------------------------- payload estimate

def _estimate(ax, runs, labels) -> None:
    ax.plot(runs[0].t, runs[0].payload, color="k", lw=2.0, label="m(t), the payload")
    for res, lab, ls, col in zip(runs, labels, ("--",) if len(runs) == 1 else _RUN_STYLES, _RUN_COLORS):
        if _kind(res) == "adaptive":
            ax.plot(res.t, res.m_hat, color=col, ls=ls, lw=1.6, label=f"m̂(t), {lab}")
    _time_panel(ax, runs, "payload (kg)")


def payload_estimate(res, fig: Any = None):
    """The adaptive law's payload estimate m̂(t) against the payload m(t) in effect (top) and the relative
    error |m − m̂| / m on a log scale with the 2 % band (bottom).  Only for ``controller.kind = "adaptive"``.

    With ``fig`` (a Figure or SubFigure), drawn there and the artists returned."""
    _require(res, "payload_estimate", "uncertain_function")
    if _kind(res) != "adaptive":
        raise ValueError(f"payload_estimate: the law of this run is {_kind(res)!r}, which estimates no payload "
                         "(only controller.kind = 'adaptive' has m̂)")
    fig, own = _own_figure(fig, figsize=(7, 5.5))
    ax0, ax1 = fig.subplots(2, 1, sharex=True, gridspec_kw={"height_ratios": [2, 1]})
    _estimate(ax0, [res], [_label(res)])
    ax0.set_xlabel("")
    c = res.config.controller
    ax0.set_title(f"Payload estimate, adaptive law (m̂(0) = {c.m_hat:g} kg, γ = {c.gamma:g}, λ = {c.lam:g} 1/s)")
    from ...analysis.summary import stays_within_after

    rel = np.abs(res.payload - res.m_hat) / np.abs(res.payload) * 100.0
    t_tr = stays_within_after(res.t, rel <= _BAND * 100)
    ax1.semilogy(res.t, np.maximum(rel, 1e-12), color="C3", lw=1.4, label=f"within 2 % from {_fmt_s(t_tr)}")
    if math.isfinite(t_tr):
        ax1.axvline(t_tr, color="C3", lw=0.8, alpha=0.7)
    ax1.axhline(_BAND * 100, color="k", ls=":", lw=1.0, label="2 % band")
    positive = rel[rel > 0]
    low = min(_BAND * 100, float(np.min(positive))) if positive.size else _BAND * 100
    ax1.set_ylim(max(1e-10, 10.0 ** math.floor(math.log10(low))), 200)
    ax1.set_xlabel("time t (s)")
    ax1.set_ylabel("|m − m̂| / m (%)")
    ax1.legend(loc="upper right", fontsize="small")
    ax1.grid(alpha=0.3, which="both")
    fig.supxlabel("m̂ moves only while the tip accelerates; at rest it holds (docs/plants.md).",
                  fontsize="small", color="0.3")
    return fig if own else _artists(ax0) + _artists(ax1)


# ------------------------------------------------------------------------------------- energy

def _positive(y: np.ndarray) -> np.ndarray:
    """``y`` where it is positive, NaN elsewhere (not drawn on a log scale)."""
    return np.where(y > 0, y, np.nan)


def _lyapunov(ax, runs, labels) -> None:
    single = len(runs) == 1
    for res, lab, ls, col in zip(runs, labels, _RUN_STYLES, _RUN_COLORS):
        ax.semilogy(res.t, _positive(res.V), color="C0" if single else col, ls=ls, lw=1.5,
                    label="V = E + ½ kp e²" if single else lab)
    if single:
        res = runs[0]
        ax.semilogy(res.t, _positive(res.E), color="C1", ls="--", lw=1.3, label="E, the energy")
        ax.semilogy(res.t, _positive(res.V - res.E), color="C2", ls=":", lw=1.3, label="½ kp e²")
    ax.set_xlim(runs[0].t[0], runs[0].t[-1])
    top = max(float(np.max(r.V)) for r in runs)
    ax.set_ylim(max(1e-12, top * 1e-10), top * 3 if top > 0 else 1.0)
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("energy (J)")
    ax.legend(loc="upper right", fontsize="small")
    ax.grid(alpha=0.3, which="both")


def energy(res, fig: Any = None):
    """The energy E, the Lyapunov function V = E + ½ kp e² and ½ kp e² on a log scale (top), and the power
    balance Ė = τ θ̇ + F ẏ(L) + P_d − D (bottom): the inputs' power, the disturbances', the damping's and
    dE/dt differentiated from the records.

    With ``fig`` (a Figure or SubFigure), drawn there and the artists returned."""
    _require(res, "energy", "dashboard")
    fig, own = _own_figure(fig, figsize=(8, 6.5))
    ax0, ax1 = fig.subplots(2, 1, sharex=True)
    _lyapunov(ax0, [res], [_label(res)])
    ax0.set_xlabel("")
    rise = float(np.max(np.diff(res.V))) if len(res.t) > 1 else 0.0
    ax0.set_title("V never rises between records" if rise <= 0 else
                  f"largest rise of V between records: {rise:.3g} J", fontsize="medium")
    t_max = active_time(res)
    ax1.plot(res.t, res.tau * res.dtheta + res.f * res.tip_velocity, color="C0", lw=1.3,
             label="τ θ̇ + F ẏ(L), the inputs")
    if np.any(res.disturbance_power):
        ax1.plot(res.t, res.disturbance_power, color="C4", lw=1.1, label="P_d, the disturbances")
    if np.any(res.dissipation):
        ax1.plot(res.t, -res.dissipation, color="C2", lw=1.1, label="−D, the damping")
    if len(res.t) > 2:
        ax1.plot(res.t, np.gradient(res.E, res.t), color="k", ls="--", lw=1.0, label="dE/dt from the records")
    ax1.axhline(0.0, color="k", lw=0.5)
    ax1.set_xlim(res.t[0], t_max)
    ax1.set_xlabel("time t (s)")
    ax1.set_ylabel("power (W)")
    ax1.set_title(f"power balance, first {t_max:g} s", fontsize="medium")
    ax1.legend(loc="lower right", fontsize="small")
    ax1.grid(alpha=0.3)
    fig.suptitle(f"Energy and Lyapunov function, {_label(res)} law (kp = {res.config.controller.kp:g} N m/rad)")
    return fig if own else _artists(ax0) + _artists(ax1)


# ------------------------------------------------------------------------------------- deflection surface

def _surface(ax, res, t_max: float, max_rows: int = 200, zoom: float = 0.95):
    keep = res.t <= t_max + 1e-12
    t, w = res.t[keep], res.w[keep]
    stride = max(1, int(math.ceil(len(t) / max_rows)))
    t, w = t[::stride], w[::stride]
    T, X = np.meshgrid(t, res.x, indexing="ij")
    surf = ax.plot_surface(T, X, w, cmap="viridis", linewidth=0, antialiased=False,
                           rcount=w.shape[0], ccount=w.shape[1], shade=False)
    ax.plot(t, np.full_like(t, res.x[-1]), w[:, -1], color="k", lw=0.9)  # the tip trace w(L, t)
    ax.set_xlabel("time t (s)", labelpad=8)
    ax.set_ylabel("x (m)", labelpad=8)
    ax.set_zlabel("w(x, t) (m)", labelpad=10)
    ax.set_xlim(t[0], t_max)
    ax.set_ylim(res.x[0], res.x[-1])
    ax.view_init(elev=24, azim=-125)
    try:
        ax.set_box_aspect((2.0, 1.25, 1.0), zoom=zoom)
    except TypeError:  # pragma: no cover - matplotlib < 3.6 has no zoom
        ax.set_box_aspect((2.0, 1.25, 1.0))
    return surf


def deflection_surface(res, link: int = 1, t_max: Optional[float] = None, ax: Any = None):
    """The deflection w(x, t) of the link as a surface over (t, x) (``link``: 1, the only one).

    ``t_max`` (s) limits the time axis; by default :func:`active_time` (the title states the bound
    over the rest of the run). With ``ax`` (a 3D axes), drawn there with its colorbar, the artists returned."""
    _require(res, "deflection_surface", "deflection_surface")
    if link != 1:
        raise ValueError(f"link must be 1 for the single link (it has one link), got {link!r}")
    if ax is not None:
        _check_ax(ax)
        if getattr(ax, "name", "") != "3d":
            raise ValueError(f"ax must be a 3D axes (projection='3d'), got a {ax.name!r} axes")
    t_max = _t_max(res, t_max)
    later = res.t > t_max + 1e-12
    rest = (f"\nfirst {t_max:g} s shown; afterwards |w| ≤ {float(np.max(np.abs(res.w[later]))):.3g} m"
            if later.any() else "")
    title = f"Deflection of the link, w(x, t), {_label(res)} law{rest}"
    if ax is None:
        fig = _plt().figure(figsize=(8.6, 5.5))
        ax = fig.add_axes((0.0, 0.0, 0.9, 0.9), projection="3d")
        surf = _surface(ax, res, t_max)
        fig.colorbar(surf, cax=fig.add_axes((0.9, 0.18, 0.018, 0.55)), label="w (m)")
        fig.suptitle(title)
        return fig
    before = frozenset(id(a) for a in ax.get_children())
    surf = _surface(ax, res, t_max)
    bar = ax.figure.colorbar(surf, ax=ax, shrink=0.6, pad=0.1, label="w (m)")
    ax.set_title(title, fontsize="medium")
    return _artists(ax, before) + [bar]


# ------------------------------------------------------------------------------------- dashboard

def _inputs_panel(ax, res, t_max: float) -> None:
    ax.plot(res.t, res.tau, color="C0", lw=1.2, label="hub torque τ (N m)")
    ax.plot(res.t, res.f, color="C1", lw=1.2, label="tip force F (N)")
    ax.axhline(0.0, color="k", lw=0.5)
    ax.set_xlim(res.t[0], t_max)
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("τ (N m), F (N)")
    ax.legend(loc="upper right", fontsize="small")
    ax.grid(alpha=0.3)


def dashboard(res, fig: Any = None):
    """One figure with the hub angle, the payload estimate (adaptive law) or the inputs (other laws),
    the tip deflection and the Lyapunov function with the energy.

    With ``fig`` (a Figure or SubFigure), drawn there and the artists returned."""
    _require(res, "dashboard", "dashboard")
    fig, own = _own_figure(fig, figsize=(12, 7))
    axes = fig.subplots(2, 2)
    t_max = active_time(res)
    _angle(axes[0, 0], [res], [_label(res)])
    axes[0, 0].set_title("Hub angle")
    if _kind(res) == "adaptive":
        _estimate(axes[0, 1], [res], [_label(res)])
        axes[0, 1].set_title("Payload estimate")
    else:
        _inputs_panel(axes[0, 1], res, t_max)
        axes[0, 1].set_title("Inputs")
    _tip(axes[1, 0], [res], [_label(res)], t_max)
    axes[1, 0].set_title("Tip deflection")
    _lyapunov(axes[1, 1], [res], [_label(res)])
    axes[1, 1].set_title("Lyapunov function and energy")
    cfg = res.config
    fig.suptitle(f"flexarm single link: {cfg.controller.kind} law, "
                 f"{res.diagnostics.get('integrator', cfg.time.integrator)} integrator, dt = {cfg.time.dt:g} s, "
                 f"N = {cfg.N}, L = {cfg.plant.L:g} m, payload {cfg.plant.mt:g} kg")
    return fig if own else [a for ax in axes.flat for a in _artists(ax)]


# ------------------------------------------------------------------------------------- comparison

def _check_runs(runs: Sequence[Any], name: str) -> List[str]:
    """The runs' labels: the law, and the plant's parameters where the runs differ."""
    if len(runs) > len(_RUN_STYLES):
        raise ValueError(f"{len(runs)} runs to compare: at most {len(_RUN_STYLES)}")
    for res in runs:
        if not is_single_link(res):
            raise ValueError(f"{name}: the runs to compare must all be of the single link, got a "
                             f"{type(res).__name__}")
        if res.config is None:
            raise ValueError("every result needs its configuration")
    if any(r.config.target != runs[0].config.target for r in runs[1:]):
        raise ValueError("the runs to compare must share the target (target.theta_d, profile, ramp_time)")
    plants = [r.config.plant for r in runs]
    differ = [k for k in type(plants[0]).__dataclass_fields__ if len({repr(getattr(p, k)) for p in plants}) > 1]
    labels = [_label(r) + "".join(f", {k} = {getattr(r.config.plant, k)!r}" for k in differ) for r in runs]
    if len(set(labels)) < len(labels):  # the same law and plant: tell them by their position
        labels = [f"{lab} (run {i + 1})" for i, lab in enumerate(labels)]
    return labels


def comparison(first, second, *others, t_max: Optional[float] = None, fig: Any = None):
    """2 to 4 runs of the single link with one target: (a) hub angle, (b) tip deflection, (c) hub torque,
    (d) tip force, (e) Lyapunov function and, when a run has the adaptive law, (f) the payload estimates.
    One colour and line style per run in every panel; each run labelled by its law (and by the plant's
    parameters where the runs differ).

    With ``fig`` (a Figure or SubFigure), drawn there and the artists returned."""
    runs = [first, second, *others]
    labels = _check_runs(runs, "comparison")
    t_max = _t_max(first, t_max) if t_max is not None else max(active_time(r) for r in runs)
    fig, own = _own_figure(fig, figsize=(13, 10))
    adaptive = any(_kind(r) == "adaptive" for r in runs)
    grid = fig.add_gridspec(3, 2)
    axes = [fig.add_subplot(grid[i // 2, i % 2]) for i in range(4)]
    axes.append(fig.add_subplot(grid[2, 0] if adaptive else grid[2, :]))
    _angle(axes[0], runs, labels)
    axes[0].set_title("(a) hub angle", fontsize="medium")
    _tip(axes[1], runs, labels, t_max)
    axes[1].set_title(f"(b) tip deflection, first {t_max:g} s", fontsize="medium")
    for ax, name, lab, unit, tag in ((axes[2], "tau", "τ", "N m", "(c) hub torque"),
                                     (axes[3], "f", "F", "N", "(d) tip force")):
        for res, rl, ls, col in zip(runs, labels, _RUN_STYLES, _RUN_COLORS):
            arr = getattr(res, name)
            ax.plot(res.t, arr, color=col, ls=ls, lw=1.1, label=f"{rl}: max |{lab}| {np.max(np.abs(arr)):.3g} {unit}")
        ax.axhline(0.0, color="k", lw=0.5)
        ax.set_xlim(first.t[0], t_max)
        ax.set_xlabel("time t (s)")
        ax.set_ylabel(f"{lab} ({unit})")
        ax.set_title(f"{tag} {lab}, first {t_max:g} s", fontsize="medium")
        ax.legend(loc="upper right", fontsize="small")
        ax.grid(alpha=0.3)
    _lyapunov(axes[4], runs, labels)
    axes[4].set_title("(e) Lyapunov function V = E + ½ kp e²", fontsize="medium")
    if adaptive:
        axes.append(fig.add_subplot(grid[2, 1]))
        _estimate(axes[5], runs, labels)
        axes[5].set_title("(f) payload estimates of the adaptive runs", fontsize="medium")
    p = first.config.plant
    fig.suptitle("Single link: " + " vs ".join(labels) + f" (L = {p.L:g} m, EI = {p.EI:g} N m², "
                 f"θd = {first.config.target.theta_d:g} rad)")
    return fig if own else [a for ax in axes for a in _artists(ax)]


def tip_deflection_comparison(first, second, *others, fig: Any = None):
    """The tip deflection w(L, t) of 2 to 4 runs: linear over the motion (left) and |w(L, t)| over the
    whole run on a log scale (right), which shows the residual vibration that the linear scale hides.

    With ``fig`` (a Figure or SubFigure), drawn there and the artists returned."""
    runs = [first, second, *others]
    labels = _check_runs(runs, "tip_deflection_comparison")
    fig, own = _own_figure(fig, figsize=(12, 4.5))
    ax0, ax1 = fig.subplots(1, 2)
    t_max = max(active_time(r) for r in runs)
    _tip(ax0, runs, labels, t_max)
    ax0.set_title(f"first {t_max:g} s", fontsize="medium")
    _tip_log(ax1, runs, labels)
    ax1.set_title("whole run, log scale (max over 0.1 s windows)", fontsize="medium")
    fig.suptitle("Tip deflections: " + " vs ".join(labels))
    return fig if own else _artists(ax0) + _artists(ax1)


# ------------------------------------------------------------------------------------- sets

#: The fields :func:`energy` draws (:func:`figures` leaves it out of a run without them).
_ENERGY_FIELDS = ("V", "E", "tau", "dtheta", "f", "tip_velocity", "disturbance_power", "dissipation")


def figures(res, zoom: Any = None) -> Dict[str, object]:
    """The figures of one run by file stem: hub angle, tip deflection, inputs, the payload estimate (the
    adaptive law only), energy, the deflection surface and the dashboard."""
    _require(res, "figures", "paper_figures")
    makers = {"hub_angle": (("theta",), lambda: hub_angle(res)), "tip_deflection": (("tip",), lambda: tip_deflection(res)),
              "inputs": (("tau", "f"), lambda: hub_inputs(res, zoom))}
    if _kind(res) == "adaptive":
        makers["payload_estimate"] = (("payload", "m_hat"), lambda: payload_estimate(res))
    makers.update({"energy": (_ENERGY_FIELDS, lambda: energy(res)), "deflection_surface": (("w",), lambda: deflection_surface(res)),
                   "dashboard": (("theta", "tip", "V", "E") + (("payload", "m_hat") if _kind(res) == "adaptive" else
                                                                ("tau", "f")), lambda: dashboard(res))})
    return _drawable(res, makers)


def comparison_figures(first, second, *others) -> Dict[str, object]:
    """The comparison of 2 to 4 runs and their tip deflections, by file stem."""
    runs = [first, second, *others]
    _check_runs(runs, "comparison_figures")  # runs that cannot be compared are refused whatever they recorded
    estimate = ("payload", "m_hat") if any(_kind(r) == "adaptive" for r in runs) else ()  # its panel (f)
    return _drawable(runs, {"comparison": (("theta", "tip", "tau", "f", "V") + estimate, lambda: comparison(*runs)),
                            "comparison_tip_deflections": (("tip",), lambda: tip_deflection_comparison(*runs))})
