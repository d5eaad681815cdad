"""The claims table of the paper's Section 5, built from the runs' Results alone (plus the record of the
failed explicit runs), so that it can be recomputed from saved files: one check per claim
(:data:`CLAIMS`), each verdict by a fixed criterion of :data:`flexarm.studies.paper_runs.CRITERIA`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, Dict, List, Mapping, Optional

import numpy as np

from ..plants import get_plant
from ..results import Results
from .paper_runs import VERDICTS
from ..analysis.summary import stays_within_after, summarize


# ---------------------------------------------------------------------------------------------
# metrics used by the claims


def tracking_time(res: Results, band: float = 0.02) -> float:
    """Time after which |a - â| stays below ``band`` * a (NaN if it is above at the end)."""
    return stays_within_after(res.t, np.abs(res.a - res.a_hat) <= band * np.abs(res.a))


def _max_rel_error(res: Results, t0: float, t1: float) -> float:
    keep = (res.t >= t0 - 1e-12) & (res.t <= t1 + 1e-12)
    return float(np.max(np.abs(res.a[keep] - res.a_hat[keep]) / np.abs(res.a[keep])))


def _g(x: float, digits: int = 3, unit: str = "") -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "never"
    text = f"{x:.{digits}g}"
    return f"{text} {unit}".rstrip()


def _sci(x: Optional[float], unit: str = "s") -> str:
    """``4.29e-4 s``: three digits, a compact exponent."""
    if x is None or not math.isfinite(x):
        return "n/a"
    mantissa, exponent = f"{x:.2e}".split("e")
    return f"{mantissa}e{int(exponent)} {unit}"


def _s(x: float) -> str:
    """A time in seconds, 2 decimals (records are 5 ms apart)."""
    return "never" if not math.isfinite(x) else f"{x:.2f} s"


def _within_factor(x: float, target: float, factor: float = 2.0) -> bool:
    return math.isfinite(x) and target / factor <= x <= target * factor


def _rel_change(a: float, b: float) -> float:
    return abs(a - b) / abs(b) if b else float("inf")


def _claim(number: str, claim: str, where: str, paper: str, flexarm: str, verdict: str,
           why: str) -> Dict[str, str]:
    assert verdict in VERDICTS, verdict
    return {"id": number, "claim": claim, "where": where, "paper": paper, "flexarm": flexarm,
            "verdict": verdict, "why": why}


@dataclass(frozen=True)
class _Runs:
    """What every claim reads: the completed runs, their summaries and the failed runs' records."""

    runs: Mapping[str, Results]
    failures: Mapping[str, Mapping[str, Any]]
    s: Mapping[str, Dict[str, Any]]

    def unpack(self):
        r, s = self.runs, self.s
        return (r["nominal"], r["comparison_rbf"], r["comparison_boundary"], s, s["nominal"],
                s["comparison_rbf"], s["comparison_boundary"])


@dataclass(frozen=True)
class ClaimCheck:
    """One check of the claims table: the ids of the rows it writes, the criteria it applies (keys of
    :data:`CRITERIA`) and the function that measures and judges."""

    ids: tuple
    criteria: tuple
    check: Callable[[_Runs], List[Dict[str, str]]]


def _tracking_in_about_1s(c: _Runs) -> List[Dict[str, str]]:
    """claim 1: the RBF estimate tracks a(t) in about 1 s (nominal, Fig. 4)."""
    nom, cr, cb, s, sn, scr, scb = c.unpack()
    out: List[Dict[str, str]] = []
    tr = sn["a_hat_tracking_time"]
    ok = _within_factor(tr, 1.0)
    out.append(_claim(
        "1", "the RBF estimate â tracks a(t) in about 1 s", "§5, Fig. 4, nominal case", "about 1 s",
        f"|a − â| ≤ 2 % of a from {_s(tr)} on (first inside the band at {_s(sn['a_hat_first_within_time'])})",
        "reproduced" if ok else "not reproduced",
        f"the estimate settles into the 2 % band at {_s(tr)} and stays there, consistent with "
        "'about 1 s'" if ok else
        f"the estimate settles into the 2 % band at {_s(tr)}, not within a factor 2 of 1 s"))
    return out


def _joint_errors_converge(c: _Runs) -> List[Dict[str, str]]:
    """claim 2: the joint errors converge to zero (Figs. 3, 9(a))."""
    nom, cr, cb, s, sn, scr, scb = c.unpack()
    out: List[Dict[str, str]] = []
    e_end = max(abs(x[f"final_error_theta{i}"]) for x in (sn, scr) for i in (1, 2))
    settle = [x[f"settling_time_theta{i}"] for x in (sn, scr) for i in (1, 2)]
    ok = all(math.isfinite(v) for v in settle) and e_end < 1e-3
    out.append(_claim(
        "2", "the joint position errors converge to zero", "§5, Figs. 3 and 9(a)", "e1, e2 → 0",
        f"2 % settling θ1/θ2: nominal {_s(sn['settling_time_theta1'])}/{_s(sn['settling_time_theta2'])}, "
        f"comparison {_s(scr['settling_time_theta1'])}/{_s(scr['settling_time_theta2'])}; "
        f"|e| at 15 s ≤ {_sci(e_end, 'rad')}",
        "reproduced" if ok else "not reproduced",
        f"both joints settle well within the run and the errors at 15 s are below "
        f"{_g(10 ** math.ceil(math.log10(max(e_end, 1e-300))), 1, 'rad')}" if ok else "a joint error does not settle or stays above 1e-3 rad"))
    return out


def _vibration_suppressed(c: _Runs) -> List[Dict[str, str]]:
    """claim 3: the vibration of both links is suppressed (Figs. 5, 6, 9(c)-(d))."""
    nom, cr, cb, s, sn, scr, scb = c.unpack()
    out: List[Dict[str, str]] = []
    rows = []
    ok = True
    decades = float("inf")
    for label, x in (("nominal", sn), ("comparison", scr)):
        for i in (1, 2):
            peak, resid = x[f"peak_tip_deflection_{i}"], x[f"residual_tip_deflection_{i}"]
            ok = ok and resid < 0.01 * peak
            decades = min(decades, math.log10(peak / resid) if resid > 0 else float("inf"))
        rows.append(f"{label}: peaks {x['peak_tip_deflection_1']:.3f}/{x['peak_tip_deflection_2']:.3f} m → "
                    f"≤ {_g(max(x['residual_tip_deflection_1'], x['residual_tip_deflection_2']) * 1e6, 2, 'µm')}")
    out.append(_claim(
        "3", "the elastic vibration of both links is suppressed", "§5, Figs. 5, 6, 9(c), 9(d)",
        "deflections decay to zero",
        "|u1(L1)|, |u2(L2)| over the last 1 s: " + "; ".join(rows),
        "reproduced" if ok else "not reproduced",
        f"the tip deflections decay by more than {math.floor(decades):d} orders of magnitude from their "
        "peaks; what remains is a micrometre ripple of the almost undamped high modes excited by the "
        "t = 0 step" if ok else
        "a residual tip deflection exceeds 1 % of its peak"))
    return out


def _rbf_coincides_from_3_2s(c: _Runs) -> List[Dict[str, str]]:
    """claims 4a, 4b: the RBF estimate coincides with a(t) from 3.2 s (comparison, Fig. 9(b))."""
    nom, cr, cb, s, sn, scr, scb = c.unpack()
    out: List[Dict[str, str]] = []
    err = _max_rel_error(cr, 3.2, float(cr.t[-1]))
    ok = err <= 0.02
    out.append(_claim(
        "4a", "the RBF estimate coincides with a(t) from 3.2 s to 15 s", "§5, Fig. 9(b), comparison case",
        "coincides on 3.2–15 s",
        f"max |a − â|/a over 3.2–15 s = {_g(err * 100, 2, '%')}",
        "reproduced" if ok else "not reproduced",
        "on the whole interval the estimate is inside the 2 % band" if ok else
        "the estimate leaves the 2 % band inside the interval"))
    tr = scr["a_hat_tracking_time"]
    bands = [tracking_time(cr, b) for b in (0.005, 0.01, 0.05)]
    ok = _within_factor(tr, 3.2)
    out.append(_claim(
        "4b", "... and only from 3.2 s (the onset of the coincidence)", "§5, Fig. 9(b), comparison case",
        "3.2 s",
        f"{_s(tr)} (with a 0.5 %, 1 %, 5 % band: {', '.join(_s(b) for b in bands)})",
        "reproduced" if ok else "not reproduced",
        "the onset agrees within a factor 2" if ok else
        "flexarm's estimate coincides several times earlier whatever the band, so the paper's later "
        "onset does not follow from the published parameters, which flexarm uses as printed"))
    return out


def _gain_condition(c: _Runs) -> List[Dict[str, str]]:
    """claim 7: the gain condition (82)."""
    nom, cr, cb, s, sn, scr, scb = c.unpack()
    out: List[Dict[str, str]] = []
    k5, bound, sat = nom.config.gain_condition()
    _, bound_c, sat_c = cr.config.gain_condition()
    ok = sat and sat_c and abs(bound - 2.29) < 0.005
    out.append(_claim(
        "7", "k5 = 10 > (ρ2 L2 + m̄t)/(2 m̲2) = 2.29", "§5, eq. (82)", "2.29",
        f"{bound:.4f} (nominal), {bound_c:.4f} (Tables 1-2)",
        "reproduced" if ok else "not reproduced",
        "the bound evaluates to the printed value and k5 = 10 satisfies it in both cases" if ok else
        "the bound differs from the printed value or is violated"))
    return out


def _paper_time_step(c: _Runs) -> List[Dict[str, str]]:
    """claim 8: Δt = 5e-4 s with forward differences in time."""
    nom, cr, cb, s, sn, scr, scb = c.unpack()
    runs, failures = c.runs, c.failures
    out: List[Dict[str, str]] = []
    lim_n = nom.diagnostics.get("stability_limit")
    lim_c = cr.diagnostics.get("stability_limit")
    fails = {k: v for k, v in failures.items()}
    fn, fc = fails.get("nominal_explicit_paper_dt", {}), fails.get("comparison_explicit_paper_dt", {})
    ex = runs.get("nominal_explicit")
    se = s.get("nominal_explicit")
    diffs = ""
    if se is not None and ex is not None:
        dp = max(_rel_change(se[f"peak_tip_deflection_{i}"], sn[f"peak_tip_deflection_{i}"]) for i in (1, 2))
        ds = max(abs(se[f"settling_time_theta{i}"] - sn[f"settling_time_theta{i}"]) for i in (1, 2))
        diffs = (f"; explicit at Δt = {_sci(ex.config.time.dt)} vs trapezoidal at 5e-4 s: peak tip "
                 f"deflections differ by {_g(dp * 100, 2, '%')}, settling times by {ds * 1e3:.0f} ms")
    blew = bool(fn.get("failed")) and bool(fc.get("failed"))

    def _fail(f: Mapping[str, Any]) -> str:
        if not f:
            return "not run"
        if not f.get("failed"):
            return "completed"
        return f"fails at step {f['step']} (t = {f['time'] * 1e3:.1f} ms, {f['component']})"

    out.append(_claim(
        "8", "Δt = 5e-4 s with central differences in space and forward differences in time",
        "§5, text", "Δt = 5e-4 s, stable",
        f"explicit stability limit {_sci(lim_n)} (nominal), {_sci(lim_c)} (Tables 1-2); "
        f"at Δt = 5e-4 s the explicit scheme {_fail(fn)} (nominal), {_fail(fc)} (Tables 1-2){diffs}",
        "not reproduced" if blew else "reproduced",
        "the stated scheme is unstable at the stated step on the stated grid, so flexarm's figures use "
        "the implicit trapezoidal rule at Δt = 5e-4 s, which the explicit scheme at a stable step "
        "confirms" if blew else "the explicit scheme runs at the stated step"))
    return out


def _paper_grid(c: _Runs) -> List[Dict[str, str]]:
    """claim 9: Δx = 0.06 m."""
    nom, cr, cb, s, sn, scr, scb = c.unpack()
    runs = c.runs
    out: List[Dict[str, str]] = []
    sf = s.get("nominal_fine_grid")
    if sf is not None:
        fine = runs["nominal_fine_grid"].config
        dp = max(_rel_change(sf[f"peak_tip_deflection_{i}"], sn[f"peak_tip_deflection_{i}"]) for i in (1, 2))
        dsr = max(_rel_change(sf[f"settling_time_theta{i}"], sn[f"settling_time_theta{i}"]) for i in (1, 2))
        ok = dp < 0.01 and dsr < 0.01
        text = (f"N1 = {nom.config.N1} (h1 = {nom.config.h1:.4g} m), N2 = {nom.config.N2} "
                f"(h2 = {nom.config.h2:.4g} m, as 0.8/0.06 is not an integer); halving Δx "
                f"(N1 = {fine.N1}, N2 = {fine.N2}) changes the peak tip deflections by "
                f"{_g(dp * 100, 2, '%')} and the settling times by {_g(dsr * 100, 2, '%')}")
        why = ("the stated grid is used (link 2 rounded to whole cells) and is fine enough for every "
               "figure" if ok else "the results still change noticeably when the grid is refined")
    else:  # pragma: no cover - reproduce always runs the fine grid
        ok, text, why = False, "fine-grid run missing", "no refinement check available"
    out.append(_claim("9", "Δx = 0.06 m", "§5, text", "Δx = 0.06 m", text,
                      "reproduced" if ok else "not reproduced", why))
    return out


def _untestable_statements(c: _Runs) -> List[Dict[str, str]]:
    """claims 10, 11: statements the text alone does not let flexarm check."""
    nom, cr, cb, s, sn, scr, scb = c.unpack()
    out: List[Dict[str, str]] = []
    out.append(_claim(
        "10", "the peak deflections of 'our method' are slightly larger", "§5, Figs. 5-6",
        "'slightly larger' (than what is not said)",
        f"nominal peaks |u1(L1)| = {sn['peak_tip_deflection_1']:.3f} m, |u2(L2)| = "
        f"{sn['peak_tip_deflection_2']:.3f} m",
        "not testable",
        "Figs. 5-6 show a single method and the text names no reference to compare the peaks with"))
    out.append(_claim(
        "11", "the deflection scale of Fig. 9(c)-(d)", "Fig. 9(c), 9(d), axis ticks",
        "u1 axis 0.2 … −0.8 m, u2 axis 0 … −0.15 m",
        f"comparison case (RBF): peak |u1(L1)| = {scr['peak_tip_deflection_1']:.3f} m, "
        f"|u2(L2)| = {scr['peak_tip_deflection_2']:.3f} m (both negative)",
        "not testable",
        "only the axis tick labels survive in the paper's text, not the curves; flexarm's peaks "
        f"are {scr['peak_tip_deflection_1'] / 0.8 * 100:.0f} % (u1) and "
        f"{scr['peak_tip_deflection_2'] / 0.15 * 100:.0f} % (u2) of the printed negative axis ranges"))
    return out


def _baseline_needs_6s(c: _Runs) -> List[Dict[str, str]]:
    """claim 5: the pure boundary control of Ref. [6] needs about 6 s (comparison, Fig. 9(b)).

    Ref. [6]'s law is not given in the paper; the faithful stand-in is ``adaptive`` (the boundary
    law with masses adapted by the Lyapunov gradient), beside the fixed estimate ``boundary``."""
    cb, ca = c.runs["comparison_boundary"], c.runs["comparison_adaptive"]
    ta, tb, ti = (c.s[n]["a_hat_tracking_time"] for n in
                  ("comparison_adaptive", "comparison_boundary", "comparison_identifier"))
    off_a = (ca.a_hat[-1] - ca.a[-1]) / ca.a[-1]
    off_b = (cb.a_hat[-1] - cb.a[-1]) / cb.a[-1]
    return [_claim(
        "5", "with pure boundary control (Ref. [6]) the estimate needs about 6 s",
        "§5, Fig. 9(b), comparison case", "about 6 s",
        f"adaptive boundary law (Lyapunov gradient, no oracle): {_s(ta)}, â at 15 s "
        f"{_g(off_a * 100, 2, '%')} from a (m̂2 {ca.config.controller.m2_hat:g} → {ca.W[-1, 0]:.3f} kg, "
        f"true {ca.config.plant.m2:g} kg); fixed estimate: {_s(tb)}, {_g(off_b * 100, 2, '%')} at 15 s; "
        f"least-squares identifier (no oracle): {_s(ti)}",
        "reproduced" if _within_factor(ta, 6.0) else "not testable",
        "the adaptive baseline settles within a factor 2 of 6 s" if _within_factor(ta, 6.0) else
        "the paper does not give Ref. [6]'s law; a Lyapunov-consistent adaptive boundary law cannot "
        "reach a in 6 s or ever, because its drive k5 ż1E² is never negative and carries no sign of the "
        "error (its masses only rise, then freeze), and a fixed estimate cannot converge by "
        "construction; an oracle-free identifier converges far sooner, so 6 s is no property of "
        "boundary control")]


def _rbf_faster(c: _Runs) -> List[Dict[str, str]]:
    """claims 6a, 6b: with the RBF the estimate and the angles converge faster than with the
    baseline, in less than 5 s (comparison, Fig. 9(a)-(b)); the baseline is ``adaptive``."""
    scr, sca = c.s["comparison_rbf"], c.s["comparison_adaptive"]
    tr, ta = scr["a_hat_tracking_time"], sca["a_hat_tracking_time"]
    ti = c.s["comparison_identifier"]["a_hat_tracking_time"]
    ta0 = c.s["comparison_alpha0"]["a_hat_tracking_time"]
    ok_a = math.isfinite(tr) and tr < 5.0 and (not math.isfinite(ta) or tr < ta)
    out = [_claim(
        "6a", "with the RBF the estimate reaches its real value faster, in less than 5 s",
        "§5, Fig. 9(b), comparison case", "< 5 s, faster than pure boundary",
        f"RBF {_s(tr)}; adaptive boundary baseline {_s(ta)}; the RBF without the oracle (α = 0) "
        f"{_s(ta0)}; oracle-free identifier {_s(ti)}",
        "reproduced" if ok_a else "not reproduced",
        ("the RBF enters the 2 % band well before 5 s and the baseline never does, but only because "
         "(41) reads the true a(t): without it the RBF never does either (row N2), and an oracle-free "
         "identifier is faster still") if ok_a else
        "the RBF estimate is not inside the band before 5 s or not before the baseline's")]
    t_r = [scr[f"settling_time_theta{i}"] for i in (1, 2)]
    t_b = [sca[f"settling_time_theta{i}"] for i in (1, 2)]
    under5 = all(math.isfinite(v) and v < 5.0 for v in t_r)
    gains = [(b - r) / b if math.isfinite(b) and b > 0 else float("nan") for r, b in zip(t_r, t_b)]
    faster = (any(g >= 0.05 for g in gains if math.isfinite(g))
              and all(g >= 0 for g in gains if math.isfinite(g)))
    out.append(_claim(
        "6b", "... read as: the joint angles converge faster, in less than 5 s", "§5, Fig. 9(a), comparison case",
        "< 5 s, faster than pure boundary",
        f"2 % settling θ1/θ2: RBF {_s(t_r[0])}/{_s(t_r[1])}, adaptive boundary baseline "
        f"{_s(t_b[0])}/{_s(t_b[1])}",
        "reproduced" if under5 and faster else "not reproduced",
        "both settle in less than 5 s and the RBF is faster" if under5 and faster else
        ("both laws settle in less than 5 s, but the RBF is not meaningfully faster: the joint loops "
         "are set by k1-k4, which the laws share" if under5 else "the RBF run does not settle within 5 s")))
    return out


def _network_is_a_scalar_filter(c: _Runs) -> List[Dict[str, str]]:
    """row N1: with σ = 2000 the six Gaussians are equal: the network is one state, a first-order
    filter of the true a(t)."""
    nom = c.runs["nominal"]
    cfg, g = nom.config, nom.config.controller
    p = np.column_stack([nom.theta[:, 0] - cfg.target.theta1d, nom.theta[:, 1] - cfg.target.theta2d,
                         nom.dtheta, nom.tip])                                           # (40)
    centers, sigma = np.asarray(g.centers), np.asarray(g.sigma)
    rbf_phi = get_plant().twin.rbf_phi                                                 # the twin's Φ
    phi = np.array([rbf_phi(pk, centers, sigma) for pk in p])                          # (35)-(36)
    spread = float(np.max(np.ptp(nom.W, axis=1)))
    K = (phi ** 2).sum(axis=1)
    # the one-state law x' = K (α (a - x) + β k5 ż1E²), trapezoid rule over the records
    z2 = nom.tip_velocity[:, 0] ** 2
    x = np.empty_like(nom.a)
    x[0] = nom.a_hat[0]
    for n in range(len(nom.t) - 1):
        h = nom.t[n + 1] - nom.t[n]
        f0 = K[n] * (g.alpha * nom.a[n] + g.beta * g.k5 * z2[n])
        f1 = K[n + 1] * (g.alpha * nom.a[n + 1] + g.beta * g.k5 * z2[n + 1])
        x[n + 1] = (x[n] * (1 - 0.5 * h * K[n] * g.alpha) + 0.5 * h * (f0 + f1)) / (1 + 0.5 * h * K[n + 1] * g.alpha)
    dev = float(np.max(np.abs(x - nom.a_hat)))
    tau = 1.0 / (float(np.mean(K)) * g.alpha) if g.alpha > 0 else float("inf")
    scalar = float(phi.max() - phi.min()) < 1e-3 and spread < 1e-3
    return [_claim(
        "N1", "the RBF network approximates the uncertain function a(t)", "§4, (35)-(41)",
        "â = Wᵀ Φ learns a(t)",
        f"nominal run: every Φ_j in [{phi.min():.7f}, {phi.max():.7f}], the {len(g.W0)} weights within "
        f"{spread:.2g} kg of each other; the one-state law â' = ΣΦ_j² (α (a − â) + β k5 ż1E²), a "
        f"{tau * 1e3:.0f} ms filter of the true a, integrated over the records, reproduces â to {dev:.2g} kg",
        "not reproduced" if scalar else "reproduced",
        ("with σ = 2000 the Gaussians are constant over the whole run, so the network is one scalar state: "
         "its 'tracking' is a first-order filter of the true a(t), which (41) reads; it approximates "
         "no function") if scalar else "the basis functions differ over the run: the network is not a scalar filter")]


def _oracle_dependence(c: _Runs) -> List[Dict[str, str]]:
    """row N2: without the oracle term α (a - â) of (41) the RBF estimate does not converge."""
    rows = []
    far = True
    for case in ("nominal", "comparison"):
        r = c.runs[f"{case}_alpha0"]
        off = abs(r.a_hat[-1] - r.a[-1]) / r.a[-1]
        far = far and off > 0.02
        rows.append(f"{case}: â at 15 s {off * 100:.0f} % from a ({_s(c.s[f'{case}_alpha0']['a_hat_tracking_time'])} in the 2 % band)")
    return [_claim(
        "N2", "the adaptation law (41) makes â converge to a(t)", "§4, (41), Theorem",
        "â → a, using 'the real value of a(t)'",
        "the RBF law with α = 0 (the term that reads a removed): " + "; ".join(rows),
        "not reproduced" if far else "reproduced",
        "the convergence rests entirely on reading the true a(t), which is not measurable on a real "
        "arm (it holds the unknown m2 and mt); the β k5 ż1E² term alone only raises â" if far else
        "the estimate converges without the oracle term too")]


def _gain_condition_rate(c: _Runs) -> List[Dict[str, str]]:
    """row N3: the gain condition (72) assumes |θ̇2| <= 1 rad/s."""
    nom = c.runs["nominal"]
    p, g = nom.config.plant, nom.config.controller
    w = float(np.max(np.abs(nom.dtheta[:, 1])))
    bound = (p.rho2 * p.L2 + g.mt_max) * max(w, 1.0) / (2.0 * g.m2_min)
    ok = g.k5 > bound
    return [_claim(
        "N3", "k5 > (ρ2 L2 + m̄t)/(2 m̲2) guarantees k5 a + ½ ȧ > 0", "§4, (72)",
        "(72), with |sin 2θ2 θ̇2| ≤ 1 taken for granted",
        f"the nominal run reaches max |θ̇2| = {w:.3f} rad/s, so the bound is "
        f"(ρ2 L2 + m̄t) max|θ̇2|/(2 m̲2) = {bound:.2f}; k5 = {g.k5:g}",
        "reproduced" if ok else "not reproduced",
        "the proof silently assumes |θ̇2| ≤ 1 rad/s, which the nominal run exceeds; k5 = 10 satisfies "
        "the corrected bound too" if ok else "k5 does not satisfy the bound with the measured |θ̇2|")]


def _oracle_free_estimation(c: _Runs) -> List[Dict[str, str]]:
    """row N4: what an oracle-free law achieves (the paper's motivation: m2, mt are unknown)."""
    parts, ok = [], True
    for case in ("nominal", "comparison"):
        ti = c.s[f"{case}_identifier"]["a_hat_tracking_time"]
        ri = c.runs[f"{case}_identifier"]
        ok = ok and math.isfinite(ti) and ti < 5.0
        parts.append(f"{case}: identifier in the 2 % band from {_s(ti)}, â at 15 s within "
                     f"{abs(ri.a_hat[-1] - ri.a[-1]) / ri.a[-1]:.1e} of a")
    ca = c.runs["comparison_adaptive"]
    parts.append(f"adaptive boundary law: never ({(ca.a_hat[-1] - ca.a[-1]) / ca.a[-1] * 100:+.0f} % at 15 s)")
    return [_claim(
        "N4", "the uncertain a(t) can be estimated online from the boundary signals",
        "§1, §4 (the motivation: m2, mt unknown)", "an estimate of a(t) without knowing m2, mt",
        "; ".join(parts),
        "reproduced" if ok else "not reproduced",
        "a least-squares identifier on the tip-1 balance (docs/model.md §4), which never receives "
        "a(t), identifies m2 and mt well within 5 s; the paper's own law does not (N2)" if ok else
        "the oracle-free identifier does not enter the 2 % band within 5 s")]


#: Every check of the claims table, in the table's order.
CLAIMS: List[ClaimCheck] = [
    ClaimCheck(("1",), ("about", "band"), _tracking_in_about_1s),
    ClaimCheck(("2",), ("converge",), _joint_errors_converge),
    ClaimCheck(("3",), ("suppressed",), _vibration_suppressed),
    ClaimCheck(("4a", "4b"), ("band", "about"), _rbf_coincides_from_3_2s),
    ClaimCheck(("5",), ("about", "band", "baseline"), _baseline_needs_6s),
    ClaimCheck(("6a", "6b"), ("band", "faster", "baseline"), _rbf_faster),
    ClaimCheck(("7",), (), _gain_condition),
    ClaimCheck(("8",), ("grid",), _paper_time_step),
    ClaimCheck(("9",), ("grid",), _paper_grid),
    ClaimCheck(("10", "11"), (), _untestable_statements),
    ClaimCheck(("N1",), (), _network_is_a_scalar_filter),
    ClaimCheck(("N2",), ("band",), _oracle_dependence),
    ClaimCheck(("N3",), (), _gain_condition_rate),
    ClaimCheck(("N4",), ("band",), _oracle_free_estimation),
]


def claims(runs: Mapping[str, Results], failures: Mapping[str, Mapping[str, Any]]) -> List[Dict[str, str]]:
    """The claims table of Section 5, each claim beside what flexarm measures.

    ``runs`` maps the names of :data:`RUNS` to their Results; ``failures`` maps the names of
    :data:`FAILING_RUNS` to the record :func:`reproduce` keeps of them (``failed``, ``time``, ``step``,
    ``component``, ``message``).  Returns one dict per row: id, claim, where, paper, flexarm,
    verdict (one of :data:`VERDICTS`) and why (one sentence).  Each row comes from one check of
    :data:`CLAIMS`; rows N1-N4 are findings about the paper's method beyond its Section 5.
    """
    ctx = _Runs(runs=runs, failures=failures, s={name: summarize(res) for name, res in runs.items()})
    out: List[Dict[str, str]] = []
    for check in CLAIMS:
        rows = check.check(ctx)
        assert tuple(r["id"] for r in rows) == check.ids, (check.ids, [r["id"] for r in rows])
        out += rows
    return out


# ---------------------------------------------------------------------------------------------
# text


def _cell(text: str) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def format_claims(rows: List[Dict[str, str]]) -> str:
    """The claims table as Markdown."""
    lines = ["| # | claim (where) | paper | flexarm measures | verdict | why |",
             "|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['id']} | {_cell(r['claim'])} ({_cell(r['where'])}) | {_cell(r['paper'])} | "
                     f"{_cell(r['flexarm'])} | **{r['verdict']}** | {_cell(r['why'])} |")
    return "\n".join(lines)
