"""The oracle-free `identifier` law (docs/model.md §4): its regression is the plant's own tip-1 balance,
its estimate converges without ever receiving a(t), and the oracle channels are withheld from every
law that does not declare it reads them."""
import math

import numpy as np
import pytest

import flexarm
from flexarm import reference as ref
from flexarm.config import comparison_config, paper_config
from flexarm.controllers import MEASUREMENTS, Controller

CASES = {"nominal": paper_config, "comparison": comparison_config}


def identifier(case, **changes):
    return CASES[case]().replace(**{"controller.kind": "identifier", **changes})


def regression_residual(cfg, res):
    """max |ψ·θ - z| along a run: the filtered tip-1 balance with the TRUE masses θ = (m2, mt)."""
    m = ref.build_model(cfg)
    W, v = res.W, res.tip_velocity[:, 0]
    s2, c2 = np.sin(res.theta[:, 1]) ** 2, np.cos(res.theta[:, 1]) ** 2
    a0 = m.rho2 * m.L2 * s2 + m.rho1 * m.h1 / 2 + 0.5 * m.rho2 * m.h2 * c2
    psi0, psi1 = v - W[:, 0], s2 * v - W[:, 1]
    z = W[:, 3] - (a0 * v - W[:, 2])
    return float(np.max(np.abs(psi0 * m.m2 + psi1 * m.mt - z))), float(np.max(np.abs(z)))


@pytest.mark.parametrize("integrator", ["trapezoidal", "explicit"])
def test_the_regression_is_the_plants_tip_balance_to_second_order(integrator):
    """With the true masses the identifier's regression ψ·θ = z holds along the closed loop up to the
    time discretisation: the residual falls as dt² with the trapezoidal rule and as dt with the
    first-order explicit scheme (it is exact in continuous time from a start at rest). A sign or a
    mass missing from the balance would leave a residual that does not fall."""
    base = identifier("nominal", **{"time.duration": 1.0, "time.record_every": 0.01,
                                    "time.integrator": integrator})
    dts = [4e-4, 2e-4, 1e-4] if integrator == "explicit" else [5e-4, 2.5e-4, 1.25e-4]
    errs = []
    for dt in dts:
        cfg = base.replace(**{"time.dt": dt})
        err, scale = regression_residual(cfg, flexarm.Simulator(cfg).run())
        errs.append(err)
        assert err < 1e-3 * scale
    orders = [math.log2(errs[i] / errs[i + 1]) for i in range(len(errs) - 1)]
    expected = 2 if integrator == "trapezoidal" else 1
    assert min(orders) > expected - 0.2 and max(orders) < expected + 0.3, (errs, orders)


@pytest.mark.parametrize("integrator", ["trapezoidal", "explicit"])
@pytest.mark.parametrize("case", sorted(CASES))
def test_the_estimate_enters_the_2_percent_band_early_and_stays(case, integrator):
    """â within 2 % of the true a(t) from well before 5 s to the end, with both integrators, without
    the oracle; the masses themselves are identified (m̂2, m̂t within 1 %)."""
    changes = {"time.duration": 5.0, "time.integrator": integrator}
    if integrator == "explicit":
        changes.update({"time.dt": 1e-4, "time.record_every": 5e-3})
    cfg = identifier(case, **changes)
    res = flexarm.Simulator(cfg).run()
    rel = np.abs(res.a_hat - res.a) / res.a
    outside = np.nonzero(rel > 0.02)[0]
    entry = res.t[outside[-1] + 1] if outside.size else 0.0
    assert entry < 1.0, entry
    m2_hat, mt_hat = res.W[-1, 4], res.W[-1, 5]
    assert m2_hat == pytest.approx(cfg.plant.m2, rel=1e-2) and mt_hat == pytest.approx(cfg.plant.mt, rel=1e-2)
    assert np.max(np.abs(res.theta[-1] - [cfg.target.theta1d, cfg.target.theta2d])) < 5e-3


def test_weaker_regularisation_identifies_faster_and_closer():
    """The sensitivity to the regularisation 1/p0: the error left at 3 s falls as p0 grows (least
    squares with a prior of weight 1/p0 keeps a bias of that order)."""
    errs = []
    for p0 in (1e4, 1e5, 1e6):
        cfg = identifier("nominal", **{"time.duration": 3.0, "controller.id_p0": p0})
        res = flexarm.Simulator(cfg).run()
        errs.append(abs(res.a_hat[-1] - res.a[-1]) / res.a[-1])
    assert errs[0] > 3 * errs[1] > 9 * errs[2], errs


def test_the_twins_identifier_never_reads_the_oracle():
    cfg = identifier("nominal")
    m = ref.build_model(cfg)
    rng = np.random.default_rng(3)
    y = np.zeros(m.n_state)
    y[ref.state_layout(m)["theta"]] = rng.uniform(-1, 1, 2)
    y[ref.state_layout(m)["v1"]] = rng.normal(0, 0.1, m.N1)
    y[ref.state_layout(m)["W"]] = m.x0 + rng.normal(0, 0.05, m.K)
    st, sig, kin, _ = ref.evaluate(m, y)
    a = ref.controller_identifier(m, st, sig, kin)
    b = ref.controller_identifier(m, st, sig, kin._replace(a=1e3, a_dot=-1e3))
    assert a[:5] == b[:5] and np.array_equal(a.dW, b.dW)


def test_the_covariance_shrinks_and_forgetting_keeps_it_alive():
    """P/p0 starts at the identity, stays symmetric positive definite, and shrinks with excitation;
    covariance resetting (id_forget > 0) pulls it back towards p0 I."""
    cfg = identifier("nominal", **{"time.duration": 2.0})
    plain = flexarm.Simulator(cfg).run().W[:, 6:9]
    reset = flexarm.Simulator(cfg.replace(**{"controller.id_forget": 5.0})).run().W[:, 6:9]
    for P in (plain, reset):
        det = P[:, 0] * P[:, 2] - P[:, 1] ** 2
        assert np.all(P[:, 0] > 0) and np.all(P[:, 2] > 0) and np.all(det > 0)
    assert plain[-1, 0] < 1e-2 and plain[-1, 2] < 5e-2
    assert reset[-1, 0] > 10 * plain[-1, 0]


def test_bad_identifier_settings_are_refused_with_their_range():
    with pytest.raises(flexarm.ConfigError, match=r"controller.m2_max = 0.5 is out of range: expected "
                                                  r"greater than controller.m2_min = 0.58"):
        identifier("nominal", **{"controller.m2_max": 0.5})
    for name, bad in (("id_lambda", 0.0), ("id_p0", -1.0), ("id_p0", 1e308), ("id_rate", math.inf),
                      ("id_forget", -0.1)):
        with pytest.raises(flexarm.ConfigError, match=rf"controller.{name} = "):
            identifier("nominal", **{f"controller.{name}": bad})
    from flexarm import _core
    with pytest.raises(ValueError, match=r"controller.m2_max = 0.5 is out of range"):
        _core.validate_config({"controller": {"kind": "identifier", "m2_max": 0.5}})
    with pytest.raises(ValueError, match=r"controller.id_p0 = 1e\+308? is out of range: expected 0 < id_p0 <= 1e\+?12"):
        _core.validate_config({"controller": {"id_p0": 1e308}})
    res = flexarm.Simulator(identifier("nominal", **{"controller.id_p0": 1e12, "time.duration": 0.5})).run()
    assert np.all(np.isfinite(res.W)) and np.all(np.isfinite(res.a_hat))        # the largest p0 runs


# ------------------------------------------------------------------------- the oracle is withheld
class _Probe(Controller):
    """Records what it is handed in the oracle channels."""

    state_size = 0

    def __init__(self, uses_oracle):
        self.uses_oracle = uses_oracle
        self.seen = []

    def compute(self, m, x):
        self.seen.append((m.a, m.a_dot))
        return (0.0, 0.0, 0.0, 0.0), 0.0, None


@pytest.mark.parametrize("period", [0.0, 1e-3])
def test_a_law_that_does_not_declare_the_oracle_gets_nan_in_it(period):
    cfg = paper_config().replace(**{"time.duration": 0.01, "control.period": period})
    blind, sighted = _Probe(False), _Probe(True)
    flexarm.Simulator(cfg, controller=blind).run()
    flexarm.Simulator(cfg, controller=sighted).run()
    assert blind.seen and all(math.isnan(a) and math.isnan(ad) for a, ad in blind.seen)
    assert sighted.seen and all(math.isfinite(a) and a > 0 for a, _ in sighted.seen)
    assert MEASUREMENTS.index("a") >= 0


@pytest.mark.parametrize("kind", ["boundary", "adaptive", "identifier", "pd", "none"])
def test_every_oracle_free_built_in_law_runs_with_the_oracle_withheld(kind):
    """The core hands these laws NaN for a, a_dot: a law that read them would fail the run with
    'the controller ... returned ... nan'. Only 'rbf' is declared to read them."""
    from flexarm import _core
    assert dict((n, o) for n, _, o in _core.CONTROLLERS)[kind] is False
    res = flexarm.Simulator(paper_config().replace(**{"controller.kind": kind, "time.duration": 0.2})).run()
    assert np.all(np.isfinite(res.a_hat)) and np.all(np.isfinite(res.f))


def test_check_reports_the_gain_condition_and_the_law_state_for_the_identifier():
    """The identifier uses the boundary law (31)-(34), so (72) applies; its 9 states are counted."""
    text = flexarm.describe(identifier("nominal"))
    assert "gain condition (72): k5 = 10 > " in text and "9 law states" in text
    cfg = identifier("nominal", **{"controller.k5": 1.0})
    with pytest.warns(flexarm.GainConditionWarning):
        flexarm.check_gain_condition(cfg)
