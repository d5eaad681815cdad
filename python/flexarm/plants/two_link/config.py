"""The two-link arm's own configuration sections: [plant] and [controller].

* :class:`PlantConfig` -- the two-link flexible manipulator, eq. (7)-(17) and (80);
* :class:`ControllerConfig` -- the arm's built-in laws: the boundary control law (31)-(34), the RBF
  network (35)-(41) and its initial values (83)-(85), and the other laws of the twin's table.

The common sections and the :class:`flexarm.config.Config` that holds them all are in
:mod:`flexarm.config_sections` and :mod:`flexarm.config`.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Dict, Tuple

from ...config_fields import (PlantChoice, _FINITE, _NONNEGATIVE, _POSITIVE, Choice, ConfigError, LawChoice, Params, ParamTable,
                              Real, RealMatrix, RealVector, Schedule, _Section, _param)
from .laws import CONTROLLERS as _TWIN_LAWS

#: Allowed values of ``plant.tip_moment`` (docs/model.md §3).
TIP_MOMENTS: Tuple[str, ...] = ("free", "rotary")
#: Allowed values of ``controller.kind`` (docs/model.md §4): the built-in laws.  The core's registry
#: (``flexarm._core.CONTROLLERS``, cpp/src/plants/registry.cpp) owns the list; every law has a NumPy twin,
#: so the twin's table gives it here without the compiled module, and the tests check the two agree.
CONTROLLER_KINDS: Tuple[str, ...] = tuple(_TWIN_LAWS)
#: The built-in laws that use the boundary law (31)-(34), to which the gain condition (72) applies.
BOUNDARY_LAWS: Tuple[str, ...] = ("rbf", "boundary", "adaptive", "identifier")
_GAINS = ("k1", "k2", "k3", "k4", "k5", "k6")
#: The [controller] fields each built-in law reads (the boundary laws' m2_min, mt_max: the gain
#: condition (72)); the others are reported as ignored (flexarm.config.ignored_fields).
LAW_FIELDS: Dict[str, Tuple[str, ...]] = {
    "rbf": _GAINS + ("alpha", "beta", "sigma", "centers", "W0", "m2_min", "mt_max"),
    "boundary": _GAINS + ("m2_hat", "mt_hat", "m2_min", "mt_max"),
    "adaptive": _GAINS + ("m2_hat", "mt_hat", "gamma", "m2_max", "mt_max", "adapt", "m2_min"),
    "identifier": _GAINS + ("m2_hat", "mt_hat", "m2_min", "m2_max", "mt_max", "id_lambda", "id_p0", "id_forget",
                            "id_rate"),
    "pd": ("k1", "k2", "k3", "k4"),
    "none": (),
    "linear": (),
}
#: Number of entries of the RBF input p = [e1, e2, ė1, ė2, u1(L1), u2(L2)] of (40).
RBF_INPUTS = 6


@dataclass(frozen=True)
class PlantConfig(_Section):
    """The two-link flexible manipulator, eq. (7)-(17); defaults are the nominal case (80).

    ``m2`` and ``mt`` are the TRUE masses the plant uses; the controller only knows the bounds
    and estimates of :class:`ControllerConfig`.  ``m1`` is listed by the paper but does not enter
    the model.
    """

    _section = "plant"

    kind: str = _param("two_link", "–", "–", "the plant: 'two_link', the paper's two-link arm (the "
                       "default), or another of flexarm.plants.PLANTS (docs/plants.md)", PlantChoice())
    L1: float = _param(0.6, "m", "L₁", "length of link 1, (80)", _POSITIVE)
    L2: float = _param(0.8, "m", "L₂", "length of link 2, (80)", _POSITIVE)
    EI1: float = _param(3.5, "N m²", "EI₁", "flexural rigidity of link 1, (7), (80)", _POSITIVE)
    EI2: float = _param(4.0, "N m²", "EI₂", "flexural rigidity of link 2, (8), (80)", _POSITIVE)
    rho1: float = _param(0.2, "kg/m", "ρ₁", "linear density of link 1, (7), (80)", _POSITIVE)
    rho2: float = _param(0.2, "kg/m", "ρ₂", "linear density of link 2, (8), (80)", _POSITIVE)
    Jm1: float = _param(0.2, "kg m²", "Jₘ₁", "inertia of motor (hub) 1, (9), (80)", _POSITIVE)
    Jm2: float = _param(0.2, "kg m²", "Jₘ₂", "inertia of motor (hub) 2, (10), (80)", _POSITIVE)
    Jt1: float = _param(0.6, "kg m²", "Jₜ₁", "rotary inertia at the tip of link 1, (10), (80)",
                        _POSITIVE)
    Jt2: float = _param(2.0, "kg m²", "Jₜ₂",
                        "rotary inertia at the tip of link 2 incl. the payload, (16), (80)",
                        _POSITIVE)
    m1: float = _param(0.55, "kg", "m₁", "mass of motor 1 (does not enter the model), (80)",
                       _POSITIVE)
    m2: float = _param(0.65, "kg", "m₂",
                       "true mass of joint 2, uncertain to the controller, a(t) of (17), (80)",
                       _POSITIVE)
    mt: float = _param(2.0, "kg", "mₜ",
                       "true payload mass, uncertain to the controller, (15), (17), (80)",
                       _POSITIVE)
    tip_moment: str = _param("free", "–", "–",
                             "tip moment condition: 'free' u''(L) = 0, or 'rotary' tip inertias "
                             "Jt1, Jt2 as in (16)", Choice(TIP_MOMENTS))
    kv1: float = _param(0.0, "s", "c_kv1", "Kelvin-Voigt (strain-rate) damping of link 1: moment "
                        "EI1 (u1'' + kv1 u̇1''); 0: the paper's undamped beam (docs/model.md §3)", _NONNEGATIVE)
    kv2: float = _param(0.0, "s", "c_kv2", "Kelvin-Voigt (strain-rate) damping of link 2: moment "
                        "EI2 (u2'' + kv2 u̇2'')", _NONNEGATIVE)
    cv1: float = _param(0.0, "N s/m²", "c_v1", "viscous (air) damping of link 1: force cv1 ż1 per unit "
                        "length on its absolute transverse velocity; 0: none", _NONNEGATIVE)
    cv2: float = _param(0.0, "N s/m²", "c_v2", "viscous (air) damping of link 2: force cv2 ż2 per unit "
                        "length on its absolute transverse velocity", _NONNEGATIVE)
    mt_schedule: Tuple[Tuple[float, float], ...] = _param(
        (), "s, kg", "mₜ(t)", "payload changes, [[t, mt], ...]: from time t (a multiple of time.dt) the "
        "payload is mt; plant.mt is the payload at t = 0; the tip velocity stays continuous "
        "(docs/model.md §3)", Schedule(Real(lo=0.0)))

    def _check(self) -> None:
        """The section is the two-link arm's: another plant's kind belongs to that plant's section."""
        if self.kind != "two_link":
            raise ConfigError(f"plant.kind = {self.kind!r} is not this section's plant: PlantConfig is plant.kind = "
                              "'two_link'; give the plant as a mapping (Config(plant={'kind': ...})) or use that "
                              f"plant's own section, flexarm.plants.PLANTS[{self.kind!r}].sections['plant']", "plant.kind")


_NOMINAL_CENTERS: Tuple[Tuple[float, ...], ...] = (
    (1.0, 1.0, 0.0, 0.0, 1.0, 1.0),
    (2.0, 1.0, 0.0, 0.0, 1.0, 2.0),
    (1.0, 1.0, 0.0, 0.0, 3.0, 2.0),
    (3.0, 1.0, 1.0, 2.0, 0.0, 1.0),
    (2.0, 1.0, 2.0, 2.0, 1.0, 0.0),
    (1.0, 1.0, 0.0, 0.0, 2.0, 1.0),
)


@dataclass(frozen=True)
class ControllerConfig(_Section):
    """The control law and its parameters: gains (31)-(34), RBF network (35)-(41), (81)-(85).

    ``kind`` selects the law: ``"rbf"`` (the paper: boundary law with the RBF estimate â = Wᵀ Φ
    adapted by (41)), ``"boundary"`` (the same law with the fixed estimate from ``m2_hat``,
    ``mt_hat``), ``"adaptive"`` (the same law with m̂2, m̂t adapted without the oracle, from
    ``m2_hat``, ``mt_hat``, with gain ``gamma`` and bounds ``m2_max``, ``mt_max``),
    ``"identifier"`` (the same law with m̂2, m̂t from least squares on the tip-1 balance, no
    oracle: ``id_lambda``, ``id_p0``, ``id_forget``), ``"pd"``
    (joint PD torques only) or ``"none"``.  ``sigma``, ``centers`` and
    ``W0`` describe the same K >= 1 neurons; ``centers[j]`` is c_j, with one entry per component
    of p = [e1, e2, ė1, ė2, u1(L1), u2(L2)] of (40).
    """

    _section = "controller"

    kind: str = _param("rbf", "–", "–",
                       "control law: 'rbf' (31)-(34) with (37), (41); 'boundary' fixed estimate; "
                       "'adaptive' adapted masses, no oracle; 'identifier' least-squares "
                       "masses, no oracle; 'pd' joint PD; 'none'; 'linear' the [linear] "
                       "section's matrices (docs/controllers.md, docs/linear.md)", LawChoice(CONTROLLER_KINDS, 'two_link'))
    k1: float = _param(600.0, "N m/rad", "k₁", "joint-1 position gain, (31)", _POSITIVE)
    k2: float = _param(350.0, "N m s/rad", "k₂", "joint-1 rate gain, (31)", _POSITIVE)
    k3: float = _param(600.0, "N m/rad", "k₃", "joint-2 position gain, (32)", _POSITIVE)
    k4: float = _param(520.0, "N m s/rad", "k₄", "joint-2 rate gain, (32)", _POSITIVE)
    k5: float = _param(10.0, "1/s", "k₅",
                       "tip-1 force gain on â ż1E, (33); gain condition (72)", _POSITIVE)
    k6: float = _param(8.0, "N s/m", "k₆", "tip-2 force gain on ż2E, (34)", _POSITIVE)
    alpha: float = _param(7.3, "1/s", "α",
                          "weight of the estimate error ã in the adaptation law (41); "
                          "0 drops the true-a term", _NONNEGATIVE)
    beta: float = _param(0.21, "kg s²/m²", "β", "learning rate of (41)",
                         Real(lo=0.0, hi=1.0, hi_strict=True))
    sigma: Tuple[float, ...] = _param((2000.0,) * 6, "as p (rad, rad/s, m)", "σⱼ",
                                      "Gaussian width of neuron j, Φ_j of (37), (84)",
                                      RealVector(_POSITIVE))
    centers: Tuple[Tuple[float, ...], ...] = _param(
        _NOMINAL_CENTERS, "as p (rad, rad, rad/s, rad/s, m, m)", "cⱼ",
        "centre c_j of neuron j in p = [e1, e2, ė1, ė2, u1(L1), u2(L2)] of (40), (85)",
        RealMatrix(RBF_INPUTS))
    W0: Tuple[float, ...] = _param((0.05,) * 6, "kg", "Ŵ(0)",
                                   "initial RBF weights, (83)", RealVector(_FINITE))
    m2_hat: float = _param(0.58, "kg", "m̂₂",
                           "fixed estimate of m2 in â for kind 'boundary', (33)", _POSITIVE)
    mt_hat: float = _param(2.5, "kg", "m̂ₜ",
                           "fixed estimate of mt in â for kind 'boundary', (33)", _POSITIVE)
    m2_min: float = _param(0.58, "kg", "m̲₂",
                           "lower bound of the joint-2 mass in the gain condition (72), (82)",
                           _POSITIVE)
    mt_max: float = _param(2.5, "kg", "m̄ₜ",
                           "upper bound of the payload mass in the gain condition (72), (82); "
                           "the upper bound of the adapted m̂t for kind 'adaptive'",
                           _POSITIVE)
    gamma: float = _param(0.21, "kg s²/m²", "γ",
                          "adaptation gain of kind 'adaptive': d m̂/dt = γ k5 ż1E² ∂â/∂m̂ "
                          "(docs/model.md §4)", _NONNEGATIVE)
    m2_max: float = _param(1.0, "kg", "m̄₂",
                           "upper bound of the adapted m̂2 for kind 'adaptive'", _POSITIVE)
    adapt: str = _param("both", "–", "–",
                        "what kind 'adaptive' adapts: 'both' (m̂2, m̂t, from m2_hat, mt_hat) or "
                        "'payload' (m̂t only)", Choice(("both", "payload")))
    id_lambda: float = _param(0.2, "1/s", "λ",
                              "filter bandwidth of kind 'identifier'; no estimate moves faster "
                              "(docs/model.md §4)", _POSITIVE)
    id_p0: float = _param(1e5, "s/m²", "p₀",
                          "initial covariance of kind 'identifier': the inverse of its "
                          "regularisation (larger: faster, noisier); at most 1e12, where its "
                          "rates stay far from overflow", Real(lo=0.0, hi=1e12))
    id_forget: float = _param(0.0, "1/s", "κ",
                              "covariance resetting rate of kind 'identifier' (0: plain least "
                              "squares; > 0 tracks a changing payload)", _NONNEGATIVE)
    id_rate: float = _param(200.0, "1/s", "ν",
                            "normalisation of kind 'identifier': n² = 1 + ψᵀPψ/ν, so that no "
                            "estimate moves faster than ν", _POSITIVE)
    params: Params = _param(Params(), "–", "–", "a law of your own's parameters by name ([controller.params]: "
                            "no built-in law reads them; sweeps and the command line vary them)", ParamTable())

    def _check(self) -> None:
        """``sigma``, ``centers`` and ``W0`` must describe the same number of neurons; the
        identifier's range [m2_min, m2_max] must not be empty."""
        if self.kind == "identifier" and not self.m2_max > self.m2_min:
            raise ConfigError(
                f"controller.m2_max = {self.m2_max!r} is out of range: expected greater than "
                f"controller.m2_min = {self.m2_min!r} (the identifier's range of m̂2)",
                "controller.m2_max")
        ns, nc, nw = len(self.sigma), len(self.centers), len(self.W0)
        if ns == nc == nw:
            return
        odd = "W0" if ns == nc else "centers" if ns == nw else "sigma"
        counts = {"sigma": ns, "centers": nc, "W0": nw}
        others = ", ".join(f"controller.{k} has {n}" for k, n in counts.items() if k != odd)
        raise ConfigError(
            f"controller.{odd} has {counts[odd]} entries but {others}: expected the same number "
            f"K >= 1 of neurons in sigma, centers and W0 (one width (84), centre (85) and initial "
            f"weight (83) per neuron)", f"controller.{odd}")

    @property
    def K(self) -> int:
        """Number of neurons of the RBF network."""
        return len(self.W0)

