"""A robustness study: every built-in law against a tip disturbance, structural damping and a
pick-and-place payload.

Each law (rbf, boundary, adaptive, identifier, pd) runs the paper's nominal case with a sinusoidal
force on the tip of link 2 (3 Hz; 0, 0.25, 0.5, 1 N, which no law sees), with and without
Kelvin-Voigt damping on both links (kv = 0 and 1e-3 s), while the payload changes from 2 kg to 1 kg
at 5 s and to 3 kg at 10 s (plant.mt_schedule).  The runs go through flexarm.sweep, so ``--scheduler`` runs them on a
Dask cluster unchanged.  Writes, into ``--out`` (default flexarm-output/robustness):

* ``robustness.csv`` (+ ``robustness.meta.json``): one row per run, the settling times, the residual
  tip vibration, the peak inputs after the t = 0 step and the final estimate of a(t);
* ``robustness_vibration.png``: residual tip vibration of link 2 against the disturbance's amplitude,
  one line per law (solid undamped, dashed damped);
* ``robustness_payload.png``: a(t) and each law's estimate through the pick-and-place (undamped).

Run::

    python examples/robustness.py                 # 40 runs of 15 s on this machine's cores
    python examples/robustness.py --quick         # 6 s runs, changes at 2 s and 4 s
    python examples/robustness.py --scheduler tcp://HOST:8786
"""
from __future__ import annotations

import argparse
import itertools
import os
import sys
import time

import numpy as np

import flexarm

LAWS = ("rbf", "boundary", "adaptive", "identifier", "pd")
DAMPING = (0.0, 1e-3)
AMPLITUDES = (0.0, 0.25, 0.5, 1.0)   # N, a 3 Hz sine on the tip force of link 2
METRICS = ["settling_time_theta1", "settling_time_theta2", "residual_tip_deflection_1", "residual_tip_deflection_2",
           "peak_tau1_after_0.01s", "peak_tau2_after_0.01s", "peak_f1_after_0.01s", "peak_f2_after_0.01s",
           "final_a", "final_a_hat"]


def base_config(quick: bool) -> flexarm.Config:
    duration, changes = (6.0, [[2.0, 1.0], [4.0, 3.0]]) if quick else (15.0, [[5.0, 1.0], [10.0, 3.0]])
    return flexarm.paper_config().replace(**{"time.duration": duration, "time.record_every": 0.01,
                                             "plant.mt_schedule": changes, "disturbance.f2_kind": "sine",
                                             "disturbance.f2_frequency": 3.0})


def study(base: flexarm.Config, client=None, progress=False) -> "flexarm.SweepTable":
    """The sweep: every law x damping level (kv1 = kv2) x disturbance amplitude, as explicit lists."""
    rows = list(itertools.product(LAWS, DAMPING, AMPLITUDES))
    samples = {"controller.kind": [law for law, _, _ in rows], "plant.kv1": [kv for _, kv, _ in rows],
               "plant.kv2": [kv for _, kv, _ in rows], "disturbance.f2_amplitude": [a for _, _, a in rows]}
    return flexarm.sweep(base, samples=samples, metrics=METRICS, client=client, seed=0, progress=progress)


def figures(table, base: flexarm.Config, out: str) -> list:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = []
    fig, ax = plt.subplots(figsize=(6.5, 4), layout="constrained")
    kinds, kv = table["controller.kind"], table["plant.kv1"]
    for k, law in enumerate(LAWS):
        for damping, ls in zip(DAMPING, ("-", "--")):
            sel = (kinds == law) & (kv == damping)
            amp = table["disturbance.f2_amplitude"][sel]
            ax.semilogy(amp, table["residual_tip_deflection_2"][sel], marker="o", ls=ls, color=f"C{k}",
                        label=law if damping == 0.0 else None)
    ax.set_xlabel("amplitude of the 3 Hz tip force on link 2 (N)")
    ax.set_ylabel("residual |u2(L2)| over the last 1 s (m)")
    ax.set_title("Residual tip vibration (solid: undamped, dashed: kv = 1e-3 s)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize="small")
    paths.append(os.path.join(out, "robustness_vibration.png"))
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)

    runs = flexarm.run_batch([base.replace(**{"controller.kind": law}) for law in LAWS if law != "pd"])  # undisturbed
    fig, ax = plt.subplots(figsize=(6.5, 4), layout="constrained")
    ax.plot(runs[0].t, runs[0].a, "k", lw=2, label="a(t), true")
    for law, res in zip([law for law in LAWS if law != "pd"], runs):
        ax.plot(res.t, res.a_hat, lw=1.2, label=f"â(t), {law}")
    for t, _ in base.plant.mt_schedule:
        ax.axvline(t, color="0.5", ls=":", lw=1)
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("a (kg)")
    ax.set_title("The estimate of a(t) through the payload changes (dotted)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize="small", loc="lower right")
    paths.append(os.path.join(out, "robustness_payload.png"))
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)
    return paths


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="6 s runs, changes at 2 s and 4 s")
    ap.add_argument("--scheduler", default=None, metavar="ADDRESS", help="run the sweep on this Dask scheduler")
    ap.add_argument("--out", default=os.path.join("flexarm-output", "robustness"), metavar="DIR")
    args = ap.parse_args(argv)
    client = None
    if args.scheduler:
        from dask.distributed import Client

        client = Client(args.scheduler)
    base = base_config(args.quick)
    t0 = time.perf_counter()
    table = study(base, client=client, progress=sys.stderr.isatty())
    wall = time.perf_counter() - t0
    if client is not None:
        client.close()
    os.makedirs(args.out, exist_ok=True)
    path = table.to_csv(os.path.join(args.out, "robustness.csv"))
    err = np.abs(table["final_a_hat"] - table["final_a"]) / table["final_a"]
    print(f"{len(table)} runs in {wall:.1f} s ({table.meta['backend']}); wrote {path}")
    print(f"{'law':<11} {'kv (s)':>8} {'d_f2 (N)':>8} {'settle θ2 (s)':>13} {'residual u2(L2) (m)':>20} "
          f"{'â error at the end':>19}")
    for i in range(len(table)):
        print(f"{table['controller.kind'][i]:<11} {table['plant.kv1'][i]:8.0e} {table['disturbance.f2_amplitude'][i]:8.2f} "
              f"{table['settling_time_theta2'][i]:13.3f} {table['residual_tip_deflection_2'][i]:20.3e} {err[i]:19.2%}")
    for p in figures(table, base, args.out):
        print(f"wrote {p}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
