"""Figures of a run: pure functions from :class:`~flexarm.results.Results` to matplotlib figures.

No simulation happens here.  Each function returns a :class:`matplotlib.figure.Figure`; the caller
saves or shows it.  The t = 0 step of the paper's set-point (hundreds of N m for a few ms) would
flatten every input plot, so the input figures have a second panel that starts after it.
"""
from __future__ import annotations

from typing import Dict

import numpy as np

from .results import Results

__all__ = ["joint_angles", "uncertain_function", "deflection_surface", "joint_torques", "tip_forces",
           "dashboard", "paper_figures"]


def _plt():
    import matplotlib.pyplot as plt  # imported on first use: the package itself does not need matplotlib

    return plt


def _angles(ax, res: Results) -> None:
    cfg = res.config
    for i, (lab, col) in enumerate((("θ1", "C0"), ("θ2", "C1"))):
        ax.plot(res.t, res.theta[:, i], color=col, label=lab)
        ax.axhline((cfg.target.theta1d, cfg.target.theta2d)[i], color=col, ls="--", lw=0.8,
                   label=f"{lab}d = {(cfg.target.theta1d, cfg.target.theta2d)[i]:g} rad")
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("joint angle (rad)")
    ax.legend(loc="lower right")
    ax.grid(alpha=0.3)


def joint_angles(res: Results):
    """Joint angles θ1, θ2 with their targets (the paper's Fig. 3)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4), layout="constrained")
    _angles(ax, res)
    ax.set_title("Joint angles")
    return fig


def _a(ax, res: Results) -> None:
    ax.plot(res.t, res.a, color="k", label="a(t), true (17)")
    ax.plot(res.t, res.a_hat, color="C3", ls="--", label="â(t), estimate")
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("a (kg)")
    ax.legend(loc="lower right")
    ax.grid(alpha=0.3)


def uncertain_function(res: Results):
    """The uncertain function a(t) and its estimate â(t) (the paper's Fig. 4)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4), layout="constrained")
    _a(ax, res)
    ax.set_title(f"Uncertain function ({res.config.controller.kind} controller)")
    return fig


def deflection_surface(res: Results, link: int = 1, max_lines: int = 120):
    """Deflection u_link(x, t) as a surface over (x, t) (the paper's Fig. 5 and 6)."""
    plt = _plt()
    x = res.x1 if link == 1 else res.x2
    u = res.u1 if link == 1 else res.u2
    stride = max(1, len(res) // max_lines)
    T, X = np.meshgrid(res.t[::stride], x, indexing="ij")
    fig = plt.figure(figsize=(7, 5), layout="constrained")
    ax = fig.add_subplot(projection="3d")
    ax.plot_surface(X, T, u[::stride], cmap="viridis", linewidth=0, antialiased=True, rcount=200, ccount=60)
    ax.set_xlabel(f"x{link} (m)")
    ax.set_ylabel("time t (s)")
    ax.set_zlabel(f"u{link}(x{link}, t) (m)")
    ax.set_title(f"Deflection of link {link}")
    ax.view_init(elev=25, azim=-60)
    return fig


def _inputs(res: Results, arr: np.ndarray, names, unit: str, title: str, skip: float = 0.01):
    plt = _plt()
    fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(11, 4), layout="constrained",
                                   gridspec_kw={"width_ratios": [1, 2]})
    early = res.t <= max(0.05, 5 * skip)
    late = res.t >= skip
    for i, n in enumerate(names):
        ax0.plot(res.t[early] * 1e3, arr[early, i], label=n, color=f"C{i}")
        ax1.plot(res.t[late], arr[late, i], label=n, color=f"C{i}")
    ax0.set_xlabel("time t (ms)")
    ax0.set_title("first 50 ms (t = 0 step)")
    ax1.set_xlabel("time t (s)")
    ax1.set_title(f"after {skip * 1e3:g} ms")
    for ax in (ax0, ax1):
        ax.set_ylabel(unit)
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right")
    fig.suptitle(title)
    return fig


def joint_torques(res: Results):
    """Joint torques τ1, τ2 (the paper's Fig. 7), with a zoom on the t = 0 step."""
    return _inputs(res, res.tau, ("τ1", "τ2"), "torque (N m)", "Joint torques (31)-(32)")


def tip_forces(res: Results):
    """Tip forces f1, f2 (the paper's Fig. 8), with a zoom on the t = 0 step."""
    return _inputs(res, res.f, ("f1", "f2"), "force (N)", "Tip forces (33)-(34)")


def dashboard(res: Results):
    """One figure with angles, a/â, tip deflections and the Lyapunov function."""
    plt = _plt()
    fig, axes = plt.subplots(2, 2, figsize=(12, 7), layout="constrained")
    _angles(axes[0, 0], res)
    axes[0, 0].set_title("Joint angles")
    _a(axes[0, 1], res)
    axes[0, 1].set_title("Uncertain function")
    ax = axes[1, 0]
    ax.plot(res.t, res.tip[:, 0] * 1e3, label="u1(L1)")
    ax.plot(res.t, res.tip[:, 1] * 1e3, label="u2(L2)")
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("tip deflection (mm)")
    ax.set_title("Tip deflections")
    ax.legend(loc="upper right")
    ax.grid(alpha=0.3)
    ax = axes[1, 1]
    ax.semilogy(res.t, np.maximum(res.V, 1e-300))
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("V (J)")
    ax.set_title("Lyapunov function (65)-(68), without network terms")
    ax.grid(alpha=0.3, which="both")
    cfg = res.config
    fig.suptitle(f"flexarm: {cfg.controller.kind} controller, {res.diagnostics.get('integrator')} integrator, "
                 f"dt = {cfg.time.dt:g} s, N1 = {cfg.N1}, N2 = {cfg.N2}")
    return fig


def paper_figures(res: Results) -> Dict[str, object]:
    """The analogues of the paper's Figures 3-8, by file stem."""
    return {
        "fig3_joint_angles": joint_angles(res),
        "fig4_uncertain_function": uncertain_function(res),
        "fig5_deflection_link1": deflection_surface(res, 1),
        "fig6_deflection_link2": deflection_surface(res, 2),
        "fig7_joint_torques": joint_torques(res),
        "fig8_tip_forces": tip_forces(res),
        "dashboard": dashboard(res),
    }
