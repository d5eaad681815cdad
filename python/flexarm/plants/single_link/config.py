"""The single link's own configuration sections: [plant], [target], [controller] and [disturbance].

* :class:`SingleLinkPlantConfig` -- the hub, the link and the tip payload (docs/plants.md);
* :class:`SingleLinkTargetConfig` -- the target hub angle and the reference profile;
* :class:`SingleLinkControllerConfig` -- the built-in laws ``classical``, ``pd``, ``adaptive`` (and ``none``);
* :class:`SingleLinkDisturbanceConfig` -- disturbances on the hub torque (``tau``), the tip force (``f``) and a
  load along the link (``q``).

The sections every plant shares (grid, time, control) are in :mod:`flexarm.config_sections`.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Dict, Tuple

from ...config_fields import (PlantChoice, _FINITE, _NONNEGATIVE, _POSITIVE, Choice, ConfigError, LawChoice, Params, ParamTable,
                              Real, Schedule, _Section, _param)
from ...config_sections import PROFILES, disturbance_section

#: The single link's built-in laws (``controller.kind``), in the core's order (a test checks the two agree).
CONTROLLER_KINDS: Tuple[str, ...] = ("classical", "pd", "adaptive", "none", "linear")
#: The law a single-link configuration uses when it names none.
DEFAULT_LAW = "classical"
#: The [controller] fields each law reads; the others are reported as ignored (flexarm.config.ignored_fields).
LAW_FIELDS: Dict[str, Tuple[str, ...]] = {
    "classical": ("kp", "kd", "ks"), "pd": ("kp", "kd"),
    "adaptive": ("kp", "kd", "ka", "m_hat", "m_min", "m_max", "gamma", "lam", "mu"), "none": (), "linear": ()}


@dataclass(frozen=True)
class SingleLinkPlantConfig(_Section):
    """A hub of inertia ``Jh``, one Euler-Bernoulli link of length ``L`` clamped to it, a tip payload of mass
    ``mt`` (and rotary inertia ``Jt``); defaults: the paper's second link on a hub, with a 0.5 kg payload."""

    _section = "plant"

    kind: str = _param("single_link", "–", "–", "the plant: 'single_link', one flexible link on a hub with a tip "
                       "payload (docs/plants.md)", PlantChoice())
    L: float = _param(0.8, "m", "L", "length of the link", _POSITIVE)
    EI: float = _param(4.0, "N m²", "EI", "flexural rigidity of the link", _POSITIVE)
    rho: float = _param(0.2, "kg/m", "ρ", "linear density of the link", _POSITIVE)
    Jh: float = _param(0.2, "kg m²", "I_h", "inertia of the hub", _POSITIVE)
    mt: float = _param(0.5, "kg", "m", "true payload mass at the tip (unknown to the 'adaptive' law); 0: none",
                       _NONNEGATIVE)
    Jt: float = _param(0.0, "kg m²", "J_t", "rotary inertia of the payload; 0: a point mass (w''(L) = 0)",
                       _NONNEGATIVE)
    kv: float = _param(0.0, "s", "k_v", "Kelvin-Voigt (strain-rate) damping: moment EI (w'' + kv ẇ'')",
                       _NONNEGATIVE)
    cv: float = _param(0.0, "N s/m²", "c_v", "viscous damping: force cv ẏ per unit length on the absolute "
                       "transverse velocity", _NONNEGATIVE)
    mt_schedule: Tuple[Tuple[float, float], ...] = _param(
        (), "s, kg", "m(t)", "payload changes, [[t, mt], ...]: from time t (a multiple of time.dt) the payload is "
        "mt; plant.mt is the payload at t = 0; the tip velocity stays continuous", Schedule(Real(lo=0.0)))

    def _check(self) -> None:
        """The section is the single link's: another plant's kind belongs to that plant's section."""
        if self.kind != "single_link":
            raise ConfigError(f"plant.kind = {self.kind!r} is not this section's plant: SingleLinkPlantConfig is "
                              "plant.kind = 'single_link'; give the plant as a mapping (Config(plant={'kind': ...}))",
                              "plant.kind")


@dataclass(frozen=True)
class SingleLinkTargetConfig(_Section):
    """The target hub angle and the reference profile (by default a quintic move of 0.5 rad in 1.5 s)."""

    _section = "target"

    theta_d: float = _param(0.5, "rad", "θ_d", "target hub angle", _FINITE)
    profile: str = _param("quintic", "–", "–", "reference: 'quintic' (from 0 to theta_d over ramp_time, no t = 0 "
                          "torque step; the default: a step bends this light link by a third of its length) or "
                          "'step' (a set-point)", Choice(PROFILES))
    ramp_time: float = _param(1.5, "s", "T_r", "duration of the quintic reference", _POSITIVE)


@dataclass(frozen=True)
class SingleLinkControllerConfig(_Section):
    """The single link's built-in laws (docs/plants.md): ``classical`` τ = -kp e - kd ė, F = -ks ẏ(L) (the
    energy-based boundary law); ``pd`` the hub PD alone; ``adaptive`` the hub PD and F = -ka m̂ ẏ(L), m̂
    estimated from the tip balance without reading the payload; ``none``; ``linear`` (every plant's: the
    matrices of the [linear] section, docs/linear.md)."""

    _section = "controller"

    kind: str = _param(DEFAULT_LAW, "–", "–", "control law: 'classical', 'pd', 'adaptive', 'none' or "
                       "'linear' (the [linear] section; docs/plants.md, docs/linear.md)", LawChoice(CONTROLLER_KINDS, 'single_link'))
    kp: float = _param(20.0, "N m/rad", "k_p", "hub position gain", _POSITIVE)
    kd: float = _param(5.0, "N m s/rad", "k_d", "hub rate gain", _POSITIVE)
    ks: float = _param(2.0, "N s/m", "k_s", "tip velocity gain of 'classical': F = -ks ẏ(L)", _NONNEGATIVE)
    ka: float = _param(4.0, "1/s", "k_a", "mass-normalised tip damping of 'adaptive': F = -ka m̂ ẏ(L)",
                       _NONNEGATIVE)
    m_hat: float = _param(0.2, "kg", "m̂(0)", "initial payload estimate of 'adaptive'", _POSITIVE)
    m_min: float = _param(0.05, "kg", "m̲", "lower bound of the estimate (keeps F dissipative)", _POSITIVE)
    m_max: float = _param(5.0, "kg", "m̄", "upper bound of the estimate", _POSITIVE)
    gamma: float = _param(5.0, "1/s", "γ", "adaptation rate of 'adaptive' (towards a bound it fades out over the "
                          "last 2 % of [m_min, m_max])", _NONNEGATIVE)
    lam: float = _param(20.0, "1/s", "λ", "bandwidth of the filters of the tip balance", _POSITIVE)
    mu: float = _param(0.01, "(m/s²)²", "μ", "normalisation of the adaptation: m̂' = -γ φ ε / (μ + φ²)",
                       _POSITIVE)
    params: Params = _param(Params(), "–", "–", "a law of your own's parameters by name ([controller.params]: "
                            "no built-in law reads them; sweeps and the command line vary them)", ParamTable())

    def _check(self) -> None:
        """The estimate's range is not empty and holds its initial value."""
        if not self.m_max > self.m_min:
            raise ConfigError(f"controller.m_max = {self.m_max!r} is out of range: expected greater than "
                              f"controller.m_min = {self.m_min!r} (the estimate's range)", "controller.m_max")
        if not self.m_min <= self.m_hat <= self.m_max:
            raise ConfigError(f"controller.m_hat = {self.m_hat!r} is out of range: expected within [m_min, m_max] = "
                              f"[{self.m_min!r}, {self.m_max!r}] kg", "controller.m_hat")


SingleLinkDisturbanceConfig = disturbance_section(
    "SingleLinkDisturbanceConfig",
    (("tau", "N m", "d_τ", "the hub torque", False),
     ("f", "N", "d_f", "the tip force", False),
     ("q", "N/m", "d_q", "the transverse load along the link", True)),
    """Disturbances the single link receives and no law sees: on the hub torque (``tau``), on the tip force
    (``f``) and a load along the link (``q``, uniform or shaped by ``q_shape``); each channel's fields as in the
    two-link arm's [disturbance] (``<channel>_kind``, ``_amplitude``, ...; sub-tables allowed).""")
SingleLinkDisturbanceConfig.__module__ = __name__


def lengths(cfg: Any) -> Tuple[float, ...]:
    """The link's length (the grid's cells follow from it)."""
    return (cfg.plant.L,)


def state_sizes(cfg: Any) -> Tuple[int, int, int]:
    """(positions, the plant's first-order states, the built-in law's state) of a configuration:
    1 + N (+ 1 tip slope for Jt > 0), none, 3 for 'adaptive' ([vf, zf, m̂])."""
    n = cfg.grid.cells(cfg.plant.L)
    return 1 + n + (1 if cfg.plant.Jt > 0 else 0), 0, 3 if cfg.controller.kind == "adaptive" else 0


def record_row_bytes(cfg: Any, nc: int) -> float:
    """Bytes of one record row: the deflection on N + 1 nodes, 13 scalars and the law's state."""
    return 8.0 * (cfg.grid.cells(cfg.plant.L) + 1 + 13 + nc)
