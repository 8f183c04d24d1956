"""The report's arithmetic: the noise floor's spread, the learning curve's sizes, and the goals judged from runs."""

import numpy as np
import pytest

from services.learner.evaluation import Errors
from services.runtime.goal_line import Goal
from services.tools.model_report.model_study import (
    Candidate,
    CurvePoint,
    ModelRuns,
    best_on_validation,
    curve_sizes,
    judge_goals,
)
from services.tools.model_report.noise_floor import spread
from services.tools.model_report.report_goals import REPORT_LIMITS


def test_the_spread_is_the_mean_distance_to_each_pushs_mean_outcome() -> None:
    a = np.array([[0.01, 0.0, 0.0], [0.03, 0.0, 0.0]])  # 1 cm either side of 2 cm
    b = np.array([[0.0, 0.02, 0.1], [0.0, 0.02, -0.1]])  # +-0.1 rad around 0
    s = spread([a, b], rotation_weight=0.5)
    two = np.sqrt(2.0)  # two repeats: sqrt(n / (n - 1)) for the mean they share
    assert s.translation_cm == pytest.approx(two * (1.0 + 0.0) / 2)
    assert s.rotation_rad == pytest.approx(two * (0.0 + 0.1) / 2)
    assert s.se2_m == pytest.approx(two * (0.01 + 0.05) / 2)
    wrapped = np.array([[0.0, 0.0, np.pi - 0.01], [0.0, 0.0, -np.pi + 0.01]])  # 0.02 rad apart across +-pi
    assert spread([wrapped], 0.5).rotation_rad == pytest.approx(two * 0.01)


def test_the_spread_of_few_repeats_estimates_the_distance_to_the_true_mean() -> None:
    """What a model predicting each push's true mean scores: 2,000 pushes of 10 Gaussian repeats (x, y 1 mm,
    yaw 5 mrad) land within 1 % of it, where their distance to their own mean reads 5 % low."""
    rng = np.random.default_rng(3)
    offsets = rng.normal(0.0, [0.001, 0.001, 0.005], size=(2000, 10, 3))
    to_true = float(np.mean(np.hypot(offsets[..., 0], offsets[..., 1]) + 0.5 * np.abs(offsets[..., 2])))
    s = spread([0.02 + o for o in offsets], rotation_weight=0.5)
    assert s.se2_m == pytest.approx(to_true, rel=0.01)
    assert s.se2_m / np.sqrt(10 / 9) < 0.96 * to_true


def test_the_curve_ends_at_the_whole_training_set() -> None:
    assert curve_sizes(1920) == [30, 100, 300, 1000, 1920]
    assert curve_sizes(240) == [30, 100, 240]


def _runs(name: str, test_m: float, validation_m: float | None = None) -> ModelRuns:
    validation = validation_m if validation_m is not None else test_m
    return ModelRuns(
        name, False, [Errors(test_m * 30, test_m / 2, test_m)] * 3,
        validation_errors=[Errors(validation * 30, validation / 2, validation)] * 3,
    )  # fmt: skip


def _point(name: str, pushes: int, test_m: float, validation_m: float | None = None) -> CurvePoint:
    return CurvePoint(name, pushes, [test_m], [validation_m if validation_m is not None else test_m])


def test_the_best_model_is_chosen_on_validation_never_on_test() -> None:
    """The old report took the lowest test error; a model that is worse on validation is not chosen for being
    lucky on the test set."""
    lucky, sound = _runs("N1", test_m=0.0040, validation_m=0.0060), _runs("N2", test_m=0.0045, validation_m=0.0050)
    assert best_on_validation([lucky, sound]) is sound
    goal = Goal(REPORT_LIMITS)
    judge_goals([_runs("analytic", 0.006), lucky, sound], [], 0.004, goal)
    assert "N2 (best on validation) test 4.50 mm = 1.12x the floor 4.00 mm" in goal.line("t")


def test_goals_are_judged_at_their_curve_sizes_without_the_hybrid() -> None:
    comparison = [_runs("analytic", 0.006), _runs("N2", 0.0049)]
    curve = [
        _point("B0", 300, 0.011), _point("N2", 300, 0.008), _point("analytic", 100, 0.006),
        _point("N1", 100, 0.0055, validation_m=0.0050), _point("N2", 100, 0.0070, validation_m=0.0060),
    ]  # fmt: skip
    goal = Goal(REPORT_LIMITS)
    judge_goals(comparison, curve, floor_se2_m=0.004, goal=goal)
    assert goal.met, goal.line("t")
    assert "N1 (best learned on validation) 5.50 mm, analytic 6.00 mm" in goal.line("t")


def test_a_win_only_at_another_size_or_by_the_hybrid_does_not_count() -> None:
    """The old goal passed if any model at any size <= 100 beat the analytic one, the hybrid (the analytic fit
    plus a correction) included."""
    curve = [
        _point("B0", 300, 0.011), _point("N2", 300, 0.008),
        _point("analytic", 30, 0.006), _point("N1", 30, 0.005),  # a win at 30 pushes: not the goal's size
        _point("analytic", 100, 0.006), _point("hybrid", 100, 0.004, validation_m=0.003),  # not learned alone
        _point("N1", 100, 0.0065),
    ]  # fmt: skip
    goal = Goal(REPORT_LIMITS)
    judge_goals([_runs("analytic", 0.006), _runs("N2", 0.0049)], curve, floor_se2_m=0.004, goal=goal)
    assert not goal.met and "N1 (best learned on validation) 6.50 mm, analytic 6.00 mm" in goal.line("t")


def test_a_goal_without_its_data_is_not_met() -> None:
    goal = Goal(REPORT_LIMITS)
    judge_goals([_runs("N2", 0.0049)], [], floor_se2_m=None, goal=goal)
    line = goal.line("t")
    assert goal.exit_code == 1 and "no noise floor measured" in line and "no curve point at 300" in line


def test_the_floor_goal_takes_a_probabilistic_model_that_is_best_on_validation() -> None:
    """The issue asks for the best model without pose: the GP's mean is a prediction like any point model's."""
    goal = Goal(REPORT_LIMITS)
    gp = Candidate("GP", validation_m=0.0041, test_m=0.0040)
    judge_goals([_runs("hybrid", 0.0049, validation_m=0.0051)], [], 0.0035, goal, others=(gp,))
    assert "GP (best on validation) test 4.00 mm = 1.14x the floor 3.50 mm" in goal.line("t")
    goal = Goal(REPORT_LIMITS)
    worse = Candidate("GP", validation_m=0.0060, test_m=0.0030)  # lucky on test, not chosen
    judge_goals([_runs("hybrid", 0.0049, validation_m=0.0051)], [], 0.0035, goal, others=(worse,))
    assert "hybrid (best on validation) test 4.90 mm" in goal.line("t")
