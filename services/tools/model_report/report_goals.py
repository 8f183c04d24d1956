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

REPORT_LIMITS = (
    Limit("floor_factor", "the best model (chosen on validation) within {limit}x of the noise floor", FLOOR_FACTOR),
    Limit("n2_vs_b0_ratio", f"N2 / B0 test error <= {{limit}} with {N2_VS_B0_PUSHES} training pushes", 1.0),
    Limit(
        "learned_vs_analytic_ratio",
        f"the learned model chosen on validation / analytic test error <= {{limit}} with "
        f"{LEARNED_VS_ANALYTIC_PUSHES} pushes",
        1.0,
    ),
)
