"""The pose part of `pushlab report models`: every model kind that can take it (all but the analytic model, which
is physics of the push alone) trained once more on the same split with the box's pose on the table as four more
inputs, against the same kind without it; a figure and the goal that the pose is worth having."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from protocols.push_predictor import PushPredictor
from services.learner.config import LearnerConfig
from services.learner.evaluation import evaluate
from services.learner.model_runs import PROBABILISTIC_NAMES, train_model
from services.learner.training_data import TrainingData
from services.runtime.goal_line import Goal

#: the kinds trained with the pose: the point models but the analytic one, and the models with uncertainty
POSE_NAMES = ("hybrid", "B0", "N1", "N2", *PROBABILISTIC_NAMES)
#: `report models --quick`: one of each family (a look, not the figures)
QUICK_POSE_NAMES = ("hybrid", "N1", "GP")


@dataclass(frozen=True)
class PoseResult:
    """One model kind with and without the pose, one training run each (seed 0), on the same split."""

    name: str
    without_validation_m: float
    without_test_m: float
    with_validation_m: float
    with_test_m: float

    @property
    def ratio(self) -> float:
        return self.with_test_m / self.without_test_m if self.without_test_m > 0 else float("nan")


def pose_steps(names: tuple[str, ...] = POSE_NAMES) -> int:
    """Progress ticks the pose part makes: one per training."""
    return 2 * len(names)


def study_pose(
    data: TrainingData, cfg: LearnerConfig, advance: Callable[[], None] = lambda: None,
    names: tuple[str, ...] = POSE_NAMES,
) -> list[PoseResult]:  # fmt: skip
    """Each kind in `names` trained with seed 0 without and with the pose; errors on the same validation and test
    pushes (SE(2), m)."""
    w = cfg.rotation_weight_m_per_rad
    posed = data.with_pose()
    out = []
    for name in names:
        errors = []
        for variant in (data, posed):
            predictor = PushPredictor(train_model(name, variant, cfg, 0).artifact)
            s = variant.split
            errors += [evaluate(predictor, s.validation, w).se2_m, evaluate(predictor, s.test, w).se2_m]
            advance()
        out.append(PoseResult(name, *errors))
    return out


def best_pair(results: list[PoseResult]) -> tuple[PoseResult, PoseResult]:
    """The best kind without the pose and the best with it, each chosen on validation."""
    return (
        min(results, key=lambda r: r.without_validation_m),
        min(results, key=lambda r: r.with_validation_m),
    )


def judge_pose(results: list[PoseResult], goal: Goal) -> None:
    """The best model with the pose against the best without it (each chosen on validation), test error."""
    if not results:
        goal.judge("pose_ratio", None, "no model trained with the pose")
        return
    without, posed = best_pair(results)
    ratio = posed.with_test_m / without.without_test_m
    goal.judge(
        "pose_ratio",
        ratio,
        f"{posed.name} with pose {posed.with_test_m * 1000:.2f} mm / {without.name} without "
        f"{without.without_test_m * 1000:.2f} mm = {ratio:.2f}x",
    )


def pose_figure(results: list[PoseResult], path: Path) -> Path:
    fig, ax = plt.subplots(figsize=(7, 4))
    x = np.arange(len(results))
    ax.bar(x - 0.2, [r.without_test_m * 1000 for r in results], 0.4, label="thesis inputs")
    ax.bar(x + 0.2, [r.with_test_m * 1000 for r in results], 0.4, label="thesis inputs + box pose")
    ax.set_xticks(x, [r.name for r in results])
    ax.set_ylabel("test SE(2) error (mm)")
    ax.set_title("the box's place on the table as input (same split, one run each)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def pose_summary(results: list[PoseResult]) -> dict[str, object]:
    if not results:
        return {}
    without, posed = best_pair(results)
    return {
        "models": [
            {"model": r.name, "without_test_se2_m": r.without_test_m, "with_test_se2_m": r.with_test_m,
             "without_validation_se2_m": r.without_validation_m, "with_validation_se2_m": r.with_validation_m}
            for r in results
        ],
        "best_without": without.name,
        "best_with": posed.name,
        "ratio": posed.with_test_m / without.without_test_m,
    }  # fmt: skip


def print_pose(results: list[PoseResult], console: object) -> None:
    from rich.console import Console
    from rich.table import Table

    assert isinstance(console, Console)
    table = Table(title="the box's pose as input: test SE(2) mm, same split, one run each (seed 0)",
                  title_justify="left")  # fmt: skip
    for col in ("model", "thesis inputs", "with pose", "ratio"):
        table.add_column(col, justify="left" if col == "model" else "right")
    for r in results:
        table.add_row(r.name, f"{r.without_test_m * 1000:.2f}", f"{r.with_test_m * 1000:.2f}", f"{r.ratio:.2f}")
    console.print(table)
