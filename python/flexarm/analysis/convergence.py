"""Convergence studies and an independent ODE oracle.

* :func:`key_outputs`, :func:`grid_convergence`, :func:`time_convergence`, :func:`trajectory_convergence`,
  :class:`Convergence` -- refinement studies with measured orders (:func:`observed_orders`,
  :func:`error_orders`);
* :func:`solve_ivp_reference` -- the NumPy twin's right-hand side integrated by
  :func:`scipy.integrate.solve_ivp` (imported when called), an oracle independent of both time integrators.

The runs use the compiled core :class:`flexarm.Simulator` by default, or any class with the same
interface, e.g. the NumPy twin :class:`flexarm.reference.Simulator`.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Dict, Iterable, List, Optional, Sequence, Tuple, Union

import numpy as np

from ..config import Config
from ..plants import DEFAULT_PLANT, PLANTS, get_plant
from ..results import Results


def _default_simulator() -> type:
    """The compiled core's :class:`flexarm.Simulator` (imported on first use)."""
    from ..simulator import Simulator

    return Simulator

# =====================================================================================================
# 2. Convergence studies
# =====================================================================================================
def observed_orders(values: Union[Sequence[float], np.ndarray], ratio: Union[float, Sequence[float]] = 2.0) -> np.ndarray:
    """Orders from successive differences of values under refinement by ``ratio`` (no exact value needed).

    p_i = log(|v_i - v_{i+1}| / |v_{i+1} - v_{i+2}|) / log(r_i), one per triple of consecutive values;
    r_i is the refinement ratio between steps i+1 and i+2 (a scalar, or one ratio per step pair).
    NaN where a difference is exactly zero.
    """
    v = np.asarray(values, dtype=float)
    d = np.abs(np.diff(v))
    r = np.broadcast_to(np.asarray(ratio, dtype=float), (max(v.size - 1, 0),))
    with np.errstate(divide="ignore", invalid="ignore"):
        p = np.log(d[:-1] / d[1:]) / np.log(r[1:])
    return np.where(np.isfinite(p), p, np.nan)


def error_orders(errors: Union[Sequence[float], np.ndarray], steps: Sequence[float]) -> np.ndarray:
    """Orders from errors against a reference: p_i = log(e_i / e_{i+1}) / log(s_i / s_{i+1})."""
    e = np.asarray(errors, dtype=float)
    s = np.asarray(steps, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        p = np.log(e[:-1] / e[1:]) / np.log(s[:-1] / s[1:])
    return np.where(np.isfinite(p), p, np.nan)


def peak(t: np.ndarray, y: np.ndarray) -> Tuple[float, float]:
    """(max |y|, its time), refined by the parabola through the largest record and its neighbours.

    Records must be uniformly spaced in time; at the ends of the series no refinement is made.
    """
    a = np.abs(np.asarray(y, dtype=float))
    k = int(np.argmax(a))
    if 0 < k < a.size - 1:
        y0, y1, y2 = a[k - 1], a[k], a[k + 1]
        curv = y0 - 2.0 * y1 + y2
        if curv < 0.0:
            d = 0.5 * (y0 - y2) / curv
            return float(y1 - 0.25 * (y0 - y2) * d), float(t[k] + d * (t[k + 1] - t[k]))
    return float(a[k]), float(t[k])


def settling_time(t: np.ndarray, y: np.ndarray, target: float, band: float = 0.02) -> float:
    """Time after which |y - target| <= band |target| holds for good, linearly interpolated.

    The crossing of the band edge between the last record outside the band and the next one is found
    by linear interpolation of y - target (so the result does not jump by whole record intervals
    under refinement).  ``t[0]`` if y is always within the band; NaN if it is outside at the end.
    """
    e = np.asarray(y, dtype=float) - target
    level = band * abs(target)
    outside = np.flatnonzero(~(np.abs(e) <= level))
    if outside.size == 0:
        return float(t[0])
    k = int(outside[-1])
    if k == e.size - 1:
        return float("nan")
    edge = level if e[k] > 0 else -level
    frac = (e[k] - edge) / (e[k] - e[k + 1])
    return float(t[k] + frac * (t[k + 1] - t[k]))


def _analysis_of(res: Any) -> Any:
    """The analysis module of the plant of a run (``Plant.analysis``)."""
    return get_plant(res.config.kind if res.config is not None else getattr(res, "PLANT")).analysis


def _signal(res: Results, name: str) -> np.ndarray:
    """A recorded scalar signal by name, the plant's (``Plant.analysis.signal``): theta1, theta2, tip1,
    tip2, f1, f2, a, a_hat, V of the two-link arm; theta, dtheta, tip, tip_velocity, tau, f, m_hat, E, V
    of the single link."""
    return _analysis_of(res).signal(res, name)


def _outputs_of(config: Config, outputs: Optional[Iterable[str]]) -> Tuple[str, ...]:
    return tuple(outputs) if outputs is not None else tuple(get_plant(config.kind).key_outputs)


def key_outputs(res: Results, outputs: Optional[Iterable[str]] = None, band: float = 0.02) -> Dict[str, float]:
    """Scalar outputs of a run, by name: the plant's (``Plant.analysis.key_outputs``).

    The two-link arm's: ``peak_tip_deflection_1``/``_2`` (max |u_i(L_i)|, :func:`peak`),
    ``peak_tip_time_1``/``_2``, ``settling_time_theta1``/``_theta2`` (2 % band by default,
    :func:`settling_time`), ``a_hat_final`` (â at the last record), and ``<signal>@<time>`` for any
    signal of :func:`_signal` linearly interpolated at a time (e.g. ``"theta2@1.0"``); default
    :data:`KEY_OUTPUTS`.  The single link's: ``peak_tip_deflection``, ``peak_tip_time``,
    ``settling_time_theta``, ``m_hat_final`` and ``<signal>@<time>``.
    """
    analysis = _analysis_of(res)
    names = tuple(get_plant(res.config.kind if res.config is not None else getattr(res, "PLANT")).key_outputs
                  if outputs is None else outputs)
    own = analysis.key_outputs(res, [name for name in names if "@" not in name], band)
    out: Dict[str, float] = {}
    for name in names:
        if "@" in name:   # any plant's signal at a time, interpolated
            signal, _, at = name.partition("@")
            out[name] = float(np.interp(float(at), res.t, _signal(res, signal)))
        else:
            out[name] = own[name]
    return out


#: The default plant's key outputs (the two-link arm's, docs/model.md §7, the paper's Figures 3-8); every
#: plant's are its registry entry's ``Plant.key_outputs`` (also here as ``<KIND>_KEY_OUTPUTS``).
KEY_OUTPUTS: Tuple[str, ...] = get_plant(DEFAULT_PLANT).key_outputs


def __getattr__(name: str) -> Any:
    """``<KIND>_KEY_OUTPUTS``: a plant's key outputs by name (as earlier versions named the second plant's)."""
    for kind in PLANTS:
        if name == f"{kind.upper()}_KEY_OUTPUTS":
            return get_plant(kind).key_outputs
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


@dataclass(frozen=True)
class Convergence:
    """A refinement study: one row per step size, one column per output.

    ``parameter`` is the refined field (``"grid.dx"`` or ``"time.dt"``), ``steps`` its values (coarse to
    fine), ``values[name]`` the outputs per step and, for a study against a reference run,
    ``errors[name]`` the errors per step (``None`` otherwise).  ``ratios`` are the actual refinement
    ratios between consecutive steps (for the grid: of the cell widths h1, h2).
    """

    parameter: str
    steps: Tuple[float, ...]
    values: Dict[str, np.ndarray]
    errors: Optional[Dict[str, np.ndarray]] = None
    ratios: Tuple[float, ...] = ()
    info: Dict[str, Any] = field(default_factory=dict)

    def orders(self) -> Dict[str, np.ndarray]:
        """Measured orders per output: :func:`error_orders` with a reference, else :func:`observed_orders`."""
        if self.errors is not None:
            return {k: error_orders(e, self.steps) for k, e in self.errors.items()}
        ratios = self.ratios or tuple(a / b for a, b in zip(self.steps[:-1], self.steps[1:]))
        return {k: observed_orders(v, ratios) for k, v in self.values.items()}

    def table(self) -> str:
        """The study as text: values (or errors) per step, then the measured orders."""
        data = self.errors if self.errors is not None else self.values
        names = list(data)
        head = f"{self.parameter:>12} " + " ".join(f"{n:>22}" for n in names)
        lines = [("errors against the reference" if self.errors is not None else "values"), head]
        for i, s in enumerate(self.steps):
            lines.append(f"{s:>12.6g} " + " ".join(f"{data[n][i]:>22.12g}" for n in names))
        orders = self.orders()
        for i in range(len(next(iter(orders.values()), []))):
            lines.append(f"{'order':>12} " + " ".join(f"{orders[n][i]:>22.3f}" for n in names))
        return "\n".join(lines)


def _run(config: Config, simulator: Optional[type]) -> Results:
    """Run a configuration to its duration with the given simulator class (default: the compiled core),
    recording every field whatever its time.record (the studies' outputs read several)."""
    cls = simulator or _default_simulator()
    if config.time.record != ("all",):
        config = config.replace(**{"time.record": ["all"]})
    return cls(config).run()


def grid_convergence(config: Config, dxs: Sequence[float] = (0.06, 0.03, 0.015),
                     outputs: Optional[Iterable[str]] = None, record_every: Optional[float] = 1e-3,
                     simulator: Optional[type] = None) -> Convergence:
    """Key outputs of the configuration's run on each grid spacing ``dx`` (coarse to fine).

    Everything else (dt, integrator, duration) is the configuration's; ``record_every`` (s) sets a
    common, fine recording interval so that peaks and settling times are interpolated well (``None``
    keeps the configuration's).  Orders come from successive differences (:func:`observed_orders`) with
    the refinement ratio of h1 (``info["h1"]``, ``info["h2"]`` give both links' actual widths; for
    L2 = 0.8 m, h2 is not exactly halved when dx is; the single link: ``info["h"]``).
    """
    outputs = _outputs_of(config, outputs)
    rows, widths = [], []
    plant = get_plant(config.kind)
    for dx in dxs:
        changes: Dict[str, Any] = {"grid.dx": float(dx)}
        if record_every is not None:
            changes["time.record_every"] = float(record_every)
        cfg = config.replace(**changes)
        widths.append(tuple(cfg.grid.spacing(length) for length in plant.lengths(cfg)))
        rows.append(key_outputs(_run(cfg, simulator), outputs))
    values = {n: np.array([r[n] for r in rows]) for n in outputs}
    h1 = [w[0] for w in widths]
    ratios = tuple(a / b for a, b in zip(h1[:-1], h1[1:]))
    names = ("h1", "h2") if len(widths[0]) == 2 else ("h",)
    return Convergence("grid.dx", tuple(float(d) for d in dxs), values, None, ratios,
                       {name: tuple(w[i] for w in widths) for i, name in enumerate(names)})


def time_convergence(config: Config, dts: Sequence[float], integrator: Optional[str] = None,
                     outputs: Optional[Iterable[str]] = None, record_every: Optional[float] = 2e-3,
                     simulator: Optional[type] = None) -> Convergence:
    """Key outputs of the configuration's whole run for each time step ``dt`` (coarse to fine).

    ``integrator`` overrides ``time.integrator``; ``record_every`` (s) must be a multiple of every dt
    (the configuration rejects it otherwise); ``None`` keeps the configuration's.  The explicit
    scheme refuses a dt above its stability limit.
    """
    outputs = _outputs_of(config, outputs)
    rows = []
    for dt in dts:
        changes: Dict[str, Any] = {"time.dt": float(dt)}
        if integrator is not None:
            changes["time.integrator"] = integrator
        if record_every is not None:
            changes["time.record_every"] = float(record_every)
        rows.append(key_outputs(_run(config.replace(**changes), simulator), outputs))
    values = {n: np.array([r[n] for r in rows]) for n in outputs}
    return Convergence("time.dt", tuple(float(d) for d in dts), values)


def trajectory_convergence(config: Config, dts: Sequence[float], integrator: Optional[str] = None,
                           horizon: float = 0.05, reference_dt: Optional[float] = None,
                           reference_integrator: str = "trapezoidal",
                           signals: Optional[Sequence[str]] = None,
                           record_every: float = 1e-3,
                           simulator: Optional[type] = None) -> Convergence:
    """Errors of signals at fixed times over a short horizon against a run at a much smaller step.

    Each dt (and the reference, at ``reference_dt``, default min(dts)/32, with
    ``reference_integrator``) runs the configuration for ``horizon`` seconds, recorded every
    ``record_every`` seconds; the error of a signal is the largest difference to the reference over the
    records.  Over a short horizon the flexible modes excited by the t = 0 step (docs/model.md §7 note) have
    not yet accumulated the phase errors that blur whole-run outputs, so the integrators' own orders
    show: ``values`` hold the signals at the last record, ``errors`` the errors.
    """
    signals = tuple(get_plant(config.kind).analysis.TRAJECTORY_SIGNALS if signals is None else signals)
    ref_dt = float(reference_dt) if reference_dt is not None else min(dts) / 32.0
    base = config.replace(**{"time.duration": float(horizon), "time.record_every": float(record_every)})

    def run(dt: float, integ: Optional[str]) -> Results:
        """The short run at step dt with integrator integ (None: the configuration's)."""
        changes: Dict[str, Any] = {"time.dt": float(dt)}
        if integ is not None:
            changes["time.integrator"] = integ
        return _run(base.replace(**changes), simulator)

    ref = run(ref_dt, reference_integrator)
    errors: Dict[str, List[float]] = {s: [] for s in signals}
    values: Dict[str, List[float]] = {s: [] for s in signals}
    for dt in dts:
        res = run(dt, integrator)
        if res.t.shape != ref.t.shape:
            raise ValueError(f"dt = {dt!r} does not give the reference's record times")
        for s in signals:
            y, y_ref = _signal(res, s), _signal(ref, s)
            errors[s].append(float(np.max(np.abs(y - y_ref))))
            values[s].append(float(y[-1]))
    return Convergence("time.dt", tuple(float(d) for d in dts),
                       {s: np.array(v) for s, v in values.items()},
                       {s: np.array(e) for s, e in errors.items()},
                       info={"reference_dt": ref_dt, "reference_integrator": reference_integrator,
                             "horizon": float(horizon)})


# =====================================================================================================
# 5. An independent oracle: the NumPy twin's right-hand side under scipy.integrate.solve_ivp
# =====================================================================================================
def solve_ivp_reference(config: Config, horizon: float, times: Optional[np.ndarray] = None,
                        method: str = "Radau", rtol: float = 1e-10, atol: float = 1e-13) -> Any:
    """Integrate ẏ = F(y) of the plant's NumPy twin (:func:`flexarm.reference.rhs` for the two-link arm) from
    the initial state.

    Uses :func:`scipy.integrate.solve_ivp` (default Radau, an implicit Runge-Kutta method of order 5,
    with the twin's finite-difference Jacobian) on [0, horizon], evaluated at ``times`` (default: every
    millisecond).  Neither of the simulator's integrators is involved.  Returns scipy's result
    (``.t``, ``.y`` of shape (n_state, len(times)), ``.status``, ``.nfev``) with ``.layout`` added.
    """
    from scipy.integrate import solve_ivp

    reference = get_plant(config.kind).twin  # the plant's NumPy twin (imported on first use)

    model = reference.build_model(config)
    y0 = reference.initial_state(model)
    if times is None:
        times = np.linspace(0.0, horizon, int(round(horizon / 1e-3)) + 1)
    analysis = get_plant(config.kind).analysis

    def fun(t: float, y: np.ndarray) -> np.ndarray:
        """ẏ = F(t, y) of the NumPy twin."""
        return analysis.twin_rhs(reference, model, y, t)

    def jac(t: float, y: np.ndarray) -> np.ndarray:
        """The twin's Jacobian dF/dy (forward differences, docs/model.md §6)."""
        return analysis.twin_jacobian(reference, model, y, t)

    with np.errstate(under="ignore"):   # Radau's minimum step, nextafter(0) - 0, underflows by design
        sol = solve_ivp(fun, (0.0, float(horizon)), y0, method=method,
                        t_eval=np.asarray(times, float), rtol=rtol, atol=atol, jac=jac)
    if sol.status != 0:
        raise RuntimeError(f"solve_ivp ({method}) failed: {sol.message}")
    sol.layout = reference.state_layout(model)
    return sol
