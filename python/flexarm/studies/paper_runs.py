"""The runs of the paper's Section 5 (:func:`run_specs`) and the rules of its claims table (:data:`CRITERIA`,
:data:`VERDICTS`): what :mod:`flexarm.studies.reproduce` runs and :mod:`flexarm.studies.claims` judges.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import List


from ..config import Config, comparison_config, paper_config


PAPER = ("He, Zhang & Jiang (2020), Adaptive Boundary Control of Flexible Manipulators with Parameter "
         "Uncertainty Based on RBF Neural Network, Shock and Vibration, Section 5")

#: The three verdicts of the claims table.
VERDICTS = ("reproduced", "not reproduced", "not testable")

#: The criterion behind each verdict (fixed; quoted in summary.md).
CRITERIA = {
    "about": "'about T' holds when the measured time lies within a factor 2 of T (T/2 ... 2T)",
    "band": "the estimate 'tracks' or 'coincides with' a when |a - â| <= 2 % of a, from that time "
            "to the end of the run",
    "converge": "joint errors converge when both angles settle into their 2 % band and |e_i| < 1e-3 "
                "rad at the end",
    "suppressed": "vibration is suppressed when the largest tip deflection over the last 1 s is "
                  "below 1 % of its peak, on both links",
    "faster": "one controller is faster when its 2 % time is at least 5 % shorter on one joint and "
              "not longer on the other",
    "grid": "a step is adequate when halving it (or the integrator) changes the peak tip "
            "deflections by < 1 % and the settling times by < 1 %",
    "baseline": "the paper's baseline, the 'pure boundary control' of its Ref. [6], is an adaptive "
                "boundary law whose update the paper does not give; flexarm's stand-in is 'adaptive' "
                "(the boundary law with the masses adapted by the Lyapunov gradient, oracle-free)",
}

#: Explicit-scheme check at half the paper's step (below the nominal limit 4.29e-4 s).
EXPLICIT_DT = 2.5e-4
#: Refined grid of the Δx check.
FINE_DX = 0.03
#: Length of the densely recorded start of the nominal run (zoom of the input figures).
START_DURATION = 0.02


@dataclass(frozen=True)
class RunSpec:
    """One run of :func:`reproduce`: a file stem, a one-line description and its configuration."""

    name: str
    description: str
    config: Config
    expect_failure: bool = False


def run_specs() -> List[RunSpec]:
    """The runs of :func:`reproduce`, in order (completed runs first, then the failing ones)."""
    nominal = paper_config()
    comparison = comparison_config()
    return [
        RunSpec("nominal", "nominal case, eq. (80)-(85), rbf controller (Figs. 3-8)", nominal),
        RunSpec("nominal_start", f"nominal case, first {START_DURATION * 1e3:g} ms recorded at every step "
                "(zoom panels of Figs. 7-8)",
                nominal.replace(**{"time.duration": START_DURATION,
                                   "time.record_every": nominal.time.dt})),
        RunSpec("comparison_rbf", "comparison case, Tables 1-2, rbf controller (Fig. 9)", comparison),
        RunSpec("comparison_boundary", "comparison case, Tables 1-2, pure boundary control with the fixed "
                "estimate (Fig. 9)", comparison.replace(**{"controller.kind": "boundary"})),
        RunSpec("comparison_adaptive", "comparison case, Tables 1-2, adaptive boundary control, the "
                "baseline of Ref. [6] (Fig. 9)", comparison.replace(**{"controller.kind": "adaptive"})),
        RunSpec("comparison_identifier", "comparison case, Tables 1-2, boundary control with the "
                "oracle-free least-squares identifier (Fig. 9)",
                comparison.replace(**{"controller.kind": "identifier"})),
        RunSpec("nominal_identifier", "nominal case, boundary control with the oracle-free identifier",
                nominal.replace(**{"controller.kind": "identifier"})),
        RunSpec("nominal_alpha0", "nominal case, rbf without the oracle term of (41) (alpha = 0)",
                nominal.replace(**{"controller.alpha": 0.0})),
        RunSpec("comparison_alpha0", "comparison case, rbf without the oracle term of (41) (alpha = 0)",
                comparison.replace(**{"controller.alpha": 0.0})),
        RunSpec("nominal_explicit", f"nominal case, the paper's explicit scheme at dt = {EXPLICIT_DT:g} s "
                "(below its stability limit)",
                nominal.replace(**{"time.integrator": "explicit", "time.dt": EXPLICIT_DT})),
        RunSpec("nominal_fine_grid", f"nominal case on the grid dx = {FINE_DX:g} m (half the paper's)",
                nominal.replace(**{"grid.dx": FINE_DX})),
        RunSpec("nominal_explicit_paper_dt", "nominal case, explicit scheme at the paper's dt = 5e-4 s "
                "(above its stability limit; limit check off)",
                nominal.replace(**{"time.integrator": "explicit"}), expect_failure=True),
        RunSpec("comparison_explicit_paper_dt", "comparison case, explicit scheme at the paper's "
                "dt = 5e-4 s (above its stability limit; limit check off)",
                comparison.replace(**{"time.integrator": "explicit"}), expect_failure=True),
    ]


#: Names of the runs that complete, and of those expected to fail.
RUNS = tuple(s.name for s in run_specs() if not s.expect_failure)
FAILING_RUNS = tuple(s.name for s in run_specs() if s.expect_failure)
