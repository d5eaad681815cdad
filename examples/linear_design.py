"""Design on the linear model, verify on the PDE (docs/linear.md): an LQG controller for the paper's arm
designed in python-control on a modal reduction of flexarm's linear model, run back in flexarm's nonlinear
simulation against the paper's law.

1. linearise the arm at its target (flexarm.analysis.linearize), open loop, the tip forces' collocated
   damping f1 = -k5 ż1E, f2 = -k6 ż2E closed first (it damps every beam mode: what a reduced design leaves
   out cannot then go unstable);
2. reduce it to the modes below 400 rad/s (the joints' and the first flexible modes: 14 states of 50) by
   the spectral projector of its real Schur form, and compare the Bode plots from τ1 to the tip of link 2;
3. LQR on the reduced state (joint errors and tip deflections weighted), a Kalman filter on the joint
   angles, rates, tip deflections and tip velocities (control.lqr, control.lqe): the compensator;
4. back into flexarm as controller.kind = "linear" (flexarm.control.linear_law), the observer started at
   the arm's known initial deviation; the nonlinear run against the paper's law (rbf).

It writes linear_design.png, summary.md, the whole configuration with the law (lqg.toml, for flexarm run),
the law alone (lqg_law.npz, for flexarm.control.linear_law) and both runs (runs/lqg.npz, runs/paper.npz).

    python examples/linear_design.py                  # 6 s, into linear-design-output/
    python examples/linear_design.py --duration 2 --out my-design
"""
from __future__ import annotations

import argparse
import os
from typing import Any, Dict, List, Optional, Tuple

import numpy as np

import flexarm
from flexarm.analysis import LinearModel, linearize
from flexarm.control import linear_law, save_linear_law

MEASURED = ["theta1", "theta2", "dtheta1", "dtheta2", "u1E", "u2E", "z1E_dot", "z2E_dot"]
INPUTS = ["tau1", "tau2", "f1", "f2"]
CUTOFF = 400.0  # rad/s: the modes the design keeps


def plant_model(cfg: flexarm.Config) -> Tuple[LinearModel, np.ndarray]:
    """The arm at its target, open loop with the collocated tip damping closed (the integral states I1,
    I2, which nothing feeds back, left out); and that damping's gain (inputs x measurements)."""
    m = linearize(cfg, outputs=MEASURED, disturbances=False).remove_states(["I1", "I2"])
    tip = np.zeros((len(INPUTS), len(MEASURED)))
    tip[INPUTS.index("f1"), MEASURED.index("z1E_dot")] = -cfg.controller.k5
    tip[INPUTS.index("f2"), MEASURED.index("z2E_dot")] = -cfg.controller.k6
    damped = LinearModel(**{**m.__dict__, "A": m.A + m.B @ tip @ m.C, "info": dict(m.info)})
    return damped, tip


def reduce(m: LinearModel, cutoff: float = CUTOFF) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(Ar, Br, Cr, P): the modes of A with |λ| < cutoff, by the spectral projector of an ordered real
    Schur form A = Z T Zᵀ (T11 X - X T22 = -T12 decouples the kept block); P maps a full state deviation
    to the reduced coordinates."""
    import scipy.linalg as sl

    T, Z, k = sl.schur(m.A, output="real", sort=lambda re, im: np.hypot(re, im) < cutoff)
    X = sl.solve_sylvester(T[:k, :k], -T[k:, k:], -T[:k, k:])
    P = Z[:, :k].T - X @ Z[:, k:].T
    return T[:k, :k], P @ m.B, m.C @ Z[:, :k], P


def design(cfg: flexarm.Config) -> Tuple[Dict[str, Any], Dict[str, Any]]:
    """The LQG compensator as the linear law's configuration changes, and what the design produced."""
    import control

    m, tip = plant_model(cfg)
    Ar, Br, Cr, P = reduce(m)
    k = Ar.shape[0]
    rows = [MEASURED.index(n) for n in ("theta1", "theta2", "u1E", "u2E", "dtheta1", "dtheta2")]
    Cq = Cr[rows]
    Q = Cq.T @ np.diag([400.0, 400.0, 4e4, 4e4, 1.0, 1.0]) @ Cq
    Q = 0.5 * (Q + Q.T) + 1e-8 * np.eye(k)
    K, _, poles = control.lqr(Ar, Br, Q, np.eye(len(INPUTS)))
    L, _, _ = control.lqe(Ar, np.eye(k), Cr, np.eye(k), 1e-4 * np.eye(len(MEASURED)))
    compensator = control.ss(Ar - Br @ K - L @ Cr, L, -K, tip, inputs=MEASURED, outputs=INPUTS,
                             name="lqg")
    start = np.zeros(m.A.shape[0])  # the arm starts at rest at 0: its deviation from the target
    start[m.states.index("theta1")] = -cfg.target.theta1d
    start[m.states.index("theta2")] = -cfg.target.theta2d
    law = linear_law(compensator, at=m, x0=P @ start)
    return law, {"model": m, "reduced": (Ar, Br, Cr), "K": K, "L": L, "design_poles": poles, "states": k}


def metrics(res: Any) -> Dict[str, float]:
    target = np.array([res.config.target.theta1d, res.config.target.theta2d])
    after = res.t > 2.0
    return {"peak |u1(L1)| (mm)": 1e3 * float(np.max(np.abs(res.tip[:, 0]))),
            "peak |u2(L2)| (mm)": 1e3 * float(np.max(np.abs(res.tip[:, 1]))),
            "peak |u2(L2)| after 2 s (mm)": 1e3 * float(np.max(np.abs(res.tip[after, 1]))) if after.any()
            else float("nan"),
            "final |θ - θd| (mrad)": 1e3 * float(np.max(np.abs(res.theta[-1] - target))),
            "peak |τ1| (N m)": float(np.max(np.abs(res.tau[:, 0]))),
            "peak |τ2| (N m)": float(np.max(np.abs(res.tau[:, 1]))),
            "peak |f1|, |f2| (N)": float(np.max(np.abs(res.f)))}


def figure(m: LinearModel, reduced: Tuple[np.ndarray, ...], runs: Dict[str, Any], path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from flexarm import plot

    fig = plt.figure(figsize=(12, 8), layout="constrained")
    panels: Any = fig.subfigures(1, 2, width_ratios=(1, 1.15))
    left, right = panels[0], panels[1]
    w = np.logspace(-1, 3.5, 600)
    plot.bode(m, "tau1", "u2E", omega=w, fig=left)
    Ar, Br, Cr = reduced
    i, o = INPUTS.index("tau1"), MEASURED.index("u2E")
    Hr = np.array([Cr[o] @ np.linalg.solve(1j * wk * np.eye(Ar.shape[0]) - Ar, Br[:, i]) for wk in w])
    ax_m, ax_p = left.axes
    ax_m.loglog(w, np.abs(Hr), "--", color="tab:red", lw=1.2, label=f"reduced ({Ar.shape[0]} states)")
    ax_p.semilogx(w, np.degrees(np.unwrap(np.angle(Hr))), "--", color="tab:red", lw=1.2)
    ax_m.lines[0].set_label(f"full ({m.A.shape[0]} states)")
    ax_m.legend(fontsize=8, loc="lower left")
    ax_m.set_title("τ1 → u2(L2), tip damping closed", fontsize=10)
    axes = right.subplots(3, 1, sharex=True)
    styles = {"lqg": ("tab:blue", "-"), "paper": ("tab:orange", "--")}
    labels = {"lqg": "LQG (designed on the linear model)", "paper": "the paper's law (rbf)"}
    for name, res in runs.items():
        c, ls = styles[name]
        axes[0].plot(res.t, res.theta[:, 0], color=c, ls=ls, label=f"{labels[name]}: θ1")
        axes[0].plot(res.t, res.theta[:, 1], color=c, ls=ls, alpha=0.6, label="θ2")
        axes[1].plot(res.t, 1e3 * res.tip[:, 1], color=c, ls=ls, lw=0.9, label=labels[name])
        axes[2].plot(res.t, res.f[:, 1], color=c, ls=ls, lw=0.9)
    axes[0].set(ylabel="joint angles (rad)", title="nonlinear runs: the arm from rest to its targets")
    axes[1].set(ylabel="u2(L2) (mm)")
    axes[2].set(ylabel="tip force f2 (N)", xlabel="t (s)")
    axes[0].legend(fontsize=7, ncol=2, loc="lower right")
    axes[1].legend(fontsize=8, loc="upper right")
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: Optional[List[str]] = None) -> Dict[str, Dict[str, float]]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=6.0, help="simulated time (s), default 6")
    parser.add_argument("--out", default="linear-design-output", help="output folder")
    args = parser.parse_args(argv)
    cfg = flexarm.paper_config().replace(**{"time.duration": args.duration})
    law, info = design(cfg)
    lqg = cfg.replace(**law)
    os.makedirs(args.out, exist_ok=True)
    with open(os.path.join(args.out, "lqg.toml"), "w", encoding="utf-8") as f:
        f.write(lqg.to_toml())          # the whole configuration, the law's matrices in its [linear] section
    save_linear_law(os.path.join(args.out, "lqg_law.npz"), law)
    closed = linearize(lqg, law="linear", disturbances=False).remove_states(["I1", "I2"])
    print(f"reduced model: {info['states']} of {info['model'].A.shape[0]} states; full linear loop: largest "
          f"Re λ = {np.max(closed.poles().real):.3g} 1/s")
    runs = {"lqg": flexarm.Simulator(lqg).run(), "paper": flexarm.Simulator(cfg).run()}
    table = {name: metrics(res) for name, res in runs.items()}
    rows = ["| metric | LQG | paper's law (rbf) |", "|---|---|---|"]
    rows += [f"| {k} | {table['lqg'][k]:.4g} | {table['paper'][k]:.4g} |" for k in table["lqg"]]
    text = "\n".join(rows)
    print(text)
    with open(os.path.join(args.out, "summary.md"), "w", encoding="utf-8") as f:
        f.write(text + "\n")
    figure(info["model"], info["reduced"], runs, os.path.join(args.out, "linear_design.png"))
    os.makedirs(os.path.join(args.out, "runs"), exist_ok=True)
    for name, res in runs.items():
        res.save(os.path.join(args.out, "runs", f"{name}.npz"))
    return table


if __name__ == "__main__":
    main()
