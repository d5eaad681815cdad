"""Throughput of the environments: the native vector environment (flexarm.envs.FlexArmVectorEnv) for
N members at 1 and 2 threads, side by side with Gymnasium's own sync and async vector environments over
the single environment, and the single environment's step against its simulator work.

    python bench/vector_env.py                 # the table of bench/RESULTS.md, a few minutes
    python bench/vector_env.py --quick         # shorter measurements
    python bench/vector_env.py --json out.json

Every configuration steps the two-link arm in direct mode at the default control period (5 ms, 10
plant steps of the paper's dt = 5e-4 s) and episode (5 s, autoreset), with uniform random actions of
amplitude 0.1 (5 N m, 2 N).  A figure is the best of ``--repeats`` measurements of ``--seconds`` each,
taken in rounds that interleave the configurations: the shared machine this was measured on runs
at one of two speeds, a factor of two apart, in spells of seconds, and short interleaved measurements
give every configuration its turns at the fast one.  "physics" is the time the members spent in their plant steps (holding the action and stepping,
measured inside the core by ``EnvBatch.physics_seconds``); "overhead" is everything else of a step
(the batch call, the threads, the observation, reward and info), relative to the physics.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from typing import Any, Callable, Dict, List

import numpy as np

import gymnasium
import flexarm.envs as fe

AMPLITUDE = 0.1


class Case:
    """One configuration: make() builds it, step() runs one batched step of random actions."""

    def __init__(self, name: str, members: int, make: Callable[[], Any], native: bool) -> None:
        self.name, self.members, self.native = name, members, native
        self.env = make()
        self.env.reset(seed=0)
        rng = np.random.default_rng(0)
        shape = self.env.action_space.shape
        self.actions = rng.uniform(-AMPLITUDE, AMPLITUDE, (64,) + tuple(shape))
        self.k = 0
        self.best: Dict[str, float] = {}

    def step(self) -> None:
        out = self.env.step(self.actions[self.k % 64])
        self.k += 1
        if self.members == 0 and (out[2] or out[3]):  # the single environment resets by hand
            self.env.reset()

    def physics(self) -> float:
        env = self.env.unwrapped if hasattr(self.env, "unwrapped") else self.env
        return env._batch.physics_seconds() if self.native else float("nan")

    def measure(self, seconds: float) -> None:
        for _ in range(20):  # warm up
            self.step()
        p0, k0, t0 = self.physics(), self.k, time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            self.step()
        wall = time.perf_counter() - t0
        calls = self.k - k0
        width = max(self.members, 1)
        record = {"steps_per_s": calls * width / wall, "call_us": wall / calls * 1e6,
                  "physics_us_per_member_step": (self.physics() - p0) / (calls * width) * 1e6}
        if record["steps_per_s"] > self.best.get("steps_per_s", 0.0):
            self.best = record


def _loop(seconds: float, queue: Any) -> None:
    """A pure-Python loop, timed (ms per pass): the machine's speed, without flexarm."""
    times = []
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        t = time.perf_counter()
        s = 0
        for i in range(100_000):
            s += i * i
        times.append((time.perf_counter() - t) * 1e3)
    queue.put(sorted(times)[len(times) // 2])


def two_core_probe(seconds: float = 2.0) -> Dict[str, float]:
    """The median pass of a pure loop in one process alone, and in each of two processes at once: how
    much the machine slows one core down when both run (1.0: independent cores)."""
    import multiprocessing as mp

    ctx = mp.get_context("spawn")
    out: Dict[str, float] = {}
    for k in (1, 2):
        q = ctx.Queue()
        procs = [ctx.Process(target=_loop, args=(seconds, q)) for _ in range(k)]
        for p in procs:
            p.start()
        medians = [q.get() for _ in procs]
        for p in procs:
            p.join()
        out[f"{k}_process_ms"] = max(medians)
    out["slowdown"] = out["2_process_ms"] / out["1_process_ms"]
    return out


def cases(members: List[int], threads: List[int]) -> List[Case]:
    out: List[Case] = []
    out.append(Case("single FlexArmEnv", 0, lambda: fe.FlexArmEnv(), native=True))
    for n in members:
        for t in threads:
            out.append(Case(f"native N={n} threads={t}", n, lambda n=n, t=t: fe.FlexArmVectorEnv(n, num_threads=t),
                            native=True))
    for mode in ("sync", "async"):
        for n in (2,):
            out.append(Case(f"gymnasium {mode} N={n}", n, lambda n=n, mode=mode: gymnasium.make_vec(
                fe.ENV_ID, num_envs=n, vectorization_mode=mode), native=False))
    return out


def main(argv: List[str] = sys.argv[1:]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="0.2 s measurements, 3 rounds")
    parser.add_argument("--seconds", type=float, default=0.25, help="length of one measurement (s)")
    parser.add_argument("--repeats", type=int, default=16, help="rounds over every configuration")
    parser.add_argument("--members", type=int, nargs="+", default=[1, 8, 64, 256])
    parser.add_argument("--json", help="write the figures to this file")
    args = parser.parse_args(argv)
    if args.quick:
        args.seconds, args.repeats = 0.2, 3
    threads = [1, 2]
    runs = cases(args.members, threads)
    for r in range(args.repeats):
        for case in runs:
            case.measure(args.seconds)
        print(f"round {r + 1}/{args.repeats} done", file=sys.stderr)
    base = {c.name: c for c in runs}
    async2 = base["gymnasium async N=2"].best["steps_per_s"]
    print(f"cores available: {fe.default_threads()}; amplitude {AMPLITUDE}; best of {args.repeats} x {args.seconds:g} s\n")
    print("| configuration | env-steps/s | × gymnasium async N=2 | µs per call | physics µs per member step | overhead |")
    print("|---|---|---|---|---|---|")
    results: Dict[str, Any] = {}
    for c in runs:
        b = c.best
        n = max(c.members, 1)
        t = 1
        if "threads=" in c.name:
            t = int(c.name.rsplit("=", 1)[1])
        phys = b["physics_us_per_member_step"]
        # the wall time of a call against the physics it contains, shared by the threads
        overhead = b["call_us"] / (phys * n / min(t, n)) - 1.0 if np.isfinite(phys) else float("nan")
        results[c.name] = dict(b, overhead=overhead)
        ov = "" if not np.isfinite(overhead) else f"{100 * overhead:.1f} %"
        ph = "" if not np.isfinite(phys) else f"{phys:.1f}"
        print(f"| {c.name} | {b['steps_per_s']:,.0f} | {b['steps_per_s'] / async2:.1f} | {b['call_us']:.1f} | {ph} | {ov} |")
    print("\n| N | 2 threads / 1 thread | physics µs per member step, 1 / 2 threads | the same, physics-normalised |")
    print("|---|---|---|---|")
    for n in args.members:
        one, two = results[f"native N={n} threads=1"], results[f"native N={n} threads=2"]
        p1, p2 = one["physics_us_per_member_step"], two["physics_us_per_member_step"]
        speedup = two["steps_per_s"] / one["steps_per_s"]
        print(f"| {n} | {speedup:.2f}x | {p1:.1f} / {p2:.1f} | {speedup * p2 / p1:.2f}x |")
    probe = two_core_probe()
    results["two_core_probe"] = probe
    print(f"\ntwo-core probe (a pure-Python loop, no flexarm): {probe['1_process_ms']:.1f} ms per pass alone, "
          f"{probe['2_process_ms']:.1f} ms in each of two processes at once ({probe['slowdown']:.2f}x)")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump({"cores": fe.default_threads(), "results": results}, fh, indent=2)
    for c in runs:
        c.env.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
