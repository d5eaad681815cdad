"""The README's Python snippets run verbatim (in a scratch directory), and its printed summary is
what `flexarm nominal` prints."""
import os
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _blocks(kind):
    with open(os.path.join(ROOT, "README.md"), encoding="utf-8") as fh:
        text = fh.read()
    return [b.split("\n", 1)[1] for b in text.split("```")[1::2] if b.startswith(kind + "\n")]


@pytest.mark.parametrize("index", range(len(_blocks("python"))))
def test_each_python_snippet_of_the_readme_runs(index, tmp_path):
    pytest.importorskip("xarray")
    code = _blocks("python")[index]
    env = dict(os.environ, MPLBACKEND="Agg")
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]


def test_the_readme_summary_is_the_printed_one(tmp_path):
    """The block after "For the nominal case the printed summary reads" is `flexarm nominal`'s output."""
    with open(os.path.join(ROOT, "README.md"), encoding="utf-8") as fh:
        text = fh.read()
    shown = text.split("For the nominal case the printed summary reads:", 1)[1].split("```")[1]
    shown = shown.split("\n", 1)[1].strip()
    proc = subprocess.run([sys.executable, "-m", "flexarm", "nominal", "--no-plots", "--quiet", "--out", "out"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    printed = proc.stdout.strip().splitlines()
    for line in shown.splitlines():
        if line.strip().startswith("wall time") or "wall" in line:
            continue
        assert line.rstrip() in [p.rstrip() for p in printed], line


def test_the_code_passes_ruff():
    """The lint configuration of pyproject.toml ([tool.ruff]) holds for the package, the examples, the
    tests and the benchmarks."""
    import shutil

    ruff = shutil.which("ruff") or os.path.join(os.path.dirname(sys.executable), "ruff")
    if not os.path.exists(ruff):
        pytest.skip("ruff is not installed (it is in the test extra)")
    proc = subprocess.run([ruff, "check", "python", "examples", "tests", "bench"], cwd=ROOT, capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_the_package_and_the_examples_pass_mypy(tmp_path):
    """[tool.mypy] of pyproject.toml: python/flexarm (with the core's stub) and examples/."""
    pytest.importorskip("mypy")
    proc = subprocess.run([sys.executable, "-m", "mypy", "--cache-dir", str(tmp_path / "cache")], cwd=ROOT,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-2000:]


USER_SCRIPT = '''"""A user's script, typed: what mypy --strict accepts."""
import numpy as np

import flexarm
from flexarm.analysis import linearize
from flexarm.controllers import Controller, Measurements
from flexarm.results import AnyResults


class MyPD(Controller):
    def compute(self, m: Measurements, xc: np.ndarray) -> tuple[list[float], float, None]:
        return [-50.0 * m.e1 - 10.0 * m.de1, -30.0 * m.e2 - 8.0 * m.de2, 0.0, 0.0], 0.0, None


def run(cfg: flexarm.Config) -> AnyResults:
    return flexarm.Simulator(cfg, controller=MyPD()).run()


cfg = flexarm.paper_config().replace(**{"time.duration": 0.1, "controller.params.gain": 2.0})
res = run(cfg)
print(float(np.max(np.abs(res.tip))), cfg.controller.params["gain"])
print(linearize(cfg).poles()[:3])
'''


def test_a_user_script_passes_mypy_strict(tmp_path):
    """The public API is typed: a typical script (a law of its own, a run, a linear model) passes
    ``mypy --strict`` against the installed package."""
    pytest.importorskip("mypy")
    script = tmp_path / "user.py"
    script.write_text(USER_SCRIPT, encoding="utf-8")
    proc = subprocess.run([sys.executable, "-m", "mypy", "--strict", "--python-version", "3.11", "--cache-dir",
                           str(tmp_path / "cache"), str(script)], cwd=tmp_path, capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-2000:]
