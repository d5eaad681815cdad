"""Every integrator's step allocates nothing: the C++ benchmark, built here with the core's own flags,
counts heap allocations (malloc and calloc, which Eigen and operator new end up in) over 1000 steps
of each integrator after the first (the set-up: sparsity probe, first Jacobian) and reports them per
step. Built once per session (about a minute on 2 cores)."""
import json
import os
import shutil
import subprocess
import sys
import sysconfig

import pytest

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
    assert {(r["integrator"], r["dx"]) for r in rows} == {(i, dx) for i in ("trapezoidal", "explicit", "adaptive")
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
