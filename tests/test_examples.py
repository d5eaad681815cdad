"""The example scripts in examples/ run and write their outputs."""
import importlib.util
import json
import os
import subprocess
import sys

import numpy as np
import pytest

import flexarm

EXAMPLES = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "examples")


def run(script, *args, cwd, check=True):
    env = dict(os.environ, MPLBACKEND="Agg")
    proc = subprocess.run([sys.executable, "-W", "error", os.path.join(EXAMPLES, script), *args],
                          cwd=cwd, env=env, capture_output=True, text=True, timeout=120)
    if check and proc.returncode != 0:
        raise AssertionError(f"{script} failed ({proc.returncode}):\n{proc.stdout}\n{proc.stderr}")
    return proc


def test_my_controller_runs_and_writes_its_outputs(tmp_path):
    proc = run("my_controller.py", "--duration", "0.3", "--out", "out", cwd=tmp_path)
    assert "2 % settling time" in proc.stdout
    res = flexarm.Results.load(str(tmp_path / "out" / "my_controller.npz"))
    assert res.t[-1] == pytest.approx(0.3) and res.diagnostics["controller"] == "GradientBoundaryController"
    assert np.all(np.isfinite(res.theta)) and res.theta[-1, 1] > 0.05      # the arm moves to its target
    assert (tmp_path / "out" / "my_controller_joint_angles.png").stat().st_size > 10_000


def test_my_controller_is_importable_and_does_not_use_the_oracle(import_example):
    my_controller = import_example("my_controller")
    cfg = flexarm.paper_config()
    ctrl = my_controller.GradientBoundaryController(cfg)
    assert not ctrl.uses_oracle and ctrl.state_size == 2
    from flexarm.controllers import MEASUREMENTS, Measurements

    values = np.linspace(0.1, 1.0, len(MEASUREMENTS))
    m, x = Measurements(values.copy()), np.array([0.6, 2.4])
    spoiled = values.copy()
    spoiled[[MEASUREMENTS.index("a"), MEASUREMENTS.index("a_dot")]] = [1e3, -1e3]
    out, out_spoiled = ctrl.compute(m, x), ctrl.compute(Measurements(spoiled), x)
    assert out[0] == out_spoiled[0] and out[1] == out_spoiled[1]             # a(t) is never read
    np.testing.assert_array_equal(out[2], out_spoiled[2])


def test_compare_controllers_writes_figure_and_table(tmp_path):
    proc = run("compare_controllers.py", "--case", "nominal", "--duration", "0.3", "--out", "cmp", cwd=tmp_path)
    out = tmp_path / "cmp"
    for name in ("comparison.png", "tip_deflections.png", "summary.md", "summary.json", "config.toml",
                 "runs/paper.npz", "runs/GradientBoundaryController.npz"):
        assert (out / name).is_file(), name
    table = (out / "summary.md").read_text(encoding="utf-8")
    assert "| metric | paper's law (rbf) | GradientBoundaryController |" in table
    assert "2 % settling time θ1" in table and "peak \\|u2(L2)\\|" in table
    assert "| metric |" in proc.stdout
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert summary["uses_oracle"] is False and set(summary) >= {"paper", "GradientBoundaryController"}
    cfg = flexarm.Config.load(str(out / "config.toml"))
    assert cfg.time.duration == pytest.approx(0.3) and cfg.controller.kind == "rbf"
    # a second comparison into the same directory is refused (nothing is overwritten) unless --force
    before = (out / "summary.json").stat().st_mtime_ns
    again = run("compare_controllers.py", "--case", "nominal", "--duration", "0.2", "--out", "cmp", cwd=tmp_path,
                check=False)
    assert again.returncode == 2 and "--force" in again.stderr and "Traceback" not in again.stderr
    assert (out / "summary.json").stat().st_mtime_ns == before
    run("compare_controllers.py", "--case", "nominal", "--duration", "0.2", "--out", "cmp", "--force", cwd=tmp_path)
    assert flexarm.Config.load(str(out / "config.toml")).time.duration == pytest.approx(0.2)


def test_compare_controllers_takes_a_controller_from_a_file(tmp_path):
    (tmp_path / "laws.py").write_text(
        "from flexarm.controllers import Controller\n"
        "class JointPD(Controller):\n"
        "    def __init__(self, cfg):\n"
        "        self.g = cfg.controller\n"
        "    def compute(self, m, x):\n"
        "        g = self.g\n"
        "        return (-g.k1 * m.e1 - g.k2 * m.dtheta1, -g.k3 * m.e2 - g.k4 * m.dtheta2, 0.0, 0.0), 0.0, None\n",
        encoding="utf-8")
    run("compare_controllers.py", "--controller", "laws.py:JointPD", "--duration", "0.1", "--out", "pd",
        cwd=tmp_path)
    assert "| metric | paper's law (rbf) | JointPD |" in (tmp_path / "pd" / "summary.md").read_text(encoding="utf-8")
    bad = run("compare_controllers.py", "--controller", "laws.py:Missing", cwd=tmp_path, check=False)
    assert bad.returncode == 2 and "defines no 'Missing'" in bad.stderr


def test_the_controller_benchmark_prints_its_table(tmp_path):
    pytest.importorskip("numba")
    bench = os.path.join(os.path.dirname(EXAMPLES), "bench", "controllers.py")
    proc = subprocess.run([sys.executable, "-W", "error", bench, "--duration", "0.02", "--repeat", "1"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    rows = [line.split("|") for line in proc.stdout.splitlines() if line.startswith("| trapezoidal")
            or line.startswith("| explicit")]
    assert [r[1].strip() for r in rows] == ["trapezoidal", "explicit"]
    assert all(float(r[4]) > 0 and float(r[5]) > float(r[4]) for r in rows)   # Python costs more than C++
    assert "load average" in proc.stdout


def test_compiled_rbf_example_runs(tmp_path):
    pytest.importorskip("numba")
    proc = run("compiled_rbf.py", "--duration", "0.5", cwd=tmp_path)
    diff = float(proc.stdout.split("largest difference from the built-in 'rbf' ")[1].split(";")[0])
    assert diff <= 1e-10


def test_the_guide_snippets_run(capsys, doc_snippets):
    snippets = doc_snippets("controllers.md")
    assert len(snippets) == 6
    scope = {}
    exec(compile(snippets[0], "controllers.md[python law]", "exec"), scope)
    assert scope["res"].diagnostics["controller"] == "MyLaw" and np.all(scope["res"].a_hat == 2.0)
    exec(compile(snippets[1], "controllers.md[plants and reads]", "exec"), scope)   # goes on from the first
    assert scope["res"].diagnostics["controller"] == "MyPD" and scope["MyPD"].plants == ("two_link",)
    pd = flexarm.Simulator(scope["cfg"].replace(**{"controller.kind": "pd"})).run()
    np.testing.assert_allclose(scope["res"].theta, pd.theta, rtol=0, atol=1e-12)   # the built-in "pd" gains
    snippets = snippets[:1] + snippets[2:]
    scope = {}
    exec(compile(snippets[2], "controllers.md[hold]", "exec"), scope)
    assert scope["sim"].time == pytest.approx(0.05) and scope["sim"].theta[0] > 0   # pushed forward
    if importlib.util.find_spec("numba") is not None:
        scope = {}
        exec(compile(snippets[1], "controllers.md[compiled law]", "exec"), scope)
        pd = flexarm.Simulator(flexarm.paper_config().replace(**{"time.duration": 1.0, "controller.kind": "pd"})).run()
        np.testing.assert_allclose(scope["res"].theta, pd.theta, rtol=0, atol=1e-12)   # the built-in "pd"
    if importlib.util.find_spec("gymnasium") is not None:
        scope = {}
        exec(compile(snippets[3], "controllers.md[gym]", "exec"), scope)
        assert scope["info"]["time"] == pytest.approx(5.0) and scope["truncated"]
        scope = {}
        exec(compile(snippets[4], "controllers.md[gym, single link]", "exec"), scope)
        assert scope["info"]["time"] == pytest.approx(2.0) and scope["truncated"] and len(scope["info"]["inputs"]) == 2


@pytest.mark.parametrize("spec, runs, kind", [("sweep_grid.toml", 9, "grid"), ("sweep_montecarlo.toml", 40, "samples")])
def test_the_sweep_specifications_run_as_documented(tmp_path, spec, runs, kind):
    """`flexarm sweep examples/<spec>` from the repository root, as the files' headers say: every run
    gives a result, the table and its sidecar land in flexarm-output/<stem>/."""
    from flexarm.sweeps import SweepTable

    stem = spec[:-5]
    proc = subprocess.run([sys.executable, "-m", "flexarm", "sweep", os.path.join(EXAMPLES, spec), "--quiet"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert f"{runs} runs ({runs} ok)" in proc.stdout
    table = SweepTable.from_csv(tmp_path / "flexarm-output" / stem / f"{stem}.csv")
    assert len(table) == runs and set(table["status"]) == {"ok"} and table.meta["kind"] == kind
    if kind == "samples":
        assert table.meta["seed"] == 1
        # the identifier's estimate follows each draw's true a(t) within 1 %
        assert np.all(np.abs(table["final_a_hat"] / table["final_a"] - 1) < 0.01)


def test_the_sweeps_guide_snippet_runs(tmp_path, monkeypatch, capsys, doc_snippets):
    snippets = doc_snippets("sweeps.md")
    assert len(snippets) == 1
    monkeypatch.chdir(tmp_path)
    exec(compile(snippets[0], "sweeps.md", "exec"), {})
    assert capsys.readouterr().out.strip() == "3 0 True"


def test_compare_controllers_names_a_module_it_cannot_import(tmp_path):
    bad = run("compare_controllers.py", "--controller", "nosuchpkg.mod:Cls", cwd=tmp_path, check=False)
    assert bad.returncode == 2 and "Traceback" not in bad.stderr
    assert "cannot import module 'nosuchpkg.mod'" in bad.stderr


def test_the_quickstart_notebook_runs_and_is_stored_without_outputs(tmp_path, monkeypatch):
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    pytest.importorskip("ipykernel")
    path = os.path.join(EXAMPLES, "quickstart.ipynb")
    nb = nbformat.read(path, as_version=4)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert code and all(not c.outputs and c.execution_count is None for c in code)   # stripped
    monkeypatch.setenv("MPLBACKEND", "Agg")
    import warnings

    with warnings.catch_warnings():  # the Jupyter stack's own deprecation notices are not ours
        warnings.simplefilter("ignore", DeprecationWarning)
        nbclient.NotebookClient(nb, timeout=300, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}).execute()
    text = "".join(o.get("text", "") for c in code for o in c.outputs if o.output_type == "stream")
    assert "final angles (rad): [0.5" in text and "return over 0.5 s" in text
    assert not [o for c in code for o in c.outputs if o.output_type == "error"]


def test_the_robustness_study_runs_and_writes_its_table_and_figures(tmp_path):
    """examples/robustness.py --quick: 5 laws x 2 damping levels x 4 tip-disturbance amplitudes through
    a pick-and-place, via flexarm.sweep. The paper's law tracks a(t) after the changes; the identifier
    does not (the arm is at rest when the payload changes); the residual vibration grows with the
    disturbance's amplitude for every law."""
    from flexarm.sweeps import SweepTable

    proc = run("robustness.py", "--quick", "--out", "rob", cwd=tmp_path)
    assert "40 runs in" in proc.stdout
    table = SweepTable.from_csv(tmp_path / "rob" / "robustness.csv")
    assert len(table) == 40 and set(table["status"]) == {"ok"}
    rbf = (table["controller.kind"] == "rbf") & (table["plant.kv1"] == 0.0)
    residual = table["residual_tip_deflection_2"][rbf][np.argsort(table["disturbance.f2_amplitude"][rbf])]
    assert np.all(np.diff(residual) > 0)
    err = np.abs(table["final_a_hat"] - table["final_a"]) / table["final_a"]
    kinds = table["controller.kind"]
    assert np.all(err[kinds == "rbf"] < 1e-3) and np.all(err[kinds == "identifier"] > 0.05)
    for name in ("robustness_vibration.png", "robustness_payload.png"):
        assert (tmp_path / "rob" / name).read_bytes().startswith(b"\x89PNG")


def test_the_single_link_study_compares_three_laws(tmp_path):
    proc = run("single_link_study.py", "--duration", "4.0", "--out", "sl", cwd=tmp_path)
    out = tmp_path / "sl"
    assert (out / "single_link_study.png").stat().st_size > 20_000 and (out / "config.toml").is_file()
    table = (out / "summary.md").read_text(encoding="utf-8")
    assert "RMS w(L) after the move (mm)" in table and "| metric |" in proc.stdout
    runs = {law: flexarm.Results.load(str(out / "runs" / f"{law}.npz")) for law in ("classical", "pd", "adaptive")}
    assert {r.config.controller.kind for r in runs.values()} == {"classical", "pd", "adaptive"}
    after = runs["pd"].t > 3.0
    # the tip feedback takes the vibration out that the hub PD alone leaves (RMS over the last second)
    assert np.sqrt(np.mean(runs["classical"].tip[after] ** 2)) < 0.5 * np.sqrt(np.mean(runs["pd"].tip[after] ** 2))
    assert abs(runs["adaptive"].m_hat[-1] - 0.5) < 0.01


def test_linear_design_writes_its_figure_table_and_law(tmp_path):
    pytest.importorskip("control")
    proc = run("linear_design.py", "--duration", "1.0", "--out", "ld", cwd=tmp_path)
    out = tmp_path / "ld"
    assert "reduced model: 14 of 50 states" in proc.stdout and "| metric | LQG |" in proc.stdout
    assert (out / "linear_design.png").stat().st_size > 30_000
    cfg = flexarm.Config.load(str(out / "lqg.toml"))
    assert cfg.controller.kind == "linear" and len(cfg.linear.A) == 14
    from flexarm.control import linear_law

    assert linear_law(str(out / "lqg_law.npz"))["linear.A"] == [list(r) for r in cfg.linear.A]
    res = flexarm.Results.load(str(out / "runs" / "lqg.npz"))
    assert res.W.shape[1] == 14 and res.t[-1] == pytest.approx(1.0)


def test_train_vector_learns_on_the_vector_env(tmp_path):
    pytest.importorskip("gymnasium")
    proc = run("train_vector.py", "--iterations", "4", "--members", "16", "--threads", "2", "--out", "tv", cwd=tmp_path)
    rows = {line.split("|")[1].strip(): [float(x) for x in line.split("|")[2:-1]]
            for line in proc.stdout.splitlines()
            if line.startswith(("| no input", "| classical law", "| learned linear law"))}
    # the learned law beats no input by far on the environment's own return (4 iterations are enough)
    assert rows["learned linear law"][0] > 0.1 * rows["no input"][0]
    assert rows["no input"][2] == pytest.approx(0.5)            # no input leaves the whole move undone
    assert (tmp_path / "tv" / "train_vector.png").stat().st_size > 30_000
    assert "| classical law |" in (tmp_path / "tv" / "summary.md").read_text(encoding="utf-8")


def test_choose_integrator_measures_all_five_on_the_case(tmp_path):
    """examples/choose_integrator.py: every integrator over its ladder against the Radau reference; the
    error-controlled runs land within 100 x their tolerance, the fixed steps' errors fall with dt, and
    the report names the cheapest run at each accuracy."""
    import csv

    proc = run("choose_integrator.py", "--duration", "0.2", "--repeat", "1", "--out", "ci", cwd=tmp_path)
    with open(tmp_path / "ci" / "integrators.csv", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    assert {r["integrator"] for r in rows} == set(flexarm.config.INTEGRATORS) and len(rows) == 15
    for r in rows:
        if r["setting"].startswith("rtol"):
            assert float(r["error"]) <= 100 * float(r["setting"].split("=")[1]) + 1e-9, r
    trap = [float(r["error"]) for r in rows if r["integrator"] == "trapezoidal"]
    assert all(a > b for a, b in zip(trap, trap[1:])), trap           # dt halves down the ladder
    assert all(r["rhs"] for r in rows if r["integrator"] == "dop853")
    assert "error <= 1e-05:" in proc.stdout and (tmp_path / "ci" / "integrators.png").stat().st_size > 10_000
