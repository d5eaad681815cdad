"""Every integrator's step allocates nothing: the C++ benchmark, built here with the core's own flags,
counts heap allocations (malloc and calloc, which Eigen and operator new end up in) over 1000 steps
of each integrator after the first (the set-up: sparsity probe, first Jacobian) and reports them per
step. Built once per session (about a minute on 2 cores)."""
import json
import math
import os
import shutil
import subprocess
import sys
import sysconfig

import pytest

from flexarm.config_sections import INTEGRATORS

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.fixture(scope="session")
def bench(tmp_path_factory):
    if not os.path.exists(os.path.join(ROOT, "CMakeLists.txt")):
        pytest.fail("the allocation test builds bench/bench.cpp from the source tree; run it from a clone")
    cmake = shutil.which("cmake")
    assert cmake, "cmake is needed (pip install 'flexarm[test]' installs it)"
    build = tmp_path_factory.mktemp("bench-build")
    prefix = os.path.join(sysconfig.get_paths()["purelib"], "cmeel.prefix")
    cmd = [cmake, "-S", ROOT, "-B", str(build), "-DFLEXARM_PYTHON=OFF", "-DFLEXARM_BENCH=ON",
           "-DCMAKE_BUILD_TYPE=Release", f"-DCMAKE_PREFIX_PATH={prefix}", f"-DPython_EXECUTABLE={sys.executable}"]
    if shutil.which("ninja"):
        cmd += ["-G", "Ninja"]
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    proc = subprocess.run([cmake, "--build", str(build), "-j2", "--target", "flexarm_bench"],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return os.path.join(str(build), "flexarm_bench")


def test_no_integrator_allocates_per_step(bench):
    # 0.5 s at dt = 5e-4 s: 1000 steps (the explicit scheme at 0.9 x its limit: more); two grids
    proc = subprocess.run([bench, "--json", "--integrator", "all", "--solver", "bordered", "--dx", "0.06,0.015",
                           "--duration", "0.5", "--repeats", "1"], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    rows = [json.loads(line) for line in proc.stdout.splitlines() if line.startswith("{")]
    assert {(r["integrator"], r["dx"]) for r in rows} == {(i, dx) for i in INTEGRATORS
                                                         for dx in (0.06, 0.015)}
    for r in rows:
        assert r["allocations_per_step"] == 0.0, r


def test_the_count_sees_an_allocation(bench):
    """The counter itself works: the sparse LU, which allocates in its solves, is counted."""
    proc = subprocess.run([bench, "--json", "--integrator", "trapezoidal", "--solver", "sparselu", "--dx", "0.06",
                           "--duration", "0.05", "--repeats", "1"], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    (row,) = [json.loads(line) for line in proc.stdout.splitlines() if line.startswith("{")]
    assert row["allocations_per_step"] > 1.0


def test_the_reference_kernel_is_the_core_explicit_path(bench):
    """bench/kernel.cpp, the flat reference kernel the explicit path is timed against, computes the same
    closed loop: its records of theta and the tips equal the core's (Simulator.run of the nominal case at
    dt = 4e-4 s, every 10 steps) to round-off over 2 s, on two grids (in the portable build they agree to
    the last bit, the kernel writing the core's arithmetic out in the same order; -march=native lets
    the compiler contract multiply-adds differently in the two, about 1e-15). A kernel that drifted
    from the model would make the speed ratio meaningless."""
    proc = subprocess.run([bench, "--reference-kernel", "--json", "--duration", "2", "--repeats", "1",
                           "--dx", "0.06,0.03"], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    rows = [json.loads(line) for line in proc.stdout.splitlines() if line.startswith("{")]
    assert [r["dx"] for r in rows] == [0.06, 0.03]
    assert rows[0]["dt"] == 4e-4  # the finer grid runs at 0.9 x its stability limit
    for r in rows:
        assert r["steps"] == math.ceil(2.0 / r["dt"] - 1e-9)
        assert r["max_diff"] <= 1e-12, r  # rad and m; the deflections are about 1e-3 m


def test_the_benchmark_refuses_a_bad_duration(bench):
    proc = subprocess.run([bench, "--reference-kernel", "--duration", "-1"], capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 2 and "--duration -1 is not valid" in proc.stderr


# The vector environment's batch call, binding included: a malloc counter preloaded into a child Python.
_COUNTER = r"""
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stddef.h>
static void* (*real_malloc)(size_t);
static void* (*real_calloc)(size_t, size_t);
static void* (*real_realloc)(void*, size_t);
static volatile long counting, count;
static char early[65536];
static size_t used;
void counter_start(void) { count = 0; counting = 1; }
long counter_stop(void) { counting = 0; return count; }
void* malloc(size_t n) {
  if (!real_malloc) real_malloc = (void* (*)(size_t))dlsym(RTLD_NEXT, "malloc");
  if (counting) __atomic_add_fetch(&count, 1, __ATOMIC_RELAXED);
  return real_malloc(n);
}
void* calloc(size_t a, size_t b) {
  if (!real_calloc) {  /* dlsym itself may call calloc */
    static int inside;
    if (inside) { void* p = early + used; used += (a * b + 15) & ~(size_t)15; return p; }
    inside = 1; real_calloc = (void* (*)(size_t, size_t))dlsym(RTLD_NEXT, "calloc"); inside = 0;
  }
  if (counting) __atomic_add_fetch(&count, 1, __ATOMIC_RELAXED);
  return real_calloc(a, b);
}
void* realloc(void* p, size_t n) {
  if (!real_realloc) real_realloc = (void* (*)(void*, size_t))dlsym(RTLD_NEXT, "realloc");
  if (counting) __atomic_add_fetch(&count, 1, __ATOMIC_RELAXED);
  return real_realloc(p, n);
}
"""

_CHILD = r"""
import ctypes, json, sys
import numpy as np
import flexarm.envs as fe
lib = ctypes.CDLL(None)
lib.counter_stop.restype = ctypes.c_long
def per_call(fn, k=300):
    fn()
    lib.counter_start()
    for _ in range(k):
        fn()
    return lib.counter_stop() / k
out = {"empty": per_call(lambda: np.empty(4096))}
for plant in ("two_link", "single_link"):
    for n, threads in ((1, 1), (8, 2), (64, 2)):
        cls = fe.FlexArmVectorEnv if plant == "two_link" else fe.SingleLinkVectorEnv
        env = cls(n, num_threads=threads, copy=False, episode_length=1000.0)
        env.reset(seed=0)
        batch, actions, skip = env._batch, np.zeros(env.action_space.shape), np.zeros(n, bool)
        out[f"{plant} {n} {threads}"] = [per_call(lambda: batch.step(actions, None)),
                                         per_call(lambda: batch.step(actions, skip))]
        env.close()
print(json.dumps(out))
"""


def test_the_batch_step_allocates_nothing(tmp_path):
    """EnvBatch.step, the vector environments' one call per control period, binding included: no heap
    allocation per call for 1, 8 and 64 members on 1 and 2 threads, with and without a skip mask (the
    members' steps, the pool's hand-out, the arrays borrowed from the caller)."""
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None or not sys.platform.startswith("linux"):
        pytest.skip("needs a C compiler and LD_PRELOAD (Linux)")
    src, lib = tmp_path / "counter.c", tmp_path / "counter.so"
    src.write_text(_COUNTER)
    subprocess.run([cc, "-O2", "-shared", "-fPIC", str(src), "-o", str(lib), "-ldl"], check=True,
                   capture_output=True, text=True)
    env = dict(os.environ, LD_PRELOAD=str(lib), OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
    proc = subprocess.run([sys.executable, "-c", _CHILD], capture_output=True, text=True, timeout=300, env=env)
    assert proc.returncode == 0, proc.stderr[-3000:]
    counts = json.loads(proc.stdout.splitlines()[-1])
    assert counts.pop("empty") >= 1.0  # the counter sees an allocation
    for key, (bare, masked) in counts.items():
        assert bare == 0.0 and masked == 0.0, (key, bare, masked)
