"""Train at batch speed (docs/envs.md): a linear feedback law for the single flexible link, learned by the
cross-entropy method on the native vector environment, one candidate law per member.

Every iteration draws ``--members`` candidate gain matrices K (2 inputs x 9 measurements), runs one
episode of each at once in flexarm.envs.SingleLinkVectorEnv (the hub's move of the plant's default
target, 2 s, direct mode: the action a = clip(K m / s) replaces the law, s being fixed measurement
scales), and refits the sampling distribution to the best eighth. The learned law is then compared
with the plant's classical law (hub PD and tip-velocity feedback) and with no input, on the
environment's own reward and on what a control engineer reads: the tracking error, the tip
deflection, the peak inputs.

It writes train_vector.png (the learning curve, the hub angle, the tip deflection and the inputs of
the learned and the classical law) and summary.md into the output folder.

    python examples/train_vector.py                    # 25 iterations of 64 candidates: about 10 s
    python examples/train_vector.py --iterations 5 --members 16 --out quick
"""
from __future__ import annotations

import argparse
import os
import time
from typing import Dict, List, Optional

import numpy as np

from flexarm.envs import SingleLinkEnv, SingleLinkVectorEnv

EPISODE = 2.0       # s
ELITE = 1 / 8       # the fraction of candidates the distribution is refitted to


def rollout(env: SingleLinkEnv, K: Optional[np.ndarray], scale: np.ndarray) -> Dict[str, np.ndarray]:
    """One episode of the single environment under the law a = clip(K m / scale) (None: zero
    action), recorded per control period."""
    obs, info = env.reset(seed=0)
    rows: Dict[str, List] = {"t": [info["time"]], "obs": [obs], "inputs": [info["inputs"]], "reward": []}
    done = False
    while not done:
        a = np.zeros(2) if K is None else np.clip(K @ (obs / scale), -1.0, 1.0)
        obs, reward, terminated, truncated, info = env.step(a)
        done = terminated or truncated
        for key, value in (("t", info["time"]), ("obs", obs), ("inputs", info["inputs"]), ("reward", reward)):
            rows[key].append(value)
    return {key: np.array(value) for key, value in rows.items()}


def main(argv: Optional[List[str]] = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", type=int, default=25, help="cross-entropy iterations (default 25)")
    parser.add_argument("--members", type=int, default=64, help="candidates per iteration (default 64)")
    parser.add_argument("--threads", type=int, default=None, help="threads of the vector env (default: the cores)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the candidates' draws")
    parser.add_argument("--out", default="train-vector-output", help="output folder")
    args = parser.parse_args(argv)
    for name in ("iterations", "members"):
        if getattr(args, name) < 1 or (name == "members" and args.members < 8):
            parser.error(f"--{name} = {getattr(args, name)} is out of range: expected >= {8 if name == 'members' else 1}")
    os.makedirs(args.out, exist_ok=True)

    # the measurement scales: the largest |m| the classical law's own move shows (floored, as the tip
    # curvature of the free end, zero, has none)
    classical = rollout(SingleLinkEnv(residual=True, episode_length=EPISODE), None, np.ones(9))
    scale = np.maximum(np.abs(classical["obs"]).max(axis=0), 1e-3)
    zero = rollout(SingleLinkEnv(episode_length=EPISODE), None, scale)

    envs = SingleLinkVectorEnv(args.members, num_threads=args.threads, episode_length=EPISODE,
                               autoreset_mode="Disabled")
    names = envs.observation_names
    rng = np.random.default_rng(args.seed)
    mean, std = np.zeros((2, len(names))), np.ones((2, len(names)))
    n_elite = max(2, int(round(args.members * ELITE)))
    curve = []
    steps, start = 0, time.perf_counter()
    for it in range(args.iterations):
        K = mean + std * rng.standard_normal((args.members, 2, len(names)))
        K[0] = mean                                   # member 0 runs the current mean law
        obs, _ = envs.reset(seed=0)
        returns = np.zeros(args.members)
        alive = np.ones(args.members, dtype=bool)
        for _ in range(envs.max_steps):
            actions = np.clip(np.einsum("nij,nj->ni", K, obs / scale), -1.0, 1.0)
            obs, rewards, terminated, truncated, _ = envs.step(actions)
            returns += np.where(alive, rewards, 0.0)  # a member that failed stays at its penalty
            alive &= ~terminated
            steps += args.members
            if np.all(terminated | truncated):
                break
        elite = np.argsort(returns)[-n_elite:]
        mean, std = K[elite].mean(axis=0), K[elite].std(axis=0) + 0.01
        curve.append((returns[0], returns.max(), np.median(returns)))
        if it % 5 == 0 or it == args.iterations - 1:
            print(f"iteration {it + 1:3d}: return of the mean law {returns[0]:.3e}, best {returns.max():.3e}")
    wall = time.perf_counter() - start
    envs.close()
    print(f"{steps} environment steps in {wall:.1f} s: {steps / wall:,.0f} steps/s "
          f"({args.members} members, {envs.num_threads} threads)")

    learned = rollout(SingleLinkEnv(episode_length=EPISODE), mean, scale)
    e, wL = names.index("e"), names.index("wL")
    rows = []
    for label, run in (("no input", zero), ("classical law", classical), ("learned linear law", learned)):
        rows.append((label, run["reward"].sum(), np.abs(run["obs"][:, e]).max(), np.abs(run["obs"][-1, e]),
                     np.abs(run["obs"][:, wL]).max(), np.abs(run["inputs"][:, 0]).max(), np.abs(run["inputs"][:, 1]).max()))
    table = ["| law | return | max abs e (rad) | final abs e (rad) | max abs w(L) (mm) | max abs tau (N m) | max abs F (N) |",
             "|---|---|---|---|---|---|---|"]
    table += [f"| {r[0]} | {r[1]:.3e} | {r[2]:.4f} | {r[3]:.2e} | {1e3 * r[4]:.2f} | {r[5]:.2f} | {r[6]:.2f} |"
              for r in rows]
    text = "\n".join(table)
    print(text)
    with open(os.path.join(args.out, "summary.md"), "w", encoding="utf-8") as fh:
        fh.write(f"# A linear law for the single link by the cross-entropy method\n\n{args.iterations} iterations "
                 f"of {args.members} candidates, {steps} environment steps in {wall:.1f} s.\n\n{text}\n")

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(11, 7.5), constrained_layout=True)
    c = np.array(curve)
    ax = axes[0, 0]
    x = np.arange(1, len(c) + 1)
    ax.semilogy(x, -c[:, 0], "o-", label="the mean law")
    ax.semilogy(x, -c[:, 1], ".--", label="best candidate")
    ax.semilogy(x, -c[:, 2], ":", color="0.5", label="median candidate")
    ax.axhline(-classical["reward"].sum(), color="C3", label="classical law")
    ax.set(xlabel="iteration", ylabel="cost = −return", title="learning (lower is better)")
    ax.legend(fontsize="small")
    theta = names.index("theta")
    for ax, k, label, unit, factor in ((axes[0, 1], theta, "hub angle θ", "rad", 1.0),
                                       (axes[1, 0], wL, "tip deflection w(L)", "mm", 1e3)):
        for run, name, style in ((classical, "classical law", "C3"), (learned, "learned law", "C0")):
            ax.plot(run["t"], factor * run["obs"][:, k], color=style, label=name)
        ax.set(xlabel="t (s)", ylabel=f"{label} ({unit})", title=label)
        ax.legend(fontsize="small")
    ax = axes[1, 1]
    for run, name, style in ((classical, "classical", "C3"), (learned, "learned", "C0")):
        ax.plot(run["t"], run["inputs"][:, 0], color=style, label=f"τ, {name} (N m)")
        ax.plot(run["t"], run["inputs"][:, 1], color=style, ls="--", label=f"F, {name} (N)")
    ax.set(xlabel="t (s)", ylabel="input", title="inputs")
    ax.legend(fontsize="small", ncol=2)
    fig.suptitle(f"single flexible link: a linear law learned on {args.members} members at once "
                 f"({steps / wall:,.0f} env-steps/s)")
    path = os.path.join(args.out, "train_vector.png")
    fig.savefig(path, dpi=110)
    print(f"wrote {path} and {os.path.join(args.out, 'summary.md')}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
