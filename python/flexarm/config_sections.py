"""The configuration sections every plant shares: target, grid, time, control, disturbance and linear.

* :class:`TargetConfig` -- the desired joint angles, (30) and (80), and the reference profile;
* :class:`GridConfig` -- the finite-difference grid spacing;
* :class:`TimeConfig` -- the time integrator, step, duration and recording interval;
* :class:`ControlConfig` -- sampled-data control: period, measurement noise, velocity estimates, saturation;
* :class:`DisturbanceConfig` -- the disturbances the plant receives and no law sees;
* :class:`LinearConfig` -- the matrices of the built-in linear law (``controller.kind = "linear"``).

The plant's own sections ([plant], [controller]) are in its folder, ``flexarm/plants/<kind>/config.py``;
:class:`flexarm.config.Config` holds them all.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, make_dataclass
from typing import Any, ClassVar, Dict, Mapping, Tuple

from .config_fields import (_FINITE, _NONNEGATIVE, _POSITIVE, BlockTable, Choice, ConfigError, Integer, Matrix,
                            NameList, Params, Real, Schedule, Vector, _fmt, _message, _param, _Section, _suggest)


#: Allowed values of ``time.integrator`` (docs/model.md §6).
INTEGRATORS: Tuple[str, ...] = ("trapezoidal", "explicit", "adaptive", "radau", "dop853")
#: The error-controlled schemes: steps of their own (time.rtol, atol, max_step), records by dense output.
ERROR_CONTROLLED: Tuple[str, ...] = ("adaptive", "radau", "dop853")
#: dop853's stability interval on the imaginary axis: its steps average h |lambda| of about this on the
#: fastest (almost undamped) closed-loop mode where stability holds them (tests/test_dop853.py computes it
#: from the tableau; on the negative real axis the interval is 6.39).
DOP853_STABILITY = 5.96
#: Reference profiles and velocity estimates of sampled-data control.
PROFILES: Tuple[str, ...] = ("step", "quintic")
VELOCITIES: Tuple[str, ...] = ("exact", "backward")
#: Most steps one run may take (duration / dt), as in the core.
MAX_STEPS = 1e11
#: Fewest and most cells allowed on either link.
MIN_CELLS = 4
MAX_CELLS = 5000
#: Relative tolerance with which ``time.record_every`` must be an integer multiple of ``time.dt``.
RECORD_TOLERANCE = 1e-9


@dataclass(frozen=True)
class TargetConfig(_Section):
    """Desired joint angles of the regulation problem (30); defaults from (80)."""

    _section = "target"

    theta1d: float = _param(0.5, "rad", "θ₁d", "desired absolute angle of joint 1, (30), (80)",
                            _FINITE)
    theta2d: float = _param(1.0, "rad", "θ₂d",
                            "desired angle of joint 2 relative to link 1, (30), (80)", _FINITE)
    profile: str = _param("step", "–", "–",
                          "reference: 'step' (the paper's set-point, (30)) or 'quintic' (from the "
                          "initial angles to the targets over ramp_time, no t = 0 torque step)",
                          Choice(PROFILES))
    ramp_time: float = _param(1.0, "s", "T_r", "duration of the quintic reference", _POSITIVE)


@dataclass(frozen=True)
class GridConfig(_Section):
    """Finite-difference grid: link i gets N_i = floor(L_i/dx + 0.5) cells of width h_i = L_i/N_i.

    ``N1``, ``N2``, ``h1``, ``h2`` need the link lengths, so they are available on ``cfg.grid``
    (and as ``cfg.N1`` ...) once the grid belongs to a :class:`Config`; a standalone grid answers
    :meth:`cells` and :meth:`spacing` for a given length.
    """

    _section = "grid"

    dx: float = _param(0.06, "m", "Δx",
                       "target grid spacing; N_i = floor(L_i/dx + 0.5) cells per link",
                       _POSITIVE)

    def cells(self, length: float) -> int:
        """Number of cells on a link of the given length: floor(length/dx + 0.5)."""
        n = length / self.dx + 0.5
        return int(math.floor(n)) if n < 1e9 else 10 ** 9   # (validation refuses anything above MAX_CELLS)

    def spacing(self, length: float) -> float:
        """Cell width on a link of the given length: length / cells(length)."""
        return length / self.cells(length)

    def _lengths(self) -> Tuple[float, float]:
        """(L1, L2) of the owning Config; AttributeError for a standalone grid."""
        try:
            return self.__dict__["_link_lengths"]
        except KeyError:
            raise AttributeError(
                "the derived grid (N1, N2, h1, h2) needs the link lengths: read it from a Config "
                "(cfg.grid.N1 or cfg.N1), or use GridConfig.cells(L) / GridConfig.spacing(L)"
            ) from None

    @property
    def N1(self) -> int:
        """Cells on link 1 (needs the owning Config's L1)."""
        return self.cells(self._lengths()[0])

    @property
    def N2(self) -> int:
        """Cells on link 2 (needs the owning Config's L2)."""
        return self.cells(self._lengths()[1])

    @property
    def h1(self) -> float:
        """Cell width on link 1, L1/N1 (m)."""
        return self.spacing(self._lengths()[0])

    @property
    def h2(self) -> float:
        """Cell width on link 2, L2/N2 (m)."""
        return self.spacing(self._lengths()[1])


#: time.newton: the trapezoidal rule's Newton stopping tests (docs/model.md §6).
NEWTON_STOPS = ("fixed", "scaled")


@dataclass(frozen=True)
class TimeConfig(_Section):
    """Time integration: scheme, step, duration, recording interval, Newton tolerance (docs/model.md §6).

    ``record_every`` must be a positive integer multiple of ``dt`` (relative tolerance
    :data:`RECORD_TOLERANCE`) and at most ``duration``; ``duration`` must be at least ``dt``.
    """

    _section = "time"

    integrator: str = _param("trapezoidal", "–", "–",
                             "time integrator: 'trapezoidal' (implicit, A-stable), 'explicit' "
                             "(symplectic Euler, step limited by stability), 'adaptive' (TR-BDF2, "
                             "second order, L-stable, error-controlled steps), 'radau' (Radau IIA, "
                             "fifth order, L-stable, error-controlled steps) or 'dop853' (Dormand-Prince, "
                             "eighth order, explicit, error-controlled steps limited by stability)",
                             Choice(INTEGRATORS))
    dt: float = _param(5e-4, "s", "Δt", "time step (error-controlled schemes: the first step, and the grid on "
                       "which records, control periods and payload changes lie)", Real(lo=0.0, hi=0.1))
    duration: float = _param(15.0, "s", "T", "simulated time, at least dt", _POSITIVE)
    record_every: float = _param(5e-3, "s", "Δtᵣ",
                                 "recording interval, a positive integer multiple of dt",
                                 _POSITIVE)
    newton_tol: float = _param(1e-10, "–", "tol",
                               "Newton tolerance, max|Δy| <= tol (1 + max|y|) (trapezoidal)",
                               Real(lo=0.0, hi=1e-3))
    newton: str = _param("fixed", "–", "–",
                         "Newton's stopping test (trapezoidal): 'fixed' (newton_tol) or 'scaled' (each "
                         "component's remaining error below 0.1 of its own local error estimate, "
                         "dt/12 |F(n+1) - 2 F(n) + F(n-1)|; newton_tol the floor)", Choice(NEWTON_STOPS))
    memory_limit: float = _param(4e9, "bytes", "–",
                                 "most memory the records of one run may take (checked before the run)",
                                 _POSITIVE)
    rtol: float = _param(1e-5, "–", "rtol", "relative error per step (error-controlled schemes)",
                         Real(lo=1e-12, hi=0.1, lo_strict=False))
    atol: float = _param(1e-6, "state units", "atol", "absolute error per step (error-controlled schemes); at "
                         "least 1e-14: the components at rest (zero) are held to it, below it to less than "
                         "round-off", Real(lo=1e-14, hi=1.0, lo_strict=False))
    max_step: float = _param(math.inf, "s", "Δt_max", "largest step (error-controlled schemes; inf: none)",
                             Real(lo=0.0, allow_inf=True))
    rtol_blocks: Params = _param(Params(), "–", "rtol_b",
                                 "rtol of named state blocks (error-controlled schemes), e.g. {v1 = 1e-3}: a "
                                 "block named here uses its own, the rest time.rtol (a block inside another "
                                 "named one, theta inside q, takes its own)",
                                 BlockTable(lo=1e-12, hi=0.1, lo_strict=False))
    atol_blocks: Params = _param(Params(), "state units", "atol_b",
                                 "atol of named state blocks (error-controlled schemes), in the block's units, "
                                 "e.g. {v1 = 1e-2, v2 = 1e-2}: the rest uses time.atol",
                                 BlockTable(lo=1e-14, hi=1.0, lo_strict=False))
    record: Tuple[str, ...] = _param(("all",), "–", "–",
                                     "the record fields a run keeps: 'all', or names of the plant's fields "
                                     "(Results.FIELDS: 'theta', 'tip', ...) and groups ('inputs': tau and f); "
                                     "t is always kept", NameList(min_items=1))

    def _check(self) -> None:
        """``duration >= dt`` and at most MAX_STEPS steps; ``record_every`` a multiple of ``dt`` and at
        most ``duration``."""
        if self.duration < self.dt:
            raise ConfigError(_message("time.duration", self.duration, "is out of range",
                                       f"duration >= dt = {_fmt(self.dt)} s", "simulated time"),
                              "time.duration")
        steps = self.duration / self.dt
        if not steps <= MAX_STEPS:
            raise ConfigError(_message("time.duration", self.duration, f"is out of range ({_fmt(steps)} steps)",
                                       f"at most {_fmt(MAX_STEPS)} steps of time.dt = {_fmt(self.dt)} s, i.e. "
                                       f"duration <= {_fmt(MAX_STEPS * self.dt)} s", "simulated time"),
                              "time.duration")
        if self.integrator in ERROR_CONTROLLED and not self.duration / self.max_step <= MAX_STEPS:
            raise ConfigError(_message("time.max_step", self.max_step, "is out of range",
                                       f"max_step >= duration / {_fmt(MAX_STEPS)} = {_fmt(self.duration / MAX_STEPS)} s "
                                       f"(at most {_fmt(MAX_STEPS)} steps per run)", "largest step"), "time.max_step")
        if not math.isfinite(self.record_every / self.dt):
            raise ConfigError(_message("time.record_every", self.record_every, "is out of range",
                                       f"record_every <= duration = {_fmt(self.duration)} s",
                                       "recording interval"), "time.record_every")
        n = round(self.record_every / self.dt)
        if n < 1 or abs(self.record_every - n * self.dt) > RECORD_TOLERANCE * self.record_every:
            raise ConfigError(_message(
                "time.record_every", self.record_every,
                f"is not a multiple of time.dt = {_fmt(self.dt)} s",
                f"record_every = n dt for an integer n >= 1 (relative tolerance "
                f"{_fmt(RECORD_TOLERANCE)}), e.g. {_fmt(max(n, 1) * self.dt)} s",
                "recording interval"), "time.record_every")
        if self.record_every > self.duration:
            raise ConfigError(_message("time.record_every", self.record_every, "is out of range",
                                       f"record_every <= duration = {_fmt(self.duration)} s",
                                       "recording interval"), "time.record_every")

    @property
    def record_stride(self) -> int:
        """Steps between records, round(record_every / dt)."""
        return int(round(self.record_every / self.dt))


#: The [control] fields only sampled control uses (noise, actuator limits, backward differences): a
#: continuous loop (control.period = 0) keeps their defaults.
NOISE_FIELDS = ("noise_angle", "noise_rate", "noise_deflection", "noise_velocity", "noise_curvature", "noise_shear")
SAMPLED_ONLY = NOISE_FIELDS + ("tau_max", "f_max", "velocity")


@dataclass(frozen=True)
class ControlConfig(_Section):
    """Sampled-data control: control period with a zero-order hold, measurement noise, velocity
    estimates ("measured or calculated by the backward difference", Section 3.1) and actuator
    saturation.  The defaults (period 0, no noise, exact rates, no limits) are the paper's
    continuous-time law.  Noise, backward differences and actuator limits act on the sampled
    measurements and inputs, so they need a control period.
    """

    _section = "control"

    period: float = _param(0.0, "s", "T_c", "control period (zero-order hold); 0 = continuous-time "
                           "control; otherwise a positive integer multiple of time.dt", _NONNEGATIVE)
    velocity: str = _param("exact", "–", "–", "rates the controller reads: 'exact', or 'backward' "
                           "differences of the sampled angles and tip deflections", Choice(VELOCITIES))
    noise_angle: float = _param(0.0, "rad", "σ_θ", "std of the noise on the joint angles θ1, θ2 (single "
                                "link: θ)", _NONNEGATIVE)
    noise_rate: float = _param(0.0, "rad/s", "σ_θ̇", "std of the noise on the joint rates θ̇1, θ̇2 (single "
                               "link: θ̇)", _NONNEGATIVE)
    noise_deflection: float = _param(0.0, "m", "σ_u", "std of the noise on the tip deflections u1(L1), "
                                     "u2(L2) (single link: w(L))", _NONNEGATIVE)
    noise_velocity: float = _param(0.0, "m/s", "σ_ż", "std of the noise on the tip velocities ż1E, ż2E "
                                   "(single link: ẏ(L))", _NONNEGATIVE)
    noise_curvature: float = _param(0.0, "1/m", "σ_u''", "std of the noise on the curvatures u''(0), "
                                    "u''(L) (single link: w''(0), w''(L))", _NONNEGATIVE)
    noise_shear: float = _param(0.0, "1/m²", "σ_u'''", "std of the noise on the shears u'''(L), u2'''(0) "
                                "(single link: w'''(L))", _NONNEGATIVE)
    seed: int = _param(0, "–", "–", "seed of the measurement noise", Integer(lo=0, hi=2 ** 63 - 1))
    tau_max: float = _param(math.inf, "N m", "τ_max", "joint (hub) torque limit |τ_i| <= tau_max (inf: none)",
                            Real(lo=0.0, allow_inf=True))
    f_max: float = _param(math.inf, "N", "f_max", "tip force limit |f_i| <= f_max (inf: none)",
                          Real(lo=0.0, allow_inf=True))

    def _check(self) -> None:
        """Noise and backward differences are sampled: they need period > 0."""
        if self.period == 0:
            for name in NOISE_FIELDS:
                if getattr(self, name) > 0:
                    raise ConfigError(_message(f"control.{name}", getattr(self, name), "is out of range",
                                               "0 unless control.period > 0 (noise is sampled)",
                                               "measurement noise"), f"control.{name}")
            for name in ("tau_max", "f_max"):
                if getattr(self, name) != math.inf:
                    raise ConfigError(_message(f"control.{name}", getattr(self, name), "is out of range",
                                               "inf unless control.period > 0 (saturation acts on the "
                                               "sampled inputs)", "actuator limit"), f"control.{name}")
            if self.velocity == "backward":
                raise ConfigError("control.velocity = 'backward' needs a control period: "
                                  "set control.period > 0", "control.velocity")

    @property
    def sampled(self) -> bool:
        """Whether the controller runs at a control period (zero-order hold)."""
        return self.period > 0


DISTURBANCE_KINDS: Tuple[str, ...] = ("none", "constant", "step", "sine", "noise", "series")
#: Components of a "noise" disturbance (the core's kNoiseComponents).
NOISE_COMPONENTS = 32
#: The channels a disturbance acts on: the joint torques, the tip forces, a load along each link.
DISTURBANCE_CHANNELS: Tuple[str, ...] = ("tau1", "tau2", "f1", "f2", "q1", "q2")


class _DisturbanceSection(_Section):
    """What every plant's [disturbance] section shares: its channels (:attr:`CHANNELS`), each with the fields
    :attr:`CHANNEL_FIELDS` (``<channel>_kind``, ``<channel>_amplitude``, ...), writable as sub-tables."""

    _section = "disturbance"
    #: The channels of the plant, in its order.
    CHANNELS: ClassVar[Tuple[str, ...]] = ()
    #: The fields of one channel, as written in a ``[disturbance.<channel>]`` sub-table.
    CHANNEL_FIELDS: ClassVar[Tuple[str, ...]] = ("kind", "amplitude", "frequency", "phase", "time", "seed", "series",
                                                 "shape")

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Any:
        """As :meth:`_Section.from_dict`; a channel may also be a sub-table of its fields without the
        prefix (``{"f2": {"kind": "sine", ...}}`` for ``f2_kind = "sine"``, ...)."""
        return super().from_dict(cls.flatten(d))

    @classmethod
    def flatten(cls, d: Any) -> Any:
        """The mapping with each channel sub-table (``{"f2": {"kind": ...}}``) as flat fields
        (``{"f2_kind": ...}``); anything else as it is. A table under a name that is not a channel is
        refused with the closest channel."""
        channels = cls.CHANNELS
        if not isinstance(d, Mapping):
            return d
        for key, value in d.items():
            if isinstance(value, Mapping) and key not in channels:
                close = _suggest(str(key), channels)
                hint = f"did you mean [disturbance.{close}]?" if close else \
                    "the channels are " + ", ".join(channels)
                raise ConfigError(f"unknown channel 'disturbance.{key}'; {hint}", f"disturbance.{key}")
        if not any(isinstance(d.get(ch), Mapping) for ch in channels):
            return d
        flat: Dict[str, Any] = {k: v for k, v in d.items() if not (k in channels and isinstance(v, Mapping))}
        for ch in channels:
            table = d.get(ch)
            if not isinstance(table, Mapping):
                continue
            for key, value in table.items():
                if key not in cls.CHANNEL_FIELDS:
                    close = _suggest(str(key), cls.CHANNEL_FIELDS)
                    hint = f"did you mean '{close}'?" if close else "valid keys are " + ", ".join(cls.CHANNEL_FIELDS)
                    raise ConfigError(f"unknown key 'disturbance.{ch}.{key}'; {hint}", f"disturbance.{ch}.{key}")
                name = f"{ch}_{key}"
                if name in flat:
                    raise ConfigError(f"disturbance.{name} is given twice: as {name} and in [disturbance.{ch}] "
                                      f"as {key}; keep one", f"disturbance.{name}")
                flat[name] = value
        return flat

    def active(self) -> Tuple[str, ...]:
        """The channels that act: a kind other than "none" and a nonzero amplitude."""
        return tuple(ch for ch in self.CHANNELS
                     if getattr(self, f"{ch}_kind") != "none" and getattr(self, f"{ch}_amplitude") != 0.0)

    def check_time_step(self, dt: float) -> None:
        """The rules between the channels and the time step ``dt`` (Config checks them): a 'sine' or
        'noise' frequency the step can represent, a 'noise' bandwidth, a 'series' of at least two pairs and a
        nonzero scale, a shape of 0 or at least 2 pairs, no series unless the kind is 'series'."""
        nyquist = 0.5 / dt
        dist = self
        for ch in dist.CHANNELS:
            kind, amp = getattr(dist, f"{ch}_kind"), getattr(dist, f"{ch}_amplitude")
            f, series = getattr(dist, f"{ch}_frequency"), getattr(dist, f"{ch}_series")
            active = kind != "none" and amp != 0.0
            if kind in ("sine", "noise") and active and not f <= nyquist:  # what the time step can represent
                raise ConfigError(_message(
                    f"disturbance.{ch}_frequency", f, "is out of range",
                    f"{ch}_frequency <= 1/(2 time.dt) = {_fmt(nyquist)} Hz (the time step's Nyquist frequency)",
                    f"frequency of a '{kind}' disturbance"), f"disturbance.{ch}_frequency")
            if kind == "noise" and active and not f > 0:
                raise ConfigError(_message(f"disturbance.{ch}_frequency", f, "is out of range",
                                           f"{ch}_frequency > 0 Hz", "the bandwidth of a 'noise' disturbance"),
                                  f"disturbance.{ch}_frequency")
            if kind == "noise" and amp < 0:
                raise ConfigError(_message(f"disturbance.{ch}_amplitude", amp, "is out of range",
                                           f"{ch}_amplitude >= 0", "the standard deviation of a 'noise' disturbance"),
                                  f"disturbance.{ch}_amplitude")
            if kind == "series" and len(series) < 2:
                raise ConfigError(_message(f"disturbance.{ch}_series", list(series), "is too short",
                                           "at least 2 [t, value] pairs for kind 'series'", "a time series"),
                                  f"disturbance.{ch}_series")
            if kind == "series" and amp == 0.0:
                raise ConfigError(_message(f"disturbance.{ch}_amplitude", amp, "is out of range",
                                           "nonzero for kind 'series' (it scales the series: 1 takes it as given)",
                                           "scale of the series"), f"disturbance.{ch}_amplitude")
            shape = getattr(dist, f"{ch}_shape", ())
            if len(shape) == 1:
                raise ConfigError(_message(f"disturbance.{ch}_shape", [list(r) for r in shape], "is too short",
                                           "empty (uniform) or at least 2 [x/L, factor] pairs", "the load's shape"),
                                  f"disturbance.{ch}_shape")
            if kind != "series" and series:
                raise ConfigError(_message(f"disturbance.{ch}_series", [list(r) for r in series], "is not used",
                                           f"empty unless {ch}_kind = 'series' (it is {kind!r})", "a time series"),
                                  f"disturbance.{ch}_series")


def disturbance_section(class_name: str, channels: Tuple[Tuple[str, str, str, str, bool], ...], doc: str) -> type:
    """A plant's [disturbance] section class: for each channel ``(name, unit, symbol, words, shaped)`` the
    fields ``<name>_kind``, ``_amplitude``, ``_frequency``, ``_phase``, ``_time``, ``_seed``, ``_series``
    (and ``_shape`` for a load along a link), described with ``words`` ("the hub torque")."""
    fields: list = []
    for ch, unit, symbol, words, shaped in channels:
        fields += [
            (f"{ch}_kind", str, _param("none", "–", "–", f"time course of the disturbance on {words}: 'none', "
                                       "'constant', 'step', 'sine', 'noise' or 'series'", Choice(DISTURBANCE_KINDS))),
            (f"{ch}_amplitude", float, _param(0.0, unit, symbol, f"amplitude of the disturbance on {words}", _FINITE)),
            (f"{ch}_frequency", float, _param(0.0, "Hz", "–", f"frequency of a 'sine' (bandwidth of a 'noise') "
                                              f"disturbance on {words}", _NONNEGATIVE)),
            (f"{ch}_phase", float, _param(0.0, "rad", "–", f"phase of a 'sine' disturbance on {words}", _FINITE)),
            (f"{ch}_time", float, _param(0.0, "s", "–", f"time from which a 'step', 'sine' or 'noise' disturbance on "
                                         f"{words} acts", _NONNEGATIVE)),
            (f"{ch}_seed", int, _param(0, "–", "–", f"seed of the phases of a 'noise' disturbance on {words}",
                                       Integer(lo=0, hi=2 ** 63 - 1))),
            (f"{ch}_series", Tuple[Tuple[float, float], ...], _param(
                (), f"s, {unit}", "–", f"[t, value] pairs of a 'series' disturbance on {words} (linear in between, "
                "zero outside)", Schedule(Real(), t_from_zero=True))),
        ]
        if shaped:
            fields.append((f"{ch}_shape", Tuple[Tuple[float, float], ...], _param(
                (), "–", "–", "[x/L, factor] pairs: the shape of the load along the link (linear in between, the "
                "end factors held beyond; empty: uniform)", Schedule(Real(), t_from_zero=True, position=True))))
    cls = make_dataclass(class_name, fields, bases=(_DisturbanceSection,), frozen=True,
                         namespace={"CHANNELS": tuple(c[0] for c in channels), "__doc__": doc})
    return cls


@dataclass(frozen=True)
class DisturbanceConfig(_DisturbanceSection):
    """Disturbances the plant receives and no law sees (not a measurement; docs/model.md §3): on each
    joint torque (tau1, tau2), each tip force (f1, f2) and along each link (q1, q2, uniform, per unit
    length).  Each channel ``c`` has ``c_kind``: "none" (default), "constant" (amplitude for all t),
    "step" (amplitude from c_time on), "sine" (amplitude sin(2π c_frequency (t - c_time) + c_phase)
    from c_time on), "noise" (band-limited noise of standard deviation c_amplitude and bandwidth
    c_frequency from c_time on: a random-phase multisine of 32 components at c_frequency k/32, phases
    drawn from c_seed) or "series" (c_amplitude times the linear interpolation of the [t, value] pairs
    c_series, zero outside their span; 1 takes the series as given).

    The loads along the links may be shaped: ``q1_shape`` and ``q2_shape`` are [x/L, factor] pairs
    (linear in between, the end factors held beyond; empty: uniform), the load at x being the channel's
    value times the shape at x/L.

    In TOML a channel may also be written as a sub-table, ``[disturbance.f2]`` with ``kind = "sine"``,
    ``amplitude = 0.5``, ...: the same fields without the channel's prefix.
    """

    CHANNELS: ClassVar[Tuple[str, ...]] = DISTURBANCE_CHANNELS

    tau1_kind: str = _param("none", "–", "–", "time course of the disturbance on the joint torque 1: 'none', "
                        "'constant', 'step', 'sine', 'noise' or 'series'", Choice(DISTURBANCE_KINDS))
    tau1_amplitude: float = _param(0.0, "N m", "d_τ₁", "amplitude of the disturbance on the joint torque 1", _FINITE)
    tau1_frequency: float = _param(0.0, "Hz", "–", "frequency of a 'sine' (bandwidth of a 'noise') disturbance on the joint torque 1", _NONNEGATIVE)
    tau1_phase: float = _param(0.0, "rad", "–", "phase of a 'sine' disturbance on the joint torque 1", _FINITE)
    tau1_time: float = _param(0.0, "s", "–", "time from which a 'step', 'sine' or 'noise' disturbance on the joint torque 1 acts",
                        _NONNEGATIVE)
    tau1_seed: int = _param(0, "–", "–", "seed of the phases of a 'noise' disturbance on the joint torque 1",
                        Integer(lo=0, hi=2 ** 63 - 1))
    tau1_series: Tuple[Tuple[float, float], ...] = _param(
        (), "s, N m", "–", "[t, value] pairs of a 'series' disturbance on the joint torque 1 (linear in between, zero outside)",
        Schedule(Real(), t_from_zero=True))

    tau2_kind: str = _param("none", "–", "–", "time course of the disturbance on the joint torque 2: 'none', "
                        "'constant', 'step', 'sine', 'noise' or 'series'", Choice(DISTURBANCE_KINDS))
    tau2_amplitude: float = _param(0.0, "N m", "d_τ₂", "amplitude of the disturbance on the joint torque 2", _FINITE)
    tau2_frequency: float = _param(0.0, "Hz", "–", "frequency of a 'sine' (bandwidth of a 'noise') disturbance on the joint torque 2", _NONNEGATIVE)
    tau2_phase: float = _param(0.0, "rad", "–", "phase of a 'sine' disturbance on the joint torque 2", _FINITE)
    tau2_time: float = _param(0.0, "s", "–", "time from which a 'step', 'sine' or 'noise' disturbance on the joint torque 2 acts",
                        _NONNEGATIVE)
    tau2_seed: int = _param(0, "–", "–", "seed of the phases of a 'noise' disturbance on the joint torque 2",
                        Integer(lo=0, hi=2 ** 63 - 1))
    tau2_series: Tuple[Tuple[float, float], ...] = _param(
        (), "s, N m", "–", "[t, value] pairs of a 'series' disturbance on the joint torque 2 (linear in between, zero outside)",
        Schedule(Real(), t_from_zero=True))

    f1_kind: str = _param("none", "–", "–", "time course of the disturbance on the tip force of link 1: 'none', "
                        "'constant', 'step', 'sine', 'noise' or 'series'", Choice(DISTURBANCE_KINDS))
    f1_amplitude: float = _param(0.0, "N", "d_f₁", "amplitude of the disturbance on the tip force of link 1", _FINITE)
    f1_frequency: float = _param(0.0, "Hz", "–", "frequency of a 'sine' (bandwidth of a 'noise') disturbance on the tip force of link 1", _NONNEGATIVE)
    f1_phase: float = _param(0.0, "rad", "–", "phase of a 'sine' disturbance on the tip force of link 1", _FINITE)
    f1_time: float = _param(0.0, "s", "–", "time from which a 'step', 'sine' or 'noise' disturbance on the tip force of link 1 acts",
                        _NONNEGATIVE)
    f1_seed: int = _param(0, "–", "–", "seed of the phases of a 'noise' disturbance on the tip force of link 1",
                        Integer(lo=0, hi=2 ** 63 - 1))
    f1_series: Tuple[Tuple[float, float], ...] = _param(
        (), "s, N", "–", "[t, value] pairs of a 'series' disturbance on the tip force of link 1 (linear in between, zero outside)",
        Schedule(Real(), t_from_zero=True))

    f2_kind: str = _param("none", "–", "–", "time course of the disturbance on the tip force of link 2: 'none', "
                        "'constant', 'step', 'sine', 'noise' or 'series'", Choice(DISTURBANCE_KINDS))
    f2_amplitude: float = _param(0.0, "N", "d_f₂", "amplitude of the disturbance on the tip force of link 2", _FINITE)
    f2_frequency: float = _param(0.0, "Hz", "–", "frequency of a 'sine' (bandwidth of a 'noise') disturbance on the tip force of link 2", _NONNEGATIVE)
    f2_phase: float = _param(0.0, "rad", "–", "phase of a 'sine' disturbance on the tip force of link 2", _FINITE)
    f2_time: float = _param(0.0, "s", "–", "time from which a 'step', 'sine' or 'noise' disturbance on the tip force of link 2 acts",
                        _NONNEGATIVE)
    f2_seed: int = _param(0, "–", "–", "seed of the phases of a 'noise' disturbance on the tip force of link 2",
                        Integer(lo=0, hi=2 ** 63 - 1))
    f2_series: Tuple[Tuple[float, float], ...] = _param(
        (), "s, N", "–", "[t, value] pairs of a 'series' disturbance on the tip force of link 2 (linear in between, zero outside)",
        Schedule(Real(), t_from_zero=True))

    q1_kind: str = _param("none", "–", "–", "time course of the disturbance on the uniform transverse load along link 1: 'none', "
                        "'constant', 'step', 'sine', 'noise' or 'series'", Choice(DISTURBANCE_KINDS))
    q1_amplitude: float = _param(0.0, "N/m", "d_q₁", "amplitude of the disturbance on the uniform transverse load along link 1", _FINITE)
    q1_frequency: float = _param(0.0, "Hz", "–", "frequency of a 'sine' (bandwidth of a 'noise') disturbance on the uniform transverse load along link 1", _NONNEGATIVE)
    q1_phase: float = _param(0.0, "rad", "–", "phase of a 'sine' disturbance on the uniform transverse load along link 1", _FINITE)
    q1_time: float = _param(0.0, "s", "–", "time from which a 'step', 'sine' or 'noise' disturbance on the uniform transverse load along link 1 acts",
                        _NONNEGATIVE)
    q1_seed: int = _param(0, "–", "–", "seed of the phases of a 'noise' disturbance on the uniform transverse load along link 1",
                        Integer(lo=0, hi=2 ** 63 - 1))
    q1_series: Tuple[Tuple[float, float], ...] = _param(
        (), "s, N/m", "–", "[t, value] pairs of a 'series' disturbance on the uniform transverse load along link 1 (linear in between, zero outside)",
        Schedule(Real(), t_from_zero=True))
    q1_shape: Tuple[Tuple[float, float], ...] = _param(
        (), "–", "–", "[x/L, factor] pairs: the shape of the load along link 1 (linear in between, the end "
        "factors held beyond; empty: uniform)", Schedule(Real(), t_from_zero=True, position=True))

    q2_kind: str = _param("none", "–", "–", "time course of the disturbance on the uniform transverse load along link 2: 'none', "
                        "'constant', 'step', 'sine', 'noise' or 'series'", Choice(DISTURBANCE_KINDS))
    q2_amplitude: float = _param(0.0, "N/m", "d_q₂", "amplitude of the disturbance on the uniform transverse load along link 2", _FINITE)
    q2_frequency: float = _param(0.0, "Hz", "–", "frequency of a 'sine' (bandwidth of a 'noise') disturbance on the uniform transverse load along link 2", _NONNEGATIVE)
    q2_phase: float = _param(0.0, "rad", "–", "phase of a 'sine' disturbance on the uniform transverse load along link 2", _FINITE)
    q2_time: float = _param(0.0, "s", "–", "time from which a 'step', 'sine' or 'noise' disturbance on the uniform transverse load along link 2 acts",
                        _NONNEGATIVE)
    q2_seed: int = _param(0, "–", "–", "seed of the phases of a 'noise' disturbance on the uniform transverse load along link 2",
                        Integer(lo=0, hi=2 ** 63 - 1))
    q2_series: Tuple[Tuple[float, float], ...] = _param(
        (), "s, N/m", "–", "[t, value] pairs of a 'series' disturbance on the uniform transverse load along link 2 (linear in between, zero outside)",
        Schedule(Real(), t_from_zero=True))
    q2_shape: Tuple[Tuple[float, float], ...] = _param(
        (), "–", "–", "[x/L, factor] pairs: the shape of the load along link 2 (linear in between, the end "
        "factors held beyond; empty: uniform)", Schedule(Real(), t_from_zero=True, position=True))



@dataclass(frozen=True)
class LinearConfig(_Section):
    """The matrices of the built-in linear law, ``controller.kind = "linear"``, of every plant
    (docs/linear.md): a continuous linear controller on the named measurements m,

        xc' = A xc + B (m - m_op),   u = u_op + C xc + D (m - m_op),   xc(0) = x0,

    or, with ``dt`` = ``control.period`` > 0, a discrete one, xc[k+1] = A xc[k] + B (m[k] - m_op) at the
    control instants (each sample moves the state by one step of the difference equation);
    A nx × nx, B nx × nm, C nu × nx, D nu × nm, with nm the names in ``measurements`` (the plant's
    published measurements, no oracle) and nu the plant's inputs in its order (τ1, τ2, f1, f2; τ, f).
    An empty A is a static law u = u_op + D (m - m_op); an empty D, x0, m_op or u_op is zero.  The
    shapes are checked against the plant when ``controller.kind = "linear"`` (the section is ignored
    otherwise).  :func:`flexarm.control.linear_law` fills it from a python-control system, a
    :class:`~flexarm.analysis.LinearModel` design or an ``.npz`` file.
    """

    _section = "linear"

    measurements: Tuple[str, ...] = _param((), "–", "m", "the measurements the linear law reads (names of the "
                                           "plant's measurements), the columns of B and D", NameList())
    A: Tuple[Tuple[float, ...], ...] = _param((), "1/s", "A_c", "the law's state matrix, nx × nx ([]: a static law)",
                                              Matrix())
    B: Tuple[Tuple[float, ...], ...] = _param((), "–", "B_c", "input matrix of the law's state, nx × nm", Matrix())
    C: Tuple[Tuple[float, ...], ...] = _param((), "–", "C_c", "output matrix, nu × nx (the plant's inputs by the "
                                              "law's states)", Matrix())
    D: Tuple[Tuple[float, ...], ...] = _param((), "–", "D_c", "feedthrough, nu × nm (the plant's inputs by the "
                                              "measurements; []: zero)", Matrix())
    x0: Tuple[float, ...] = _param((), "–", "x_c(0)", "the law's initial state, nx entries ([]: zeros)", Vector())
    m_op: Tuple[float, ...] = _param((), "–", "m_op", "the measurements at the operating point, nm entries "
                                     "(units of each measurement; []: zeros)", Vector())
    u_op: Tuple[float, ...] = _param((), "–", "u_op", "the inputs at the operating point, nu entries (N m, N; "
                                     "[]: zeros)", Vector())
    dt: float = _param(0.0, "s", "T", "0: a continuous law; > 0: a discrete one of this sample time, "
                       "xc[k+1] = A xc[k] + B (m[k] - m_op), which must equal control.period", _NONNEGATIVE)
