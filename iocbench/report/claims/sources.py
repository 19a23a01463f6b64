"""Which claims are the paper's, and the sentence of the paper each one checks.

Rickenbach, Arcari, Zeilinger, "Time Dependent Inverse Optimal Control using Trigonometric Basis
Functions" (L4DC 2023). A claim whose id is listed in :data:`PAPER` is one of the paper's: the
report shows it in the table of the paper's claims with the quoted sentence and the section it is
in. Every other claim (identifiability, the paper's literal settings, the beyond-the-paper studies,
the selection grids) is one of the suite's own checks.
"""

from __future__ import annotations

import dataclasses

from iocbench.report.claims.types import Claim

PAPER_KIND, SUITE_KIND = "paper", "suite"

_DISCUSSION = "Results, Discussion"

#: {claim id: (section of the paper, the sentence quoted)}
PAPER = {
    "sliding_window_degrades": (
        'Problem Description, The Intuition of Using a "Sliding-window" Approach and Where it Fails',
        "as the order of time-dependency in Theta(t) increases, the validation error computed as in (9) grows "
        "due to the inability of the sliding window approach to capture the increasing degree of nonlinearity "
        "in time.",
    ),
    "ttd_below_spioc_sys1": (
        "Results, Multi-layer Spring-Damper System",
        "The proposed modelling of time dependency within the presented approach enables an improvement with "
        "respect to the vanilla spIOC [...]. We measure the improvement in terms of validation error",
    ),
    "ttd_below_spioc_sys2": (
        "Results, Inverted Double Pendulum",
        "Similarly to the previous example, the proposed approach shows again improved validation errors with "
        "respect to spIOC.",
    ),
    "generalises_Ts_N": (
        "Conclusion",
        "the proposed method thereby also provides high-quality predictions (i.e. low validation errors) when "
        "varying the sampling time, as well as the horizon length in the forward optimization problem.",
    ),
    "validation_predicts_transfer": (
        _DISCUSSION,
        "In general, a better estimate in terms of validation error results in better generalization capabilities.",
    ),
    "larger_E_no_degradation": (
        _DISCUSSION,
        "given the regularization parameter beta, a larger value of E does not lead to a degradation in terms of "
        "the validation error.",
    ),
    "unused_coefficients_zero": (
        _DISCUSSION,
        "by inspecting the elements of A it can be seen that the parameters associated with unused basis "
        "functions are close to zero.",
    ),
    "smaller_E_still_beats_spioc": (
        _DISCUSSION,
        "While the validation error increases when choosing fewer frequencies, the proposed approach still "
        "outperforms the spIOC estimate.",
    ),
}


def annotate(claim: Claim) -> Claim:
    """``claim`` with its kind (paper / suite, unless it names one), section and quote ("" for the
    suite's checks)."""
    section, quote = PAPER.get(claim.id, ("", ""))
    kind = claim.kind or (PAPER_KIND if claim.id in PAPER else SUITE_KIND)
    return dataclasses.replace(claim, kind=kind, section=section, quote=quote)
