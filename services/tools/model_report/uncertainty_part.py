"""The probabilistic part of `pushlab report models`: each model with uncertainty (ensemble, hetero, GP) and the
constant-variance baseline (the best point model with its validation residuals' covariance) trained once on the
report's unfiltered split, calibrated on the held-out test set (NLL, coverage of the 68 % / 95 % regions per
output and joint), a reliability figure, the spread each predicts for the noise floor's repeated pushes against
the spread measured for them, and the goals of the uncertainty issue."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from protocols.push_predictor import PushPredictor
from services.learner.calibration import RELIABILITY_LEVELS, Calibration, calibration_of
from services.learner.config import LearnerConfig
from services.learner.evaluation import evaluate
from services.learner.model_runs import PROBABILISTIC_NAMES, train_model
from services.learner.probabilistic import with_constant_covariance
from services.learner.training import TrainedModel
from services.learner.training_data import TrainingData
from services.runtime.goal_line import Goal
from services.tools.model_report.noise_floor import NoiseFloor

OUTPUT_LABELS = {"x_t_m": "x_T", "y_t_m": "y_T", "yaw_t_rad": "gamma_T", "joint": "joint (x, y, gamma)"}


@dataclass(frozen=True)
class ProbabilisticModel:
    name: str
    validation_se2_m: float
    test: Calibration
    seconds: float
    repeat_std: tuple[tuple[float, float, float], ...] = ()  # predicted std per noise-floor push (m, m, rad)
    tail_dof: float | None = None  # the law around the mean the recalibration chose: Student-t, or None (Gaussian)

    @property
    def law(self) -> str:
        return "Gaussian" if self.tail_dof is None else f"t, nu {self.tail_dof:g}"


def study_uncertainty(
    data: TrainingData, cfg: LearnerConfig, point_name: str, point: TrainedModel,
    advance: Callable[[], None] = lambda: None, floor: NoiseFloor | None = None,
) -> list[ProbabilisticModel]:  # fmt: skip
    """The constant-variance baseline (`point`: the best point model on validation, `point_name`, with its
    validation residuals' covariance) and every probabilistic model trained once (seed 0), each calibrated on
    the test set."""
    w = cfg.rotation_weight_m_per_rad
    s = data.split
    results = []
    for name in (f"{point_name}+const", *PROBABILISTIC_NAMES):
        if name.endswith("+const"):
            trained = with_constant_covariance(point, s.validation)
        else:
            trained = train_model(name, data, cfg, 0)
        predictor = PushPredictor(trained.artifact)
        mean, cov = predictor.predict_distribution(s.test.x)
        repeat: tuple[tuple[float, float, float], ...] = ()
        if floor is not None and floor.push_inputs:
            _, rcov = predictor.predict_distribution(np.array(floor.push_inputs))
            std = np.sqrt(np.diagonal(rcov, axis1=1, axis2=2))
            repeat = tuple((float(a), float(b), float(c)) for a, b, c in std)
        cal = calibration_of(mean, cov, s.test.y, w, predictor.tail_dof)
        validation_m = evaluate(predictor, s.validation, w).se2_m
        results.append(ProbabilisticModel(name, validation_m, cal, trained.seconds, repeat, predictor.tail_dof))
        advance()
    return results


def judge_uncertainty(models: list[ProbabilisticModel], best_point_test_m: float, goal: Goal) -> None:
    """The best probabilistic model (on validation) against the best point model's test error, its coverage,
    and the NLL of the heteroscedastic or ensemble model against the constant-variance one's."""
    learned = [m for m in models if m.name in PROBABILISTIC_NAMES]
    constant = next((m for m in models if m.name.endswith("+const")), None)
    if not learned or constant is None:
        for key in ("probabilistic_mean_ratio", "coverage_gap_points", "nll_gain"):
            goal.judge(key, None, "no probabilistic model trained")
        return
    best = min(learned, key=lambda m: m.validation_se2_m)
    ratio = best.test.se2_m / best_point_test_m
    shown = (f"{best.name} (best probabilistic on validation) test {best.test.se2_m * 1000:.2f} mm = {ratio:.2f}x "
             f"the best point model's {best_point_test_m * 1000:.2f} mm")  # fmt: skip
    goal.judge("probabilistic_mean_ratio", ratio, shown)
    gap = best.test.worst_gap_points()
    joint = best.test.coverage["joint"]
    goal.judge("coverage_gap_points", gap, f"{best.name}: worst coverage gap {gap:.1f} points (joint "
               f"{joint[0.68] * 100:.1f} % in 68 %, {joint[0.95] * 100:.1f} % in 95 %)")  # fmt: skip
    rivals = [m for m in learned if m.name in ("hetero", "ensemble")]
    sharpest = min(rivals, key=lambda m: m.test.nll)
    gain = constant.test.nll - sharpest.test.nll
    goal.judge("nll_gain", gain, f"NLL {sharpest.name} {sharpest.test.nll:.3f} vs {constant.name} "
               f"{constant.test.nll:.3f} (gain {gain:.3f} nats per push)")  # fmt: skip


def reliability_figure(models: list[ProbabilisticModel], path: Path) -> Path:
    """Observed against nominal coverage of the central regions, per output and joint: a calibrated model lies
    on the diagonal; below it a model is overconfident."""
    fig, axes = plt.subplots(1, 4, figsize=(15, 4), sharey=True)
    levels = np.array(RELIABILITY_LEVELS)
    for ax, key in zip(axes, OUTPUT_LABELS, strict=True):
        ax.plot([0, 1], [0, 1], color="k", lw=0.8, ls="--")
        for m in models:
            ax.plot(levels, m.test.reliability[key], marker="o", ms=3, label=m.name)
        ax.set_title(OUTPUT_LABELS[key])
        ax.set_xlabel("nominal coverage of the predicted region")
    axes[0].set_ylabel("fraction of test outcomes inside")
    return _saved(fig, axes[0], "reliability on the held-out test set (diagonal: calibrated; below: overconfident)",
                  path)  # fmt: skip


def _saved(fig: Figure, legend_axes: Axes, title: str, path: Path) -> Path:
    legend_axes.legend(fontsize=7)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def repeat_spread_figure(models: list[ProbabilisticModel], floor: NoiseFloor, path: Path) -> Path:
    """Per repeated push of the noise floor: the standard deviation each model predicts against the one measured
    over its repeats (as recorded, same start and any start)."""
    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
    units = (("x_T (mm)", 1000.0), ("y_T (mm)", 1000.0), ("gamma_T (mrad)", 1000.0))
    k = np.arange(floor.pushes_count)
    for j, (ax, (label, scale)) in enumerate(zip(axes, units, strict=True)):
        ax.plot(k, np.array(floor.recorded_std)[:, j] * scale, "ks-", label="measured, same start")
        ax.plot(k, np.array(floor.anywhere_std)[:, j] * scale, "k^:", label="measured, any start")
        for m in models:
            if m.repeat_std:
                ax.plot(k, np.array(m.repeat_std)[:, j] * scale, marker="o", ms=4, lw=1, label=m.name)
        ax.set_xlabel("repeated push")
        ax.set_xticks(k)
        ax.set_title(f"std of {label}")
    return _saved(fig, axes[0], "predicted spread of one push against its measured spread in the sim", path)


def summary_of(models: list[ProbabilisticModel], floor: NoiseFloor | None) -> dict[str, object]:
    out: dict[str, object] = {
        "models": [
            {
                "model": m.name,
                "validation_se2_m": m.validation_se2_m,
                "seconds": m.seconds,
                "tail_dof": m.tail_dof,
                "test": m.test.as_dict(),
                "repeat_predicted_std": m.repeat_std,
            }
            for m in models
        ],
    }
    if floor is not None and floor.push_inputs:
        out["repeat_measured_std_same_start"] = floor.recorded_std
        out["repeat_measured_std_any_start"] = floor.anywhere_std
    return out
