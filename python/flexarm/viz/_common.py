"""What the figures of every plant share: matplotlib on first use, the artists a call drew, the figure
or axes a caller hands in, and the small numeric helpers of the axes (nice limits, running maxima)."""
from __future__ import annotations

import math
from typing import Any, Callable, Dict, List, Tuple

import numpy as np

__all__: List[str] = []


def _plt():
    import matplotlib.pyplot as plt  # imported on first use: the package itself does not need matplotlib

    return plt

def _artists(ax, before=frozenset()) -> List[Any]:
    """The lines, collections and legends of ax that are not in ``before`` (ids)."""
    from matplotlib.collections import Collection
    from matplotlib.legend import Legend
    from matplotlib.lines import Line2D

    return [a for a in ax.get_children() if id(a) not in before and isinstance(a, (Line2D, Collection, Legend))]

def _time_panel(ax, runs: Any, ylabel: str) -> None:
    """The common finish of a panel over time: its labels, the first run's time span, the legend at the
    lower right, the grid."""
    ax.set_xlabel("time t (s)")
    ax.set_ylabel(ylabel)
    ax.set_xlim(runs[0].t[0], runs[0].t[-1])
    ax.legend(loc="lower right", fontsize="small")
    ax.grid(alpha=0.3)


def _own_figure(fig, **kw):
    """(figure to draw on, whether it is ours): a new constrained-layout figure, or the caller's."""
    if fig is not None:
        from matplotlib.figure import FigureBase

        if not isinstance(fig, FigureBase):
            raise TypeError(f"fig = {fig!r} has the wrong type ({type(fig).__name__}): expected a matplotlib "
                            "Figure or SubFigure (for one axes, the single-panel figures take ax=)")
        return fig, False
    return _plt().figure(layout="constrained", **kw), True

def _check_ax(ax) -> None:
    from matplotlib.axes import Axes

    if not isinstance(ax, Axes):
        raise TypeError(f"ax = {ax!r} has the wrong type ({type(ax).__name__}): expected a matplotlib Axes "
                        "(the multi-panel figures take fig=, a Figure or SubFigure)")

def _t_max_of(res: Any, t_max: Any, active: Any) -> float:
    """The end of a figure's time axis: ``t_max``, checked, or ``active(res)`` (the plant's active time)."""
    if t_max is None:
        return float(active(res))
    value = float(t_max)
    if not (math.isfinite(value) and value > res.t[0]):
        raise ValueError(f"t_max = {t_max!r} is out of range: expected a finite time > {res.t[0]:g} s "
                         "(the run's start), or None for the active time")
    return value

def _nice_ceil(x: float) -> float:
    """The smallest of 1, 1.5, 2, 2.5, 3, 4, 5, 6, 8 times a power of ten that is >= x."""
    if x <= 0:
        return 0.0
    p = 10.0 ** math.floor(math.log10(x))
    for m in (1, 1.5, 2, 2.5, 3, 4, 5, 6, 8, 10):
        if m * p >= x * (1 - 1e-12):
            return m * p
    return 10 * p  # pragma: no cover

def _fmt_s(t: float) -> str:
    return f"{t:.2f} s" if math.isfinite(t) else "never"

def _running_max(y: np.ndarray, window: float, t: np.ndarray) -> np.ndarray:
    """Max of ``y`` over consecutive windows of ``window`` seconds, held over each window."""
    if len(t) < 2:
        return np.asarray(y, dtype=float)
    n = max(1, int(round(window / float(np.median(np.diff(t))))))
    starts = np.arange(0, len(y), n)
    if len(starts) > 1 and len(y) - starts[-1] < n / 2:  # fold a short last window into the one before
        starts = starts[:-1]
    blocks = np.maximum.reduceat(np.asarray(y, dtype=float), starts)
    return np.repeat(blocks, np.diff(np.append(starts, len(y))))


def _drawable(runs: Any, makers: Dict[str, Tuple[Tuple[str, ...], Callable[[], Any]]]) -> Dict[str, Any]:
    """The figures of a set whose fields every run of ``runs`` (one results object, or several) recorded
    (``time.record`` may leave some out), by stem: ``makers`` maps each stem to (the fields it draws, the
    function that draws it)."""
    kept = set.intersection(*[set(r.recorded) for r in (runs if isinstance(runs, (list, tuple)) else [runs])])
    return {stem: make() for stem, (needs, make) in makers.items() if set(needs) <= kept}
