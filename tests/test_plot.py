"""flexarm.plot and flexarm.animate: every figure renders headless; the arm geometry is right."""
import io
import math
import os

import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")

import flexarm  # noqa: E402
from flexarm import plot  # noqa: E402
from flexarm.animate import animate, arm_shape, frame_indices  # noqa: E402
from flexarm.config import comparison_config, paper_config  # noqa: E402

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def runs():
    """Short runs: nominal (1.5 s), its densely recorded start, and the comparison pair (1.5 s)."""
    short = {"time.duration": 1.5}
    nominal = flexarm.Simulator(paper_config().replace(**short)).run()
    start = flexarm.Simulator(paper_config().replace(**{"time.duration": 0.02,
                                                        "time.record_every": 5e-4})).run()
    rbf = flexarm.Simulator(comparison_config().replace(**short)).run()
    boundary = flexarm.Simulator(comparison_config().replace(**short, **{"controller.kind": "boundary"})).run()
    return {"nominal": nominal, "start": start, "rbf": rbf, "boundary": boundary}


def png_bytes(fig):
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=60)
    plt.close(fig)
    return buf.getvalue()


def test_every_figure_renders_headless_without_simulating(runs, tmp_path, monkeypatch):
    """paper_figures + comparison_figures render to non-empty PNGs; no simulation runs meanwhile."""
    def refuse(*args, **kwargs):
        raise AssertionError("a plotting function ran a simulation")

    monkeypatch.setattr(flexarm.simulator.Simulator, "run", refuse)
    monkeypatch.setattr(flexarm.simulator.Simulator, "__init__", refuse)
    figs = plot.paper_figures(runs["nominal"], zoom=runs["start"])
    assert list(figs) == ["fig3_joint_angles", "fig4_uncertain_function", "fig5_deflection_link1",
                          "fig6_deflection_link2", "fig7_joint_torques", "fig8_tip_forces", "dashboard"]
    figs.update(plot.comparison_figures(runs["rbf"], runs["boundary"]))
    assert list(figs)[-2:] == ["fig9_comparison", "fig9_tip_deflections"]
    paths = plot.save_figures(figs, str(tmp_path / "figs"), prefix="x_", dpi=50)
    assert [os.path.basename(p) for p in paths] == [f"x_{stem}.png" for stem in figs]
    for p in paths:
        with open(p, "rb") as fh:
            data = fh.read()
        assert data.startswith(PNG) and len(data) > 5000, p


@pytest.mark.parametrize("name", ["joint_torques", "tip_forces", "deflection_surface"])
def test_figure_variants_render(runs, name):
    """The variants paper_figures does not use: inputs without a zoom run, an explicit t_max."""
    from matplotlib.figure import Figure

    r = runs["nominal"]
    fig = {"joint_torques": lambda: plot.joint_torques(r),
           "tip_forces": lambda: plot.tip_forces(r),
           "deflection_surface": lambda: plot.deflection_surface(r, 2, t_max=1.0)}[name]()
    assert isinstance(fig, Figure)
    data = png_bytes(fig)
    assert data.startswith(PNG) and len(data) > 5000


def test_plot_argument_errors(runs):
    with pytest.raises(ValueError, match="link must be 1 or 2"):
        plot.deflection_surface(runs["nominal"], 3)
    with pytest.raises(ValueError, match="share the plant"):
        plot.comparison(runs["nominal"], runs["boundary"])


def test_active_time_covers_the_motion(runs):
    r = runs["nominal"]
    t_act = plot.active_time(r)
    assert 0 < t_act <= r.t[-1]
    assert plot._nice_ceil(3.2) == 4 and plot._nice_ceil(0.7) == pytest.approx(0.8)


# ------------------------------------------------------------------------------------- animation

def test_arm_shape_rigid_and_deformed():
    x1, x2 = np.linspace(0, 0.6, 11), np.linspace(0, 0.8, 14)
    zero1, zero2 = np.zeros_like(x1), np.zeros_like(x2)
    p1, p2 = arm_shape(0.5, 1.0, x1, zero1, x2, zero2)
    assert p1[0] == pytest.approx([0, 0])
    assert p1[-1] == pytest.approx([0.6 * math.cos(0.5), 0.6 * math.sin(0.5)])
    assert p2[0] == pytest.approx(p1[-1])
    assert p2[-1] - p2[0] == pytest.approx([0.8 * math.cos(1.5), 0.8 * math.sin(1.5)])
    # deflections are transverse to each link and scale with the exaggeration factor
    u1, u2 = 0.01 * (x1 / 0.6) ** 2, -0.02 * (x2 / 0.8) ** 2
    d1, d2 = arm_shape(0.5, 1.0, x1, u1, x2, u2, exaggerate=5.0)
    n1 = np.array([-math.sin(0.5), math.cos(0.5)])
    assert d1 - p1 == pytest.approx(5.0 * u1[:, None] * n1)
    assert d2[0] == pytest.approx(d1[-1])  # link 2 starts at link 1's deformed tip
    n12 = np.array([-math.sin(1.5), math.cos(1.5)])
    assert (d2 - d2[0]) - (p2 - p2[0]) == pytest.approx(5.0 * u2[:, None] * n12)
    # vectorised over frames
    q1, q2 = arm_shape(np.array([0.0, 0.5]), np.array([0.0, 1.0]), x1, np.vstack([zero1, u1]),
                       x2, np.vstack([zero2, u2]))
    assert q1.shape == (2, 11, 2) and q2.shape == (2, 14, 2)
    assert q2[1] == pytest.approx(arm_shape(0.5, 1.0, x1, u1, x2, u2)[1])


def test_frame_indices_are_real_time():
    t = np.arange(0, 1.0001, 0.005)
    idx = frame_indices(t, fps=10)
    assert len(idx) == 11 and t[idx] == pytest.approx(np.arange(11) / 10)
    assert len(frame_indices(t, fps=25, duration=0.2)) == 6
    assert len(frame_indices(t, fps=25, duration=99)) == 26


def test_animate_writes_a_gif(runs, tmp_path):
    from PIL import Image

    out = animate(runs["nominal"], str(tmp_path / "a.gif"), fps=10, duration=0.3, exaggerate=2)
    with Image.open(out) as img:
        assert img.format == "GIF" and img.n_frames == 4 and img.size[0] > 300
    calls = []
    animate(runs["nominal"], str(tmp_path / "b.gif"), fps=5, duration=0.4,
            progress=lambda i, n: calls.append((i, n)))
    assert calls[-1] == (3, 3)


@pytest.mark.parametrize("kwargs, match", [({"out": "a.avi"}, "ending in"), ({"fps": 0}, "fps"),
                                           ({"exaggerate": -1}, "exaggerate"),
                                           ({"duration": float("nan")}, "duration")])
def test_animate_argument_errors(runs, tmp_path, kwargs, match):
    kwargs = {"out": str(tmp_path / "a.gif"), **kwargs}
    with pytest.raises(ValueError, match=match):
        animate(runs["nominal"], **kwargs)


def test_the_fig4_error_panel_shows_the_whole_error():
    """The relative error |a - â|/a falls to about 1e-5 % after 8 s: the panel's lower limit is below
    the smallest error drawn (it was clipped at 1e-3 %)."""
    res = flexarm.Simulator(paper_config()).run()
    fig = plot.uncertain_function(res)
    rel = np.abs(res.a - res.a_hat) / res.a * 100
    assert fig.axes[1].get_ylim()[0] <= np.min(rel[rel > 0])
    import matplotlib.pyplot as plt

    plt.close(fig)


def test_deflection_surfaces_have_a_colorbar_in_metres():
    res = flexarm.Simulator(paper_config()).run()
    fig = plot.deflection_surface(res, 2)
    bars = [ax for ax in fig.axes if ax.name != "3d"]       # the colorbar's axes
    assert len(bars) == 1 and bars[0].get_ylabel() == "u2 (m)"
    assert " m" in fig._suptitle.get_text() and "mm" not in fig._suptitle.get_text()
    import matplotlib.pyplot as plt

    plt.close(fig)


def test_fig9_has_a_difference_panel_of_each_law_against_rbf():
    """The angle curves of the laws overlap: panel (a) has each law's θ minus the RBF run's below."""
    cmp = comparison_config().replace(**{"time.duration": 2.0})
    rbf, fixed = flexarm.run_batch([cmp, cmp.replace(**{"controller.kind": "boundary"})])
    fig = plot.comparison(rbf, fixed)
    diff = [ax for ax in fig.axes if ax.get_ylabel() == "Δθ (rad)"]
    assert len(diff) == 1
    lines = diff[0].get_lines()
    y = np.concatenate([ln.get_ydata() for ln in lines if len(ln.get_ydata()) == len(rbf.t)])
    expected = np.concatenate([fixed.theta[:, 0] - rbf.theta[:, 0], fixed.theta[:, 1] - rbf.theta[:, 1]])
    np.testing.assert_allclose(np.sort(y), np.sort(expected), atol=1e-15)
    import matplotlib.pyplot as plt

    plt.close(fig)


def test_figures_compose_into_a_figure_of_the_callers(runs):
    """ax= and fig= draw into the caller's figure (sub-figures and axes) and return what they drew."""
    import matplotlib.pyplot as plt
    from matplotlib.collections import Collection
    from matplotlib.lines import Line2D

    res = runs["nominal"]
    fig = plt.figure(figsize=(14, 10), layout="constrained")
    top, bottom = fig.subfigures(2, 1)
    left, right = top.subfigures(1, 2)
    ax = left.add_subplot()
    ax.plot([0, 1], [0, 1], label="mine")                       # the caller's own line stays
    drawn = plot.joint_angles(res, ax=ax)
    assert drawn and all(a in ax.get_children() for a in drawn)
    lines = [a for a in drawn if isinstance(a, Line2D)]
    assert len(lines) == 4                                      # θ1, θ2 and their two targets
    assert np.array_equal(lines[0].get_ydata(), res.theta[:, 0])
    assert "mine" not in [a.get_label() for a in drawn]
    drawn = plot.uncertain_function(res, fig=right)
    assert len(right.axes) == 2 and any(np.array_equal(a.get_ydata(), res.a_hat) for a in drawn
                                        if isinstance(a, Line2D))
    surf_ax = bottom.add_subplot(1, 2, 1, projection="3d")
    drawn = plot.deflection_surface(res, 2, t_max=1.0, ax=surf_ax)
    assert any(isinstance(a, Collection) for a in drawn)
    with pytest.raises(ValueError, match="3D axes"):
        plot.deflection_surface(res, 1, ax=bottom.add_subplot(1, 2, 2))
    for make in (lambda f: plot.joint_torques(res, fig=f), lambda f: plot.dashboard(res, fig=f),
                 lambda f: plot.comparison(runs["rbf"], runs["boundary"], fig=f),
                 lambda f: plot.tip_deflection_comparison(runs["rbf"], runs["boundary"], fig=f)):
        other = plt.figure()
        drawn = make(other)
        assert drawn and isinstance(drawn, list) and other.axes
        plt.close(other)
    assert png_bytes(fig).startswith(PNG)


def test_fig9_draws_each_law_with_one_line_style_in_every_panel(runs):
    fig = plot.comparison(runs["rbf"], runs["boundary"])
    axa, axd, axb = fig.axes[:3]
    styles = {}
    for ax in (axa, axb):
        for line in ax.get_lines():
            label = line.get_label()
            for law in ("RBF", "pure boundary"):
                if law in label and "d =" not in label:
                    styles.setdefault(law, set()).add(line.get_linestyle())
    assert styles["RBF"] == {"-"} and styles["pure boundary"] == {"--"}
    import matplotlib.pyplot as plt
    plt.close(fig)


def test_wrong_axes_and_times_are_refused_naming_the_parameter(runs):
    import matplotlib.pyplot as plt

    res = runs["nominal"]
    fig, ax = plt.subplots()
    with pytest.raises(TypeError, match=r"ax = .* has the wrong type \(Figure\): expected a matplotlib Axes"):
        plot.joint_angles(res, ax=fig)
    for fn in (plot.uncertain_function, plot.joint_torques, plot.dashboard):
        with pytest.raises(TypeError, match=r"fig = .* has the wrong type .*: expected a matplotlib Figure or SubFigure"):
            fn(res, fig=ax)
    for bad in (-1.0, float("nan")):
        with pytest.raises(ValueError, match=r"t_max = .* is out of range: expected a finite time > 0 s"):
            plot.deflection_surface(res, 1, t_max=bad)
    plt.close(fig)
    swapped = plot.comparison(runs["boundary"], runs["rbf"])          # labelled by the runs' own laws
    titles = " ".join(a.get_title() for a in swapped.axes)
    assert "fixed" in titles.split("(c)")[1] and "RBF − RBF" not in " ".join(
        line.get_label() for a in swapped.axes for line in a.get_lines())
    plt.close(swapped)


@pytest.mark.parametrize("kind", ["two_link", "single_link"])
def test_the_animation_says_when_its_payload_path_is_exaggerated(kind, monkeypatch):
    from matplotlib.figure import Figure

    from flexarm.viz import animation

    seen = []
    original = Figure.legend

    def legend(self, *args, **kwargs):
        leg = original(self, *args, **kwargs)
        seen.extend(t.get_text() for t in leg.get_texts())
        return leg

    monkeypatch.setattr(Figure, "legend", legend)
    res = flexarm.Simulator(flexarm.paper_config().replace(**{"plant.kind": kind, "time.duration": 0.02})).run()
    next(animation._frames(res, np.array([0, 1]), 5.0, 40))
    assert "payload path (deflections × 5)" in seen
    seen.clear()
    next(animation._frames(res, np.array([0, 1]), 1.0, 40))
    assert "payload path" in seen
