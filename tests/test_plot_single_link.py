"""The single link's figures and animation: through flexarm.plot / flexarm.animate and the CLI, headless;
the data drawn are the results'; the animated link is the rotated, deflected link."""
import io
import math
import os
import subprocess
import sys

import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")

import flexarm  # noqa: E402
from flexarm import plot  # noqa: E402
from flexarm.animate import animate, frame_indices, link_shape  # noqa: E402
from flexarm.plants.single_link.animation import _link_scene  # noqa: E402
from flexarm.viz import single_link  # noqa: E402

PNG = b"\x89PNG\r\n\x1a\n"


def _cfg(**kw):
    return flexarm.Config(plant={"kind": "single_link"}, time={"duration": 2.0}).replace(**kw)


@pytest.fixture(scope="module")
def runs():
    """2 s runs of the classical, PD and adaptive laws, a quintic reference, the dense first 20 ms, and
    a short two-link run."""
    return {"classical": flexarm.Simulator(_cfg()).run(),
            "pd": flexarm.Simulator(_cfg(**{"controller.kind": "pd"})).run(),
            "adaptive": flexarm.Simulator(_cfg(**{"controller.kind": "adaptive"})).run(),
            "quintic": flexarm.Simulator(_cfg(**{"target.profile": "quintic", "target.ramp_time": 0.8})).run(),
            "start": flexarm.Simulator(_cfg(**{"time.duration": 0.02, "time.record_every": 5e-4})).run(),
            "two_link": flexarm.Simulator(flexarm.Config(time={"duration": 0.05})).run()}


def close(fig):
    import matplotlib.pyplot as plt

    plt.close(fig)


def png_bytes(fig):
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=50)
    close(fig)
    return buf.getvalue()


def lines_of(fig):
    return [ln for ax in fig.axes for ln in ax.get_lines()]


def has_line(fig, y, x=None):
    return any(len(ln.get_ydata()) == len(y) and np.array_equal(np.asarray(ln.get_ydata(), float), y, equal_nan=True)
               and (x is None or np.array_equal(np.asarray(ln.get_xdata(), float), x)) for ln in lines_of(fig))


def positive(y):
    """What a log-scale panel draws of y: its positive values (NaN elsewhere)."""
    return np.where(y > 0, y, np.nan)


def test_every_figure_draws_and_saves_a_png_without_simulating(runs, tmp_path, monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("a plotting function ran a simulation")

    monkeypatch.setattr(flexarm.simulator.Simulator, "run", refuse)
    monkeypatch.setattr(flexarm.simulator.Simulator, "__init__", refuse)
    figs = plot.paper_figures(runs["adaptive"], zoom=runs["start"])
    assert list(figs) == ["hub_angle", "tip_deflection", "inputs", "payload_estimate", "energy",
                          "deflection_surface", "dashboard"]
    classical = plot.paper_figures(runs["classical"])
    assert list(classical) == [k for k in figs if k != "payload_estimate"]   # the classical law estimates nothing
    for fig in classical.values():
        close(fig)
    cmp = plot.comparison_figures(runs["classical"], runs["pd"], runs["adaptive"])
    assert list(cmp) == ["comparison", "comparison_tip_deflections"]
    figs.update(cmp)
    paths = plot.save_figures(figs, str(tmp_path / "figs"), prefix="sl_", dpi=50)
    assert [os.path.basename(p) for p in paths] == [f"sl_{stem}.png" for stem in figs]
    for p in paths:
        with open(p, "rb") as fh:
            data = fh.read()
        assert data.startswith(PNG) and len(data) > 5000, p


def test_the_figures_draw_the_results_arrays(runs):
    res = runs["adaptive"]
    fig = plot.joint_angles(res)                                # the two-link name hands over
    assert np.array_equal(fig.axes[0].get_lines()[0].get_ydata(), res.theta) and has_line(fig, res.theta, res.t)
    assert "Hub angle" in fig.axes[0].get_title() and "settling" in fig.axes[0].get_title()
    close(fig)
    fig = plot.tip_deflection(res)
    assert has_line(fig, res.tip, res.t) and len(fig.axes) == 2
    close(fig)
    fig = plot.hub_inputs(res, zoom=runs["start"])
    assert has_line(fig, res.tau, res.t) and has_line(fig, res.f, res.t)
    early = runs["start"].t <= 0.02 + 1e-12
    assert has_line(fig, runs["start"].tau[early], runs["start"].t[early] * 1e3)   # the zoom, in ms
    close(fig)
    fig = plot.uncertain_function(res)                          # the two-link name hands over
    assert has_line(fig, res.m_hat) and has_line(fig, res.payload)
    close(fig)
    fig = plot.energy(res)
    assert has_line(fig, positive(res.V)) and has_line(fig, positive(res.E)) and has_line(fig, positive(res.V - res.E))
    assert has_line(fig, res.tau * res.dtheta + res.f * res.tip_velocity)
    close(fig)
    fig = plot.dashboard(res)
    assert has_line(fig, res.theta) and has_line(fig, res.m_hat) and has_line(fig, res.tip) and has_line(fig, positive(res.V))
    close(fig)
    fig = plot.dashboard(runs["classical"])                     # without an estimate: the inputs
    assert has_line(fig, runs["classical"].tau) and has_line(fig, runs["classical"].f)
    close(fig)
    fig = plot.deflection_surface(res, t_max=0.5)
    ax3 = [ax for ax in fig.axes if ax.name == "3d"][0]
    keep = res.t <= 0.5 + 1e-12
    tip_trace = ax3.get_lines()[0].get_data_3d()
    np.testing.assert_array_equal(tip_trace[2], res.w[keep][:, -1])
    assert [ax.get_ylabel() for ax in fig.axes if ax.name != "3d"] == ["w (m)"]
    assert "afterwards |w|" in fig._suptitle.get_text()
    close(fig)


def test_the_reference_is_the_models(runs):
    from flexarm.plants.single_link import model

    res = runs["quintic"]
    m = model.build_model(res.config)
    ref = single_link.reference(res)
    np.testing.assert_allclose(ref, [model.reference(m, t)[0] for t in res.t], rtol=0, atol=1e-15)
    assert ref[0] == 0.0 and ref[-1] == pytest.approx(res.config.target.theta_d)
    fig = plot.hub_angle(res)
    assert has_line(fig, res.theta) and has_line(fig, ref) and "quintic" in " ".join(
        ln.get_label() for ln in fig.axes[0].get_lines())
    close(fig)


def test_comparison_draws_every_run_in_one_style_per_run(runs):
    a, b, c = runs["classical"], runs["pd"], runs["adaptive"]
    fig = plot.comparison(a, b, c)
    for res in (a, b, c):
        for name in ("theta", "tip", "tau", "f"):
            assert has_line(fig, getattr(res, name)), name
        assert has_line(fig, positive(res.V)), "V (on a log scale: its positive values)"
    styles = {}
    for ln in lines_of(fig):
        for law in ("classical boundary", "hub PD", "adaptive boundary"):
            if ln.get_label().startswith(law) or ln.get_label() == f"m̂(t), {law}":
                styles.setdefault(law, set()).add((ln.get_linestyle(), ln.get_color()))
    assert all(len(s) == 1 for s in styles.values()) and len(styles) == 3
    assert len({next(iter(s)) for s in styles.values()}) == 3
    close(fig)
    heavy = flexarm.Simulator(_cfg(**{"plant.mt": 1.5})).run()          # labelled by what differs
    fig = plot.tip_deflection_comparison(a, heavy)
    assert {"classical boundary, mt = 0.5", "classical boundary, mt = 1.5"} <= {ln.get_label() for ln in lines_of(fig)}
    close(fig)


def test_figures_compose_into_a_figure_of_the_callers(runs):
    import matplotlib.pyplot as plt
    from matplotlib.collections import Collection

    res = runs["adaptive"]
    fig = plt.figure(figsize=(14, 10), layout="constrained")
    top, bottom = fig.subfigures(2, 1)
    ax = top.add_subplot(1, 2, 1)
    drawn = plot.hub_angle(res, ax=ax)
    assert drawn and all(a in ax.get_children() for a in drawn)
    for make in (lambda f: plot.tip_deflection(res, fig=f), lambda f: plot.hub_inputs(res, fig=f),
                 lambda f: plot.payload_estimate(res, fig=f), lambda f: plot.energy(res, fig=f),
                 lambda f: plot.dashboard(res, fig=f), lambda f: plot.comparison(runs["classical"], res, fig=f),
                 lambda f: plot.tip_deflection_comparison(runs["classical"], res, fig=f)):
        other = plt.figure()
        drawn = make(other)
        assert isinstance(drawn, list) and drawn and other.axes
        close(other)
    drawn = plot.deflection_surface(res, ax=bottom.add_subplot(projection="3d"))
    assert any(isinstance(a, Collection) for a in drawn)
    assert png_bytes(fig).startswith(PNG)


def test_bad_arguments_give_clear_errors(runs):
    import matplotlib.pyplot as plt

    sl, two = runs["classical"], runs["two_link"]
    with pytest.raises(ValueError, match="link must be 1 for the single link"):
        plot.deflection_surface(sl, 2)
    with pytest.raises(TypeError, match="joint_torques draws the two-link arm's .*hub_inputs"):
        plot.joint_torques(sl)
    with pytest.raises(TypeError, match="tip_forces draws the two-link arm's .*hub_inputs"):
        plot.tip_forces(sl)
    with pytest.raises(TypeError, match=r"hub_angle draws a run of the single link .* got Results .*joint_angles"):
        plot.hub_angle(two)
    with pytest.raises(ValueError, match="law of this run is 'classical', which estimates no payload"):
        plot.payload_estimate(sl)
    with pytest.raises(ValueError, match="must all be of the single link"):
        plot.comparison(sl, two)
    with pytest.raises(ValueError, match="share the plant"):                 # the two-link arm's check
        plot.comparison(two, sl)
    with pytest.raises(ValueError, match="share the target"):
        plot.comparison(sl, runs["quintic"])
    with pytest.raises(ValueError, match="at most 4"):
        plot.comparison(*[sl] * 5)
    with pytest.raises(ValueError, match=r"t_max = .* is out of range"):
        plot.deflection_surface(sl, t_max=float("nan"))
    fig, ax = plt.subplots()
    with pytest.raises(TypeError, match=r"fig = .* expected a matplotlib Figure or SubFigure"):
        plot.dashboard(sl, fig=ax)
    with pytest.raises(TypeError, match=r"ax = .* expected a matplotlib Axes"):
        plot.hub_angle(sl, ax=fig)
    with pytest.raises(ValueError, match="3D axes"):
        plot.deflection_surface(sl, ax=ax)
    close(fig)


def test_active_time_covers_the_motion(runs):
    res = runs["classical"]
    t_act = plot.active_time(res)
    assert 0 < t_act <= res.t[-1]
    later = res.t > t_act
    assert not later.any() or np.max(np.abs(res.w[later])) <= 0.01 * np.max(np.abs(res.w))


# ------------------------------------------------------------------------------------- animation

def test_link_shape_is_the_rotated_deflected_link():
    x = np.linspace(0.0, 0.8, 9)
    p = link_shape(0.7, x, np.zeros_like(x))
    assert p[-1] == pytest.approx([0.8 * math.cos(0.7), 0.8 * math.sin(0.7)])
    w = 0.03 * (x / 0.8) ** 2
    d = link_shape(0.7, x, w, exaggerate=4.0)
    assert d - p == pytest.approx(4.0 * w[:, None] * np.array([-math.sin(0.7), math.cos(0.7)]))
    q = link_shape(np.array([0.0, 0.7]), x, np.vstack([np.zeros_like(x), w]), 4.0)
    assert q.shape == (2, 9, 2) and q[1] == pytest.approx(d) and q[0, :, 1] == pytest.approx(0.0)


def test_the_first_frame_draws_the_rotated_deflected_link(runs):
    res, s = runs["classical"], 3.0
    j = int(np.argmax(np.abs(res.tip)))                 # the largest deflection: a frame that shows it
    idx = np.array([j, j + 10])
    canvas, moving, draw = _link_scene(res, idx, s, dpi=50)
    rgb = draw(0)
    assert rgb.ndim == 3 and rgb.shape[2] == 3
    L, th, wL = res.config.plant.L, res.theta[j], res.tip[j]
    xy = moving["link"].get_xydata()
    assert xy[0] == pytest.approx([0.0, 0.0])
    assert xy[-1] == pytest.approx([L * math.cos(th) - s * wL * math.sin(th), L * math.sin(th) + s * wL * math.cos(th)])
    assert xy == pytest.approx(link_shape(th, res.x, res.w[j], s))
    assert moving["chord"].get_xydata()[-1] == pytest.approx([L * math.cos(th), L * math.sin(th)])
    assert moving["payload"].get_xydata()[0] == pytest.approx(xy[-1])
    assert "w(L) = " in moving["stamp"].get_text() and f"{res.t[j]:6.2f}" in moving["stamp"].get_text()


def test_animate_writes_a_gif_of_the_single_link(runs, tmp_path):
    from PIL import Image

    res = runs["adaptive"]
    calls = []
    out = animate(res, str(tmp_path / "link.gif"), fps=10, duration=0.3, exaggerate=2,
                  progress=lambda i, n: calls.append((i, n)))
    with Image.open(out) as img:
        assert img.format == "GIF" and img.n_frames == 4 and img.size[0] > 300
    assert calls[-1] == (4, 4) and len(frame_indices(res.t, 10, 0.3)) == 4
    for kwargs, match in (({"out": str(tmp_path / "a.avi")}, "ending in"), ({"fps": 0}, "fps"),
                          ({"exaggerate": -1}, "exaggerate")):
        with pytest.raises(ValueError, match=match):
            animate(res, **{"out": str(tmp_path / "a.gif"), **kwargs})


# ------------------------------------------------------------------------------------- the command line

def cli(*args):
    env = dict(os.environ, MPLBACKEND="Agg", SKBUILD_EDITABLE_VERBOSE="0")
    env.pop("FLEXARM_DEBUG", None)
    return subprocess.run([sys.executable, "-m", "flexarm", *map(str, args)], env=env, capture_output=True,
                          text=True, timeout=120)


def one_line_error(proc, *needles):
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "error:" in lines[0], proc.stderr
    assert all(n in lines[0] for n in needles), lines[0]


def test_the_cli_plots_and_animates_a_saved_single_link(runs, tmp_path):
    a, b = tmp_path / "link.npz", tmp_path / "adaptive.npz"
    runs["classical"].save(str(a))
    runs["adaptive"].save(str(b))
    runs["two_link"].save(str(tmp_path / "arm.npz"))
    proc = cli("plot", "paper", b, "--out", tmp_path / "f")
    assert proc.returncode == 0, proc.stderr
    written = proc.stdout.split()
    assert [os.path.basename(p) for p in written] == [f"adaptive_{s}.png" for s in (
        "hub_angle", "tip_deflection", "inputs", "payload_estimate", "energy", "deflection_surface", "dashboard")]
    for p in written:
        with open(p, "rb") as fh:
            assert fh.read(8) == PNG, p
    proc = cli("plot", "comparison", a, b, "--out", tmp_path / "f")
    assert proc.returncode == 0, proc.stderr
    assert [os.path.basename(p) for p in proc.stdout.split()] == ["comparison.png", "comparison_tip_deflections.png"]
    one_line_error(cli("plot", "comparison", a, tmp_path / "arm.npz", "--out", tmp_path / "f"),
                   "cannot compare these runs", "single link")
    out = tmp_path / "link.gif"
    proc = cli("animate", a, "--out", out, "--fps", 10, "--duration", 0.2, "--exaggerate", 2, "--quiet")
    assert proc.returncode == 0, proc.stderr
    from PIL import Image

    with Image.open(out) as img:
        assert img.n_frames == 3
