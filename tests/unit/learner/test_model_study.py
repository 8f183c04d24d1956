"""The report's arithmetic: the noise floor's spread, the learning curve's sizes, and the goals judged from runs."""

import numpy as np
import pytest

from services.learner.evaluation import Errors
from services.learner.model_study import CurvePoint, ModelRuns, curve_sizes, judge_goals
from services.learner.noise_floor import spread


def test_the_spread_is_the_mean_distance_to_each_pushs_mean_outcome() -> None:
    a = np.array([[0.01, 0.0, 0.0], [0.03, 0.0, 0.0]])  # 1 cm either side of 2 cm
    b = np.array([[0.0, 0.02, 0.1], [0.0, 0.02, -0.1]])  # +-0.1 rad around 0
    s = spread([a, b], rotation_weight=0.5)
    assert s.translation_cm == pytest.approx((1.0 + 0.0) / 2)
    assert s.rotation_rad == pytest.approx((0.0 + 0.1) / 2)
    assert s.se2_m == pytest.approx((0.01 + 0.05) / 2)
    wrapped = np.array([[0.0, 0.0, np.pi - 0.01], [0.0, 0.0, -np.pi + 0.01]])  # 0.02 rad apart across +-pi
    assert spread([wrapped], 0.5).rotation_rad == pytest.approx(0.01)


def test_the_curve_ends_at_the_whole_training_set() -> None:
    assert curve_sizes(1920) == [30, 100, 300, 1000, 1920]
    assert curve_sizes(240) == [30, 100, 240]


def _runs(name: str, se2_m: float) -> ModelRuns:
    return ModelRuns(name, False, [Errors(se2_m * 30, se2_m / 2, se2_m)] * 3)


def test_goals_are_judged_from_the_runs_and_the_curve() -> None:
    comparison = [_runs("analytic", 0.006), _runs("N2", 0.0049)]
    curve = [
        CurvePoint("B0", 300, [0.011]), CurvePoint("N2", 300, [0.008]), CurvePoint("analytic", 30, [0.006]),
        CurvePoint("N1", 30, [0.009]), CurvePoint("analytic", 100, [0.006]), CurvePoint("N1", 100, [0.0055]),
    ]  # fmt: skip
    floor, n2_b0, learned = judge_goals(comparison, curve, floor_se2_m=0.004)
    assert floor.met is True and "N2 4.90 mm = 1.22x" in floor.line()
    assert n2_b0.met is True and learned.met is True and "N1 5.50 mm at 100" in learned.line()
    floor, n2_b0, learned = judge_goals(comparison, curve[:2], floor_se2_m=0.003)
    assert floor.met is False and floor.line().endswith("the floor 3.00 mm)")
    assert learned.met is None and "not judged" in learned.line()
