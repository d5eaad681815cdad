"""The single flexible link (plant.kind = "single_link", docs/plants.md): the classical energy-based boundary
law against the hub PD alone and against the adaptive law, with the payload doubled mid-run.

The link moves 0.5 rad in 1.5 s (a quintic), a band-limited torque disturbance on the hub keeps exciting
it, and at t = 5 s the payload goes from 0.5 kg to 1 kg.  For each law the script reports the peak and the
RMS tip deflection after the move, the final hub error and, for the adaptive law, how its payload estimate
follows the change; it writes a figure, a Markdown table and every run's results::

    python examples/single_link_study.py                 # 10 s, into single-link-output/
    python examples/single_link_study.py --duration 3 --out my-study
"""
from __future__ import annotations

import argparse
import os
from typing import Dict, List, Optional

import numpy as np

import flexarm
from flexarm.results import SingleLinkResults

LAWS = {"classical": "classical: τ = -kp e - kd ė, F = -ks ẏ(L)",
        "pd": "hub PD alone (F = 0)",
        "adaptive": "adaptive: F = -ka m̂ ẏ(L), m̂ from the tip balance"}


def base_config(duration: float) -> flexarm.Config:
    """The study's configuration: the single link's defaults, the payload doubled at t = 5 s (if the run
    lasts that long), a band-limited noise torque of 0.05 N m (std, 5 Hz) on the hub from t = 0."""
    change = [[5.0, 1.0]] if duration > 5.0 else []
    return flexarm.Config.from_dict({
        "plant": {"kind": "single_link", "mt": 0.5, "mt_schedule": change},
        "disturbance": {"tau": {"kind": "noise", "amplitude": 0.05, "frequency": 5.0, "seed": 7}},
        "time": {"duration": duration, "record_every": 0.005},
    })


def metrics(res: SingleLinkResults) -> Dict[str, float]:
    """Peak |w(L)|, RMS w(L) after the move (t > ramp time + 0.5 s), final hub error, final m̂ and payload."""
    cfg = res.config
    after = res.t > cfg.target.ramp_time + 0.5
    return {"peak |w(L)| (mm)": 1e3 * float(np.max(np.abs(res.tip))),
            "RMS w(L) after the move (mm)": 1e3 * float(np.sqrt(np.mean(res.tip[after] ** 2))) if after.any()
            else float("nan"),
            "final hub error (mrad)": 1e3 * float(res.theta[-1] - cfg.target.theta_d),
            "peak |F| (N)": float(np.max(np.abs(res.f))),
            "final m̂ (kg)": float(res.m_hat[-1]) if cfg.controller.kind == "adaptive" else float("nan"),
            "final payload (kg)": float(res.payload[-1])}


def figure(runs: Dict[str, SingleLinkResults], path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(11, 7), sharex=True, constrained_layout=True)
    colours = {"classical": "tab:blue", "pd": "tab:orange", "adaptive": "tab:green"}
    first = next(iter(runs.values()))
    t_d = first.t
    ramp = first.config.target.ramp_time
    s = np.clip(t_d / ramp, 0.0, 1.0)
    axes[0, 0].plot(t_d, first.config.target.theta_d * s ** 3 * (10 - 15 * s + 6 * s ** 2), "k--", lw=1,
                    label="reference θ_d(t)")
    for law, res in runs.items():
        c = colours[law]
        axes[0, 0].plot(res.t, res.theta, color=c, label=LAWS[law])
        axes[0, 1].plot(res.t, 1e3 * res.tip, color=c, lw=0.9)
        axes[1, 0].plot(res.t, res.f, color=c, lw=0.9)
    axes[1, 1].plot(first.t, first.payload, "k--", lw=1.2, label="true payload m")
    if "adaptive" in runs:
        axes[1, 1].plot(runs["adaptive"].t, runs["adaptive"].m_hat, color=colours["adaptive"], label="estimate m̂")
    axes[0, 0].set(ylabel="hub angle θ (rad)", title="hub angle")
    axes[0, 1].set(ylabel="tip deflection w(L) (mm)", title="tip deflection")
    axes[1, 0].set(ylabel="tip force F (N)", xlabel="t (s)", title="boundary force at the tip")
    axes[1, 1].set(ylabel="payload (kg)", xlabel="t (s)", title="payload and the adaptive law's estimate")
    axes[0, 0].legend(fontsize=8, loc="lower right")
    axes[1, 1].legend(fontsize=8, loc="lower right")
    for ax in axes.flat:
        ax.grid(alpha=0.3)
    fig.suptitle("single flexible link: classical boundary law, hub PD and adaptive law (payload doubled at 5 s)")
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: Optional[List[str]] = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=10.0, help="simulated seconds (default 10)")
    parser.add_argument("--out", default="single-link-output", help="output directory")
    args = parser.parse_args(argv)
    if not args.duration > 0:
        parser.error(f"--duration {args.duration} is not valid: expected seconds > 0")
    os.makedirs(os.path.join(args.out, "runs"), exist_ok=True)
    base = base_config(args.duration)
    runs: Dict[str, SingleLinkResults] = {}
    for law in LAWS:
        res = flexarm.Simulator(base.replace(**{"controller.kind": law})).run()
        assert isinstance(res, SingleLinkResults)
        res.save(os.path.join(args.out, "runs", f"{law}.npz"))
        runs[law] = res
    table = {law: metrics(res) for law, res in runs.items()}
    names = list(next(iter(table.values())))
    lines = ["| metric | " + " | ".join(LAWS[law] for law in runs) + " |",
             "|---|" + "---|" * len(runs)]
    for name in names:
        cells = ["–" if np.isnan(table[law][name]) else f"{table[law][name]:.4g}" for law in runs]
        label = name.replace("|", r"\|")  # a bar inside a Markdown table cell is escaped
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    text = "\n".join(lines)
    with open(os.path.join(args.out, "summary.md"), "w", encoding="utf-8") as fh:
        fh.write(text + "\n")
    base.save(os.path.join(args.out, "config.toml"))
    figure(runs, os.path.join(args.out, "single_link_study.png"))
    print(text)
    print(f"wrote {args.out}/single_link_study.png, summary.md, config.toml and runs/*.npz")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
