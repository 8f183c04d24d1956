"""The demo's learning part: the analytic baseline, B0 and N2 (thesis 3.3) trained on the explored dataset with
progress bars, their test errors, a small learning curve, and the sim's noise floor to compare them with. N2 is
saved last, so the learner announces it last and the planner plans with it. Beside them, a model that says how
sure it is: the sparse GP, calibrated on the test set (NLL, coverage of its 68 % and 95 % regions), and the same
GP with the box's pose on the table as input too (kept in memory: the planner takes thesis-input models)."""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TaskID, TextColumn, TimeElapsedColumn

from lab_config import LabConfig
from services.learner.config import LearnerConfig, TrainingProtocol
from services.learner.training_data import TrainingData
from services.tools.demo.demo_lab import DemoSize

MODELS = ("analytic", "B0", "N2")


@dataclass
class TrainedModels:
    folders: dict[str, Path] = field(default_factory=dict)
    test_se2_m: dict[str, float] = field(default_factory=dict)
    seconds: dict[str, float] = field(default_factory=dict)
    no_motion_se2_m: float = 0.0
    samples: int = 0
    curve: dict[str, list[tuple[int, float]]] = field(default_factory=dict)  # model -> (training pushes, test SE(2))
    floor_se2_m: float | None = None  # the recorded noise floor (same start)
    floor_any_start_se2_m: float | None = None
    uncertainty: DemoUncertainty | None = None


@dataclass(frozen=True)
class DemoUncertainty:
    """The probabilistic model's figures on the test set, and the same kind with the box's pose as input."""

    model: str
    test_se2_m: float
    nll: float  # nats per push
    joint_coverage: dict[str, float]  # "0.68", "0.95" -> fraction of outcomes inside the joint region
    worst_gap_points: float  # over the outputs and joint, both levels
    reliability_levels: list[float]
    joint_reliability: list[float]  # observed coverage of the joint region at each level
    pose_test_se2_m: float
    seconds: float


def _bar(console: Console) -> Progress:
    return Progress(
        TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(), console=console
    )


def train_demo_models(dataset: Path, models_dir: Path, size: DemoSize, console: Console) -> TrainedModels:
    import torch

    from protocols.push_predictor import PushPredictor
    from services.learner.evaluation import evaluate, no_motion_errors
    from services.learner.model_runs import save_model, train_model
    from services.learner.training_data import load_training_data

    torch.set_num_threads(1)
    cfg = LearnerConfig(protocol=TrainingProtocol(epochs_count=size.epochs, train_steps_count=size.train_steps))
    data = load_training_data([dataset], cfg, filtered=False)
    out = TrainedModels(samples=data.ref.rows)
    w = cfg.rotation_weight_m_per_rad
    out.no_motion_se2_m = no_motion_errors(data.split.test, w).se2_m
    with _bar(console) as progress:
        for name in MODELS:
            task = progress.add_task(f"training {name}", total=size.epochs if name == "N2" else 1)
            t0 = time.perf_counter()

            def on_epoch(epoch: int, train_m: float, val_m: float, task: TaskID = task) -> None:
                progress.update(task, completed=epoch + 1)

            trained = train_model(name, data, cfg, seed=0, on_epoch=on_epoch)
            err = evaluate(PushPredictor(trained.artifact), data.split.test, w)
            out.folders[name] = save_model(trained, models_dir, {f"test_{k}": v for k, v in err.as_dict().items()})
            out.test_se2_m[name] = err.se2_m
            out.seconds[name] = time.perf_counter() - t0
            progress.update(task, completed=progress.tasks[task].total)
        out.uncertainty = _uncertainty(data, cfg, progress)
        if size.curve_sizes:
            out.curve = _learning_curve(data, cfg, size.curve_sizes, progress)
    return out


#: the demo's probabilistic model: the sparse GP (the best on validation in `report models` on 3,000 pushes)
UNCERTAIN_MODEL = "GP"


def _uncertainty(data: TrainingData, cfg: LearnerConfig, progress: Progress) -> DemoUncertainty:
    """The GP trained on the thesis inputs and on them plus the box's pose (one run each, seed 0)."""
    from protocols.push_predictor import PushPredictor
    from services.learner.calibration import RELIABILITY_LEVELS, calibration_of
    from services.learner.evaluation import evaluate
    from services.learner.model_runs import train_model

    task = progress.add_task(f"training {UNCERTAIN_MODEL}, without and with the pose", total=2)
    t0 = time.perf_counter()
    w, test = cfg.rotation_weight_m_per_rad, data.split.test
    trained = train_model(UNCERTAIN_MODEL, data, cfg, seed=0)
    mean, cov = trained.artifact.predict_distribution(test.x)
    cal = calibration_of(mean, cov, test.y, w, trained.artifact.tail_dof)
    progress.advance(task)
    posed = data.with_pose()
    with_pose = train_model(UNCERTAIN_MODEL, posed, cfg, seed=0)
    pose_err = evaluate(PushPredictor(with_pose.artifact), posed.split.test, w)
    progress.advance(task)
    return DemoUncertainty(
        model=UNCERTAIN_MODEL, test_se2_m=cal.se2_m, nll=cal.nll,
        joint_coverage={f"{lv:.2f}": v for lv, v in cal.coverage["joint"].items()},
        worst_gap_points=cal.worst_gap_points(), reliability_levels=list(RELIABILITY_LEVELS),
        joint_reliability=cal.reliability["joint"], pose_test_se2_m=pose_err.se2_m,
        seconds=time.perf_counter() - t0,
    )  # fmt: skip


def _learning_curve(
    data: TrainingData, cfg: LearnerConfig, sizes: tuple[int, ...], progress: Progress
) -> dict[str, list[tuple[int, float]]]:
    """Test error of each model trained on the first n training pushes (one run each: a look, not figure 5.8)."""
    from protocols.push_predictor import PushPredictor
    from services.learner.evaluation import evaluate
    from services.learner.model_runs import train_model

    train = data.split.train
    chosen = [n for n in sizes if n < len(train)] + [len(train)]
    task = progress.add_task("learning curve", total=len(chosen) * len(MODELS))
    curve: dict[str, list[tuple[int, float]]] = {m: [] for m in MODELS}
    for n in chosen:
        part = replace(data, split=replace(data.split, train=train.subset(np.arange(n))))
        for name in MODELS:
            trained = train_model(name, part, cfg, seed=0)
            err = evaluate(PushPredictor(trained.artifact), data.split.test, cfg.rotation_weight_m_per_rad)
            curve[name].append((n, err.se2_m))
            progress.advance(task)
    return curve


def measure_demo_floor(base: LabConfig, size: DemoSize, out: TrainedModels, console: Console) -> None:
    """The recorded noise floor (thesis 5.2's question: how good can a model get here): the same pushes
    repeated from one start, and from starts anywhere in the inner zone, in the in-process sim."""
    from services.tools.model_report.noise_floor import measure_noise_floor

    with _bar(console) as progress:
        task = progress.add_task("noise floor", total=size.floor_pushes * 2 * size.floor_repeats)
        floor = measure_noise_floor(
            base, size.floor_pushes, size.floor_repeats, progress=lambda: progress.advance(task)
        )
    out.floor_se2_m = floor.recorded.se2_m
    out.floor_any_start_se2_m = floor.recorded_any_start.se2_m
