"""The goals `pushlab report models` judges (the learner issue's), as limits `--goal` may replace. Kept apart from
the report's code so the command line can offer them without importing torch."""

from __future__ import annotations

from services.runtime.goal_line import Limit

#: the best model (chosen on validation) within this factor of the noise floor, on the test set
FLOOR_FACTOR = 1.25
#: N2 better than B0 with this many training pushes; the learned model chosen on validation better than the
#: analytic one with this many
N2_VS_B0_PUSHES = 300
LEARNED_VS_ANALYTIC_PUSHES = 100

#: the uncertainty issue: the best probabilistic model's mean no worse than this factor of the best point model's
PROBABILISTIC_MEAN_RATIO = 1.05
#: its 68 % and 95 % regions' coverage within this many percentage points of nominal, each output and joint
COVERAGE_GAP_POINTS = 5.0

#: the best model with the box's pose as input at most this factor of the best without it (test error)
POSE_RATIO = 0.8

REPORT_LIMITS = (
    Limit(
        "floor_factor",
        "the best model (chosen on validation) within {limit}x of the any-start noise floor (what the thesis "
        "features can reach)",
        FLOOR_FACTOR,
    ),
    Limit("n2_vs_b0_ratio", f"N2 / B0 test error <= {{limit}} with {N2_VS_B0_PUSHES} training pushes", 1.0),
    Limit(
        "learned_vs_analytic_ratio",
        f"the learned model chosen on validation / analytic test error <= {{limit}} with "
        f"{LEARNED_VS_ANALYTIC_PUSHES} pushes",
        1.0,
    ),
    Limit(
        "probabilistic_mean_ratio",
        "the best probabilistic model's (on validation) test error <= {limit}x the best point model's",
        PROBABILISTIC_MEAN_RATIO,
    ),
    Limit(
        "coverage_gap_points",
        "its 68 % and 95 % coverage within {limit} points of nominal (each output and joint)",
        COVERAGE_GAP_POINTS,
    ),
    Limit(
        "nll_gain",
        "NLL of hetero or ensemble below the constant-variance model's by >= {limit} nats",
        0.0,
        at_most=False,
    ),
    Limit(
        "pose_ratio",
        "the best model with the box's pose as input (on validation) <= {limit}x the best without it (test error)",
        POSE_RATIO,
    ),
)
