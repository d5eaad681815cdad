"""The paper's adaptive law (31)-(41) as a compiled law: a numba function of plain arrays.

flexarm compiles ``rbf_law`` to a C callback (a numba ``cfunc``) that the core calls without the GIL,
at about the cost of the built-in ``"rbf"`` controller, so that ``run_batch`` and sweeps run it in
parallel threads.  ``make_controller(cfg)`` returns what ``flexarm.Simulator(cfg, controller=...)``
accepts.  It reproduces the built-in law over a whole 15 s run (the test suite checks 1e-10).
Run it (needs ``pip install numba``, or the project's ``numba`` extra)::

    python examples/compiled_rbf.py --duration 15

It prints the largest difference from the built-in law and both wall times.

The law reads the measurement vector ``m`` in the order of ``flexarm.controllers.MEASUREMENTS``;
``x`` is its state (the K weights W), ``p`` its parameters (packed by ``make_controller``); it writes
(τ1, τ2, f1, f2, â) into ``u`` and Ẇ into ``dx``.  Like the paper's law it reads the oracle a(t).
"""
from __future__ import annotations

import argparse
import math
import time

import numba
import numpy as np

import flexarm
from flexarm.controllers import MEASUREMENTS, CompiledController

_I = {name: i for i, name in enumerate(MEASUREMENTS)}
# measurement indices: plain integers, which numba compiles in as constants
THETA2, DTHETA2 = _I["theta2"], _I["dtheta2"]
E1, E2, DE1, DE2, U1E, U2E = _I["e1"], _I["e2"], _I["de1"], _I["de2"], _I["u1E"], _I["u2E"]
Z1, Z2 = _I["z1E_dot"], _I["z2E_dot"]
U1PPL, U2PP0, U2PPL, U2PPP0 = _I["u1ppL"], _I["u2pp0"], _I["u2ppL"], _I["u2ppp0"]
I1, I2, A = _I["I1"], _I["I2"], _I["a"]
# parameter layout: 14 scalars, then the K x 6 centres (row by row), then 1 / (2 sigma_j^2)
K1, K2, K3, K4, K5, K6, ALPHA, BETA, EI1, EI2, L1, L2, JT1, JM2 = range(14)
NSCALAR = 14


@numba.njit
def rbf_law(m, W, p, u, dx):
    """(31)-(34) with â = Wᵀ Φ(e1, e2, ė1, ė2, u1(L1), u2(L2)) (35)-(37) and Ẇ of (41)."""
    K = W.shape[0]
    centers = p[NSCALAR:NSCALAR + 6 * K]
    inv2s2 = p[NSCALAR + 6 * K:NSCALAR + 7 * K]
    a_hat = 0.0
    for j in range(K):                                                   # (35)-(37); Φ_j kept in dx
        r2 = 0.0
        for i, k in enumerate((E1, E2, DE1, DE2, U1E, U2E)):             # network input (40)
            d = m[k] - centers[6 * j + i]
            r2 += d * d
        dx[j] = math.exp(-r2 * inv2s2[j])
        a_hat += W[j] * dx[j]
    rate = p[ALPHA] * (m[A] - a_hat) + p[BETA] * p[K5] * m[Z1] * m[Z1]  # (41), ã = a - â
    for j in range(K):
        dx[j] *= rate
    c2, s2 = math.cos(m[THETA2]), math.sin(m[THETA2])
    f2 = -p[K6] * m[Z2] - p[EI2] / p[L2] * m[U2PPL]                     # (34)
    C = c2 * (p[EI2] * m[U2PPP0] + f2) - s2 * m[DTHETA2] * (p[EI2] * m[I1] + m[I2])   # EI2 b1' + b2'
    f1 = (-p[K5] * a_hat * m[Z1] + C - p[EI1] / p[L1] * m[U1PPL]
          + p[EI2] / p[L2] * m[U2PPL] * c2 - p[EI2] * m[U2PPP0] * c2)    # (33)
    tau1 = -p[K1] * m[E1] - p[K2] * m[DE1] + p[EI2] * m[U2PP0]          # (31)
    J = p[JT1] + p[JM2]
    tau2 = (-p[K3] * m[E2] - p[K4] * m[DE2] - p[JM2] * p[EI1] / J * m[U1PPL]
            - p[JT1] * p[EI2] / J * m[U2PPL] + p[JT1] * p[L1] / J * f1 + p[EI2] * m[U2PP0])   # (32)
    u[0], u[1], u[2], u[3], u[4] = tau1, tau2, f1, f2, a_hat


def make_controller(cfg: flexarm.Config) -> CompiledController:
    """The paper's law with the gains, network and plant constants of ``cfg``, compiled."""
    g, pl = cfg.controller, cfg.plant
    scalars = [g.k1, g.k2, g.k3, g.k4, g.k5, g.k6, g.alpha, g.beta, pl.EI1, pl.EI2, pl.L1, pl.L2, pl.Jt1, pl.Jm2]
    centers = np.asarray(g.centers, dtype=float).ravel()
    inv2s2 = 1.0 / (2.0 * np.asarray(g.sigma, dtype=float) ** 2)
    return CompiledController(rbf_law, state_size=len(g.W0), initial_state=g.W0,
                              params=np.concatenate([scalars, centers, inv2s2]), uses_oracle=True,
                              name="compiled_rbf")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--duration", type=float, default=15.0, help="simulated seconds (default 15)")
    ap.add_argument("--integrator", choices=("trapezoidal", "explicit"), default="trapezoidal")
    args = ap.parse_args(argv)
    dt = 5e-4 if args.integrator == "trapezoidal" else 4e-4
    cfg = flexarm.paper_config().replace(**{"time.duration": args.duration, "time.integrator": args.integrator,
                                            "time.dt": dt, "time.record_every": 10 * dt})
    compiled = make_controller(cfg)
    flexarm.Simulator(cfg, controller=compiled)                     # compiles once (about 0.5 s)
    t0 = time.perf_counter()
    builtin = flexarm.Simulator(cfg).run()
    t1 = time.perf_counter()
    mine = flexarm.Simulator(cfg, controller=compiled).run()
    assert isinstance(mine, flexarm.Results) and isinstance(builtin, flexarm.Results)  # the two-link arm's
    t2 = time.perf_counter()
    diff = max(float(np.max(np.abs(getattr(mine, k) - getattr(builtin, k)))) for k in ("theta", "tip", "a_hat", "W"))
    print(f"{args.duration:g} s, {args.integrator}: largest difference from the built-in 'rbf' {diff:.2e}; "
          f"wall time built-in {t1 - t0:.3f} s, compiled {t2 - t1:.3f} s")
    print(f"final θ = ({mine.theta[-1, 0]:.6f}, {mine.theta[-1, 1]:.6f}) rad, â = {mine.a_hat[-1]:.4f} kg, "
          f"a = {mine.a[-1]:.4f} kg")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
