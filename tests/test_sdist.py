"""The source distribution ships the sources, and never the outputs the documented commands write."""
import shutil
import subprocess
import tarfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_the_sdist_leaves_out_the_outputs_of_the_documented_commands(tmp_path):
    pytest.importorskip("scikit_build_core")
    from scikit_build_core.build import build_sdist

    files = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True)
    if files.returncode != 0:
        pytest.skip("not a git checkout")
    tree = tmp_path / "tree"
    for name in files.stdout.splitlines():
        if (ROOT / name).is_file():
            (tree / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / name, tree / name)
    outputs = ["flexarm-output/my.npz", "rerun/nominal.npz", "my-controller-output/my_controller.npz",
               "my-comparison/comparison.png", "arm.gif", "run.npz", "run.nc", "run.mat", "build/x.o"]
    for name in outputs:
        (tree / name).parent.mkdir(parents=True, exist_ok=True)
        (tree / name).write_text("output")
    import os

    cwd = os.getcwd()
    try:
        os.chdir(tree)
        archive = build_sdist(str(tmp_path / "dist"))
    finally:
        os.chdir(cwd)
    with tarfile.open(tmp_path / "dist" / archive) as tar:
        names = {n.split("/", 1)[1] for n in tar.getnames() if "/" in n}
    assert not [n for n in outputs if n in names]
    for kept in ("pyproject.toml", "CMakeLists.txt", "cpp/include/flexarm/core/plant.hpp",
                 "python/flexarm/plants/two_link/config.py", "examples/sweep_grid.toml", "docs/fig9_comparison.png"):
        assert kept in names, kept
