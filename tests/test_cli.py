"""The ``flexarm`` command through a subprocess: help, success paths, one-line errors, exit codes."""
import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from flexarm import Results
from flexarm.config import Config, comparison_config, paper_config
from flexarm.summary import jsonable, summarize

PNG = b"\x89PNG\r\n\x1a\n"
COMMANDS = ("reproduce", "run", "config", "check", "animate", "nominal")


def flexarm(*args, cwd=None, timeout=120):
    """Run ``python -m flexarm ARGS`` headless; return the CompletedProcess (text mode)."""
    env = dict(os.environ, MPLBACKEND="Agg", SKBUILD_EDITABLE_VERBOSE="0")
    env.pop("FLEXARM_DEBUG", None)
    return subprocess.run([sys.executable, "-m", "flexarm", *map(str, args)], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=timeout)


def assert_one_line_error(proc, *needles, status=2):
    """Non-zero exit, no traceback, exactly one stderr line ``flexarm...: error: ...`` naming the problem."""
    assert proc.returncode == status, (proc.returncode, proc.stderr)
    assert "Traceback" not in proc.stderr
    # (notes and warnings about the configuration may come first, each on its own line)
    lines = [line for line in proc.stderr.strip().splitlines() if ": note: " not in line and ": warning: " not in line]
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("flexarm") and "error:" in lines[0], lines[0]
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])
    return lines[0]


def write(path, text):
    path.write_text(text, encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    """`flexarm run` of a 0.3 s nominal run with --plots; returns (directory, process)."""
    d = tmp_path_factory.mktemp("run")
    cfg = paper_config().replace(**{"time.duration": 0.3})
    cfg.save(d / "short.toml")
    proc = flexarm("run", d / "short.toml", "--out", d / "out", "--plots", "--quiet")
    return d, proc


# ------------------------------------------------------------------------------------- help, usage

@pytest.mark.parametrize("command", ("",) + COMMANDS)
def test_help_everywhere(command):
    proc = flexarm(*([command] if command else []), "--help")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("usage: flexarm")
    assert proc.stderr == ""


def test_top_level_lists_every_command_and_version():
    proc = flexarm("--help")
    for command in COMMANDS:
        assert command in proc.stdout
    version = flexarm("--version")
    assert version.returncode == 0 and version.stdout.startswith("flexarm ")


@pytest.mark.parametrize("args, needle", [
    ((), "required: COMMAND"),
    (("bogus",), "invalid choice"),
    (("run",), "CONFIG.toml"),
    (("check",), "CONFIG.toml"),
    (("animate",), "RESULTS.npz"),
    (("config", "--paper", "--comparison"), "not allowed"),
    (("reproduce", "--frobnicate"), "unrecognized arguments"),
    (("animate", "x.npz", "--fps", "-3"), "--fps"),
    (("animate", "x.npz", "--exaggerate", "lots"), "--exaggerate"),
])
def test_usage_errors_are_one_line(args, needle):
    line = assert_one_line_error(flexarm(*args), needle)
    assert "--help" in line


def test_reproduce_help_states_the_default_directory():
    assert "flexarm-output" in flexarm("reproduce", "--help").stdout


# ------------------------------------------------------------------------------------- config, check

@pytest.mark.parametrize("flag, expected", [((), paper_config()), (("--paper",), paper_config()),
                                            (("--comparison",), comparison_config())])
def test_config_prints_complete_toml(flag, expected):
    proc = flexarm("config", *flag)
    assert proc.returncode == 0 and proc.stderr == ""
    assert Config.from_toml(proc.stdout) == expected
    assert "# " in proc.stdout and "[controller]" in proc.stdout


def test_check_reports_grid_limit_and_gain_condition(tmp_path):
    path = write(tmp_path / "my.toml", flexarm("config").stdout)
    proc = flexarm("check", path)
    assert proc.returncode == 0, proc.stderr
    assert "valid" in proc.stdout
    assert "N1 = 10" in proc.stdout and "N2 = 13" in proc.stdout
    assert "explicit stability limit: 0.0004293 s" in proc.stdout
    assert "gain condition (72)" in proc.stdout and "satisfied" in proc.stdout
    # how time.dt resolves the lowest modes: steps per period and the trapezoidal frequency error
    assert "accuracy of time.dt = 0.0005 s on these modes" in proc.stdout and "steps per period" in proc.stdout
    assert "resolves mode" not in proc.stdout
    explicit = write(tmp_path / "ex.toml", '[time]\nintegrator = "explicit"\n')
    bad = flexarm("check", explicit)
    assert "TOO LARGE" in bad.stdout and "INVALID for flexarm run" in bad.stdout
    assert bad.returncode == 2 == flexarm("run", explicit, "--out", str(tmp_path / "o")).returncode
    report = json.loads(flexarm("check", explicit, "--json").stdout)
    assert report["valid"] is False and "stability limit" in report["problems"][0]
    coarse = write(tmp_path / "coarse.toml", "[time]\ndt = 0.005\nrecord_every = 0.005\n")
    warned = flexarm("check", coarse)
    assert warned.returncode == 0 and "warning: time.dt = 0.005 s resolves mode" in warned.stdout, warned.stdout
    ran = flexarm("run", coarse, "--out", str(tmp_path / "coarse-run"), "--quiet")
    assert ran.returncode == 0 and "warning: time.dt = 0.005 s resolves mode" in ran.stderr, ran.stderr
    assert ran.stderr.count("resolves mode") == 1 and "AccuracyWarning" not in ran.stderr  # said once
    acc = json.loads(flexarm("check", coarse, "--json").stdout)["accuracy"]
    w = acc[0]["omega"]
    assert acc[0]["frequency_error"] == pytest.approx(2 * np.arctan(w * 0.005 / 2) / (w * 0.005) - 1)  # slower


BAD_FILES = {
    "bad_value.toml": ("[plant]\nL1 = -1.0\n", ("bad_value.toml", "plant.L1", "L1 > 0")),
    "unknown_key.toml": ("[plant]\nEI3 = 1.0\n", ("unknown_key.toml", "plant.EI3", "plant.EI2")),
    "unknown_section.toml": ("[plants]\nL1 = 1.0\n", ("unknown_section.toml", "plants")),
    "wrong_type.toml": ('[time]\ndt = "fast"\n', ("time.dt", "wrong type")),
    "bad_choice.toml": ('[controller]\nkind = "RBF"\n', ("controller.kind", "'rbf'")),
    "syntax.toml": ("[plant\nL1 = 1\n", ("syntax.toml", "invalid TOML")),
}


@pytest.mark.parametrize("command, name", [("check", name) for name in sorted(BAD_FILES)]
                         + [("run", "bad_value.toml"), ("run", "unknown_key.toml"), ("run", "syntax.toml")])
def test_bad_config_files_give_one_line(tmp_path, command, name):
    text, needles = BAD_FILES[name]
    path = write(tmp_path / name, text)
    assert_one_line_error(flexarm(command, path, "--out", tmp_path / "out") if command == "run"
                          else flexarm(command, path), *needles)
    assert not (tmp_path / (name[:-5] + ".npz")).exists()


def test_unreadable_inputs_give_one_line(tmp_path):
    assert_one_line_error(flexarm("check", tmp_path / "missing.toml"), "no such file", "missing.toml")
    assert_one_line_error(flexarm("check", tmp_path), "is a directory")
    binary = tmp_path / "binary.toml"
    binary.write_bytes(bytes(range(256)))
    assert_one_line_error(flexarm("run", binary), "binary.toml", "UTF-8")


# ------------------------------------------------------------------------------------- run

def test_run_writes_results_summary_and_figures(short_run):
    d, proc = short_run
    assert proc.returncode == 0, proc.stderr
    assert "2 % settling time" in proc.stdout and "explicit scheme" in proc.stdout
    assert "Traceback" not in proc.stderr
    out = d / "out"
    res = Results.load(out / "short.npz")
    assert res.config == Config.load(d / "short.toml") == Config.load(out / "short.toml")
    summary = json.loads((out / "short_summary.json").read_text(encoding="utf-8"))
    assert summary == jsonable(summarize(res))
    assert summary["stability_limit"] == pytest.approx(4.293e-4, rel=1e-3)
    pngs = sorted(p.name for p in out.glob("*.png"))
    assert pngs == sorted(f"short_{s}.png" for s in (
        "fig3_joint_angles", "fig4_uncertain_function", "fig5_deflection_link1",
        "fig6_deflection_link2", "fig7_joint_torques", "fig8_tip_forces", "dashboard"))
    for name in pngs:
        data = (out / name).read_bytes()
        assert data.startswith(PNG) and len(data) > 5000, name


def test_run_refuses_an_unstable_explicit_step(tmp_path):
    path = write(tmp_path / "ex.toml", '[time]\nintegrator = "explicit"\nduration = 0.1\n')
    assert_one_line_error(flexarm("run", path, "--out", tmp_path / "out", "--quiet"), "ex.toml", "stability limit",
                          "0.0004293")


def test_run_reports_a_gain_warning_in_one_line(tmp_path):
    path = write(tmp_path / "k5.toml", "[controller]\nk5 = 1.0\n[time]\nduration = 0.05\n")
    proc = flexarm("run", path, "--out", tmp_path / "out", "--quiet")
    assert proc.returncode == 0, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("flexarm: warning: controller.k5 = 1.0"), proc.stderr


def test_run_reports_a_failed_simulation_in_one_line(tmp_path):
    # gains far too stiff for the step: the trapezoidal rule's Newton iteration cannot converge
    path = write(tmp_path / "wild.toml", "[controller]\nk1 = 1e7\nk3 = 1e7\n[time]\ndt = 0.05\n"
                 "record_every = 0.05\nduration = 2.0\n")
    proc = flexarm("run", path, "--out", tmp_path / "out", "--quiet")
    assert_one_line_error(proc, "the simulation failed", "saved, marked partial", "wild.partial.npz", status=1)
    assert not (tmp_path / "out" / "wild.npz").exists()
    partial = Results.load(tmp_path / "out" / "wild.partial.npz")       # what was recorded is kept
    assert partial.diagnostics["partial"] is True and "Newton" in partial.diagnostics["error"]
    assert len(partial) >= 1 and partial.t[-1] <= partial.diagnostics["failure_time"]
    assert partial.config == Config.load(path)


def test_outputs_are_not_overwritten_without_force(tmp_path):
    path = write(tmp_path / "s.toml", "[time]\nduration = 0.05\n")
    out = tmp_path / "out"
    assert flexarm("run", path, "--out", out, "--quiet").returncode == 0
    before = (out / "s.npz").read_bytes()
    assert_one_line_error(flexarm("run", path, "--out", out, "--quiet"), "s.npz exists (and 2 more)", "--force")
    assert (out / "s.npz").read_bytes() == before
    assert flexarm("run", path, "--out", out, "--quiet", "--force").returncode == 0
    assert_one_line_error(flexarm("run", path, "--out", tmp_path), "would write the run's configuration over",
                          "s.toml")
    assert flexarm("nominal", "--out", out, "--quiet", "--no-plots").returncode == 0
    assert_one_line_error(flexarm("nominal", "--out", out, "--quiet", "--no-plots"), "nominal.npz exists", "--force")
    (out / "summary.md").write_text("an earlier reproduction", encoding="utf-8")
    assert_one_line_error(flexarm("reproduce", "--out", out, "--quiet"), "summary.md exists", "--force")
    for command in ("run", "nominal", "reproduce"):
        assert "--force" in flexarm(command, "--help").stdout


def test_nominal_quick_path(tmp_path):
    proc = flexarm("nominal", "--no-plots", "--quiet", "--out", tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "Paper nominal case" in proc.stdout and "θ1: 2.655 s" in proc.stdout
    assert (tmp_path / "nominal.npz").exists() and not list(tmp_path.glob("*.png"))


# ------------------------------------------------------------------------------------- animate

def test_animate_gif(short_run, tmp_path):
    from PIL import Image

    d, _ = short_run
    out = tmp_path / "arm.gif"
    proc = flexarm("animate", d / "out" / "short.npz", "--out", out, "--fps", 10, "--duration", 0.25,
                   "--exaggerate", 3)
    assert proc.returncode == 0, proc.stderr
    assert "wrote" in proc.stderr
    with Image.open(out) as img:
        assert img.format == "GIF" and img.n_frames == 3
    default = flexarm("animate", d / "out" / "short.npz", "--duration", 0.1, "--quiet")
    assert default.returncode == 0 and (d / "out" / "short.gif").stat().st_size > 1000


def test_animate_mp4_or_a_clear_error(short_run, tmp_path):
    d, _ = short_run
    out = tmp_path / "arm.mp4"
    proc = flexarm("animate", d / "out" / "short.npz", "--out", out, "--duration", 0.2, "--quiet")
    if shutil.which("ffmpeg"):
        assert proc.returncode == 0, proc.stderr
        assert out.stat().st_size > 1000
    else:
        assert_one_line_error(proc, "ffmpeg", "GIF", status=1)
        assert not out.exists()


def test_animate_input_errors(short_run, tmp_path):
    d, _ = short_run
    npz = d / "out" / "short.npz"
    assert_one_line_error(flexarm("animate", tmp_path / "none.npz"), "no such file")
    assert_one_line_error(flexarm("animate", d / "short.toml"), "short.toml", "not a results file")
    assert_one_line_error(flexarm("animate", npz, "--out", tmp_path / "arm.avi"), "arm.avi", ".gif")
    assert_one_line_error(flexarm("animate", npz, "--fps", 500), "fps")


def test_check_prints_the_modes_and_warns_of_an_unstable_loop(tmp_path):
    path = tmp_path / "pd.toml"
    path.write_text('[controller]\nkind = "pd"\n')
    out = flexarm("check", path).stdout
    assert "modes of the closed loop at rest at the target" in out and "mode 1:" in out
    assert "warning: the linearised closed loop is unstable at the target: the mode at 107.1" in out
    paper = tmp_path / "paper.toml"
    paper.write_text("")
    assert "warning" not in flexarm("check", paper).stdout


def test_a_device_or_a_huge_file_is_not_read_as_a_configuration(tmp_path):
    assert_one_line_error(flexarm("run", "/dev/zero"), "/dev/zero is not a regular file")
    big = tmp_path / "big.toml"
    big.write_bytes(b"#" * 10_000_001)
    assert_one_line_error(flexarm("check", big), "has 10000001 bytes: not a TOML configuration file")


def test_check_prints_the_record_memory(tmp_path):
    path = tmp_path / "paper.toml"
    path.write_text("")
    assert ("records: 3001 rows of 456 bytes = 1.36846 MB; workspace about 0.049764 MB (time.memory_limit = 4 GB)"
            in flexarm("check", path).stdout)


# ------------------------------------------------------------------------------------- machine-readable output

def test_json_output_of_check_run_and_sweep(tmp_path):
    path = write(tmp_path / "j.toml", "[time]\nduration = 0.3\n")
    check = json.loads(flexarm("check", path, "--json").stdout)
    assert check["valid"] and check["n_state"] == 58 and check["grid"]["N2"] == 13
    assert check["explicit_stability_limit"] == pytest.approx(4.293e-4, rel=1e-3) and not check["dt_stable_explicit"]
    assert check["gain_condition"]["satisfied"] and len(check["modes"]["lowest"]) == 4
    assert check["records"]["rows"] == 61 and check["workspace_bytes"] > 0
    assert check["dop853_step_bound"] is None                      # (another integrator)
    dop = write(tmp_path / "d.toml", '[time]\nduration = 0.3\nintegrator = "dop853"\n')
    bound = json.loads(flexarm("check", dop, "--json").stdout)["dop853_step_bound"]
    # 5.96 / |lambda|max of the closed loop at rest at the target: the fastest beam mode, about 4 660 rad/s
    assert bound["lambda"] == pytest.approx(4658.6, rel=1e-3) and bound["step"] == pytest.approx(5.96 / bound["lambda"])
    proc = flexarm("run", path, "--json", "--out", tmp_path / "out")
    assert proc.returncode == 0, proc.stderr
    run = json.loads(proc.stdout)
    assert run["summary"] == jsonable(summarize(Results.load(tmp_path / "out" / "j.npz")))
    assert sorted(os.path.basename(f) for f in run["files"]) == ["j.npz", "j.toml", "j_summary.json"]
    spec = write(tmp_path / "s.toml", '[config]\n"time.duration" = 0.2\n[grid]\n"plant.mt" = [1.5, -1.0]\n')
    proc = flexarm("sweep", spec, "--json", "--quiet", "--out", tmp_path / "sw")
    assert proc.returncode == 0, proc.stderr
    sweep = json.loads(proc.stdout)
    assert sweep["meta"]["status"] == {"ok": 1, "invalid": 1} and sweep["table"].endswith("s.csv")
    assert sweep["metrics"]["peak_tip_deflection_2"]["count"] == 1


def test_the_json_schema_covers_every_field_with_its_default_and_range():
    from flexarm.config import SECTIONS, json_schema

    proc = flexarm("config", "--schema")
    schema = json.loads(proc.stdout)
    assert schema == json.loads(json.dumps(json_schema()))
    defaults = Config().to_dict()
    assert set(schema["properties"]) == set(SECTIONS) == set(defaults)
    for section, fields in defaults.items():
        props = schema["properties"][section]["properties"]
        assert set(props) == set(fields), section
        for name, value in fields.items():
            prop = props[name]
            kind = {"number": (int, float), "integer": (int,), "string": (str,), "array": (list, tuple),
                    "object": (dict,)}[prop["type"]]
            assert isinstance(value, kind), (section, name)
            if "default" in prop:
                plain = json.loads(json.dumps(value))               # tuples as lists
                assert prop["default"] == plain, (section, name)
            if "exclusiveMinimum" in prop:
                assert value > prop["exclusiveMinimum"]
            if "enum" in prop:
                assert value in prop["enum"]
    mt = schema["properties"]["plant"]["properties"]["mt"]
    assert mt["exclusiveMinimum"] == 0 and mt["x-unit"] == "kg" and "payload" in mt["description"]


def test_plot_draws_fig9_from_results_files_and_the_zoom_is_dense(tmp_path):
    from flexarm.cli import _zoom_run

    a = write(tmp_path / "a.toml", "[time]\nduration = 1.0\n")
    b = write(tmp_path / "b.toml", '[time]\nduration = 1.0\n[controller]\nkind = "boundary"\n')
    for path in (a, b):
        assert flexarm("run", path, "--quiet", "--out", tmp_path / "o").returncode == 0
    proc = flexarm("plot", "comparison", tmp_path / "o" / "a.npz", tmp_path / "o" / "b.npz", "--out", tmp_path / "f")
    assert proc.returncode == 0, proc.stderr
    for name in ("fig9_comparison.png", "fig9_tip_deflections.png"):
        data = (tmp_path / "f" / name).read_bytes()
        assert data.startswith(PNG) and len(data) > 20000
    assert_one_line_error(flexarm("plot", "comparison", tmp_path / "o" / "a.npz", "--out", tmp_path / "f"),
                          "takes 2 to 4 results files")
    assert_one_line_error(flexarm("plot", "comparison", tmp_path / "o" / "a.npz", tmp_path / "o" / "b.npz",
                                  "--out", tmp_path / "f"), "fig9_comparison.png exists", "--force")
    other = write(tmp_path / "c.toml", "[time]\nduration = 1.0\n[plant]\nmt = 1.0\n")
    assert flexarm("run", other, "--quiet", "--out", tmp_path / "o").returncode == 0
    assert_one_line_error(flexarm("plot", "comparison", tmp_path / "o" / "a.npz", tmp_path / "o" / "c.npz",
                                  "--out", tmp_path / "g"), "cannot compare", "share the plant")
    # the zoom panels of Figs. 7-8 come from the first 20 ms recorded at every step
    res = Results.load(tmp_path / "o" / "a.npz")
    zoom = _zoom_run(res)
    assert zoom.t[1] - zoom.t[0] == pytest.approx(res.config.time.dt) and zoom.t[-1] == pytest.approx(0.02)
    np.testing.assert_allclose(zoom.tau[::10][:5], res.tau[:5], rtol=1e-12, atol=1e-12)   # the same run


def test_out_is_checked_before_the_run_and_a_closed_stdout_is_handled(tmp_path):
    cfg = write(tmp_path / "short.toml", "[time]\nduration = 0.02\nrecord_every = 0.01\n")
    blocker = write(tmp_path / "a_file", "")
    for out, needle in ((blocker / "sub", "is not a directory"), (tmp_path / "dangling", "dangling link")):
        if needle == "dangling link":
            os.symlink(tmp_path / "nowhere", out)
        proc = flexarm("run", cfg, "--out", out)
        assert_one_line_error(proc, f"--out {out}", needle)
        assert "run " not in proc.stderr and proc.stdout == ""          # refused before the run
    # stdout closed: a run still writes its files; a command whose result is stdout says so
    import shlex

    env = dict(os.environ, MPLBACKEND="Agg", SKBUILD_EDITABLE_VERBOSE="0")
    env.pop("FLEXARM_DEBUG", None)

    def closed(*args):  # as a shell runs `flexarm ... >&-`
        line = " ".join(shlex.quote(str(a)) for a in (sys.executable, "-m", "flexarm", *args)) + " >&-"
        return subprocess.run(line, shell=True, env=env, stderr=subprocess.PIPE, text=True, timeout=120)

    ran = closed("run", cfg, "--out", tmp_path / "o", "--quiet")
    assert ran.returncode == 0, ran.stderr
    assert sorted(p.name for p in (tmp_path / "o").iterdir()) == ["short.npz", "short.toml", "short_summary.json"]
    for args, what in ((["config"], "flexarm config writes"), (["check", cfg, "--json"], "check --json writes")):
        assert_one_line_error(closed(*args), "stdout is closed", what)


def test_an_interrupted_run_keeps_its_records(tmp_path, monkeypatch):
    """Ctrl-C during `flexarm run` (a KeyboardInterrupt from the run's progress poll, as the signal
    arrives) saves what was recorded as <stem>.partial.npz, marked partial, then exits as interrupted."""
    import flexarm.cli.common as common
    from flexarm.cli import main

    def progress(label, quiet):
        def poll(fraction):
            if 0 < fraction < 1:
                raise KeyboardInterrupt
        return poll

    monkeypatch.setattr(common, "_Progress", progress)
    cfg = write(tmp_path / "long.toml", "[time]\nduration = 60.0\nrecord_every = 0.01\n")
    assert main(["run", str(cfg), "--out", str(tmp_path / "o"), "--quiet"]) == 130
    from flexarm.results import Results

    part = Results.load(tmp_path / "o" / "long.partial.npz")
    assert 0 < part.t[-1] < 60.0 and len(part) == round(part.t[-1] / 0.01) + 1
    assert part.diagnostics["partial"] is True and part.diagnostics["error"] == "interrupted"


def test_a_long_computation_is_interruptible(monkeypatch):
    """progress.interruptible: a KeyboardInterrupt (Ctrl-C's) reaches the caller while the computation
    is still going on in its worker (it is not waited for)."""
    import signal
    import threading

    from flexarm.progress import interruptible

    release = threading.Event()
    started = threading.Event()

    def never_returns_by_itself():
        started.set()
        release.wait(30.0)          # stands for a long LAPACK call that holds no GIL
        return "done"

    def ctrl_c(signum, frame):
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGALRM, ctrl_c)
    try:
        signal.setitimer(signal.ITIMER_REAL, 0.2)
        with pytest.raises(KeyboardInterrupt):
            interruptible(never_returns_by_itself)
        assert started.is_set() and not release.is_set()   # interrupted before the work ended
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
        release.set()
    assert interruptible(lambda a, b: a + b, 2, 3) == 5
    with pytest.raises(ZeroDivisionError):
        interruptible(lambda: 1 / 0)
