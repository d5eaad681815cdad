"""The figure of a linear model: :func:`bode`, magnitude and phase of ``LinearModel.frequency_response``
(docs/linear.md).  No simulation happens here."""
from __future__ import annotations

import math
from typing import Any, List, Optional, Sequence, Union

import numpy as np

from ._common import _artists, _own_figure

__all__ = ["bode", "default_frequencies"]

Names = Union[str, Sequence[str], None]


def default_frequencies(model: Any, count: int = 1000, modes: int = 6) -> np.ndarray:
    """``count`` log-spaced angular frequencies (rad/s) from a decade below the model's lowest
    oscillatory pole to twice its ``modes``-th, whole decades at both ends (0.1 to 1e3 rad/s if it has
    none)."""
    if isinstance(count, bool) or not isinstance(count, int) or count < 2:
        raise ValueError(f"count = {count!r} is not valid: expected an integer >= 2")
    if isinstance(modes, bool) or not isinstance(modes, int) or modes < 1:
        raise ValueError(f"modes = {modes!r} is not valid: expected an integer >= 1")
    lam = model.poles()
    top = float(np.max(np.abs(lam))) if lam.size else 0.0
    w = np.sort(np.abs(lam[lam.imag > 1e-9 * max(1.0, top)]))
    if w.size == 0:
        lo, hi = 0.1, 1e3
    else:
        lo = 10.0 ** math.floor(math.log10(w[0] / 10.0))
        hi = 10.0 ** math.ceil(math.log10(2.0 * w[min(modes, w.size) - 1]))
    return np.logspace(math.log10(lo), math.log10(hi), count)


def _unit(out: str, inp: str) -> str:
    if out == inp:
        return "-"
    return f"{out}/({inp})" if " " in inp or "/" in inp else f"{out}/{inp}"


def bode(model: Any, inputs: Names = None, outputs: Names = None, omega: Optional[Any] = None,
         hz: bool = False, fig: Any = None):
    """Bode plot of a :class:`~flexarm.analysis.LinearModel` from ``inputs`` to ``outputs`` (names;
    default: every input and output, which is a lot: select a few): magnitude (log axes, in the
    outputs' units per the inputs') above the phase (degrees, unwrapped), one line per pair, the
    lightly damped poles (ζ < 0.05) as faint vertical lines.  ``omega``: the angular frequencies
    (rad/s; default :func:`default_frequencies`); ``hz=True`` labels the axis in Hz.  Returns the
    figure, or the artists drawn on ``fig=`` (a Figure or SubFigure)."""
    from ..analysis.linear import LinearModel

    if not isinstance(model, LinearModel):
        raise TypeError(f"model has the wrong type ({type(model).__name__}): expected a flexarm.analysis."
                        "LinearModel (flexarm.analysis.linearize(config) or Simulator.linearize())")
    if not isinstance(hz, (bool, np.bool_)):
        raise TypeError(f"hz = {hz!r} has the wrong type: expected True or False")
    sub = model.select(inputs, outputs)
    if not sub.states:
        raise ValueError("the model has no states: nothing to draw")
    w = default_frequencies(sub) if omega is None else np.atleast_1d(np.asarray(omega, dtype=float))
    if w.ndim != 1 or w.size < 2 or not np.all(np.isfinite(w)) or np.any(w <= 0) or np.any(np.diff(w) <= 0):
        raise ValueError(f"omega = {omega!r} is not valid: expected at least two finite, increasing angular "
                         "frequencies > 0 (rad/s)")
    H = sub.frequency_response(w)
    f, own = _own_figure(fig, figsize=(7.5, 5.5))
    ax_m, ax_p = f.subplots(2, 1, sharex=True, gridspec_kw={"height_ratios": (3, 2)})
    x = w / (2 * math.pi) if hz else w
    units = set()
    for i, inp in enumerate(sub.inputs):
        for o, out in enumerate(sub.outputs):
            h = H[o, i]
            label = f"{inp} → {out}" if len(sub.inputs) * len(sub.outputs) > 1 else None
            (line,) = ax_m.loglog(x, np.abs(h), lw=1.2, label=label)
            ax_p.semilogx(x, np.degrees(np.unwrap(np.angle(h))), lw=1.2, color=line.get_color())
            units.add(_unit(sub.output_units[o], sub.input_units[i]))
    lam = sub.poles()
    osc = lam[lam.imag > 0]
    zeta = -osc.real / np.abs(osc)
    for wk in np.abs(osc)[zeta < 0.05]:
        xk = wk / (2 * math.pi) if hz else wk
        if x[0] < xk < x[-1]:
            for ax in (ax_m, ax_p):
                ax.axvline(xk, color="0.85", lw=0.8, zorder=0)
    unit = units.pop() if len(units) == 1 else "output units / input units"
    ax_m.set_ylabel(f"|H| ({unit})")
    ax_p.set_ylabel("phase (deg)")
    ax_p.set_xlabel("frequency (Hz)" if hz else "ω (rad/s)")
    ax_m.set_xlim(x[0], x[-1])
    for ax in (ax_m, ax_p):
        ax.grid(True, which="major", alpha=0.3)
    loop = f"closed with '{sub.law}'" if sub.law else "open loop"
    title = (f"{sub.inputs[0]} → {sub.outputs[0]}" if len(sub.inputs) * len(sub.outputs) == 1
             else f"{len(sub.inputs)} inputs → {len(sub.outputs)} outputs")
    ax_m.set_title(f"{sub.plant}, {loop}: {title}", fontsize=10)
    if len(sub.inputs) * len(sub.outputs) > 1:
        ax_m.legend(fontsize=8, ncol=2)
    if own:
        return f
    arts: List[Any] = _artists(ax_m) + _artists(ax_p)
    return arts
