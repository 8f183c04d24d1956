"""The transfer part of `pushlab report models --transfer DATASET` (thesis 3.2.2's objects B and C): the hybrid
model of the report's object adapted to another object with a few of its pushes (A's residual correction as the
prior of the new one's: services/learner/analytic_fit.py), against the same model trained on those pushes alone
and against A's model unchanged, on a held-out test set of the other object."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from protocols import model_artifact as ma
from protocols import push_dataset
from protocols.push_predictor import PushPredictor
from services.learner.analytic_fit import fit_hybrid
from services.learner.config import LearnerConfig
from services.learner.evaluation import evaluate
from services.learner.features import FeatureError, PushData, push_data
from services.learner.training_data import TrainingData
from services.runtime.goal_line import Goal

TRANSFER_SIZES = (30, 100)
TRANSFER_RUNS = 5
#: the other object's held-out test set (the issue: at least 500 pushes)
TARGET_TEST_COUNT = 500


@dataclass
class TransferPoint:
    """Test SE(2) errors (m) on the other object with `size` of its pushes, one per run."""

    size: int
    adapted_m: list[float] = field(default_factory=list)
    alone_m: list[float] = field(default_factory=list)


@dataclass
class TransferStudy:
    target: str
    object_variant: str
    test_count: int
    unchanged_m: float  # the report's object's hybrid on the other object's test set, as it is
    points: list[TransferPoint]

    def summary(self) -> dict[str, object]:
        return {
            "target": self.target,
            "object_variant": self.object_variant,
            "test_pushes": self.test_count,
            "unchanged_se2_m": self.unchanged_m,
            "points": [{"pushes": p.size, "adapted_se2_m": p.adapted_m, "alone_se2_m": p.alone_m} for p in self.points],
        }


def transfer_steps(runs: int, sizes: tuple[int, ...] = TRANSFER_SIZES) -> int:
    return 1 + runs * len(sizes)


@dataclass(frozen=True)
class TransferTarget:
    """The other object's pushes: its held-out test set and the pool the adapting pushes are drawn from."""

    name: str
    object_variant: str
    ref: ma.DataRef
    test: PushData
    pool: PushData


def load_target(
    source: TrainingData, target: Path, cfg: LearnerConfig, sizes: tuple[int, ...] = TRANSFER_SIZES,
    test_count: int = TARGET_TEST_COUNT,
) -> TransferTarget:  # fmt: skip
    """Read and check the other object's dataset (the same footprint, enough pushes), split off its test set."""
    card = push_dataset.read_card(target)
    box = card.config.get("box", {})
    footprint = (float(box.get("length_m", 0.0)), float(box.get("width_m", 0.0)))
    if footprint != (source.footprint.length_m, source.footprint.width_m):
        raise FeatureError(f"{target}: the box's footprint {footprint} differs from the report's object's")
    table = push_dataset.read_table(target)
    data = push_data(table)
    if len(data) < test_count + max(sizes):
        raise FeatureError(f"{target}: {len(data)} pushes; the transfer needs {test_count} to test and "
                           f"{max(sizes)} to adapt with")  # fmt: skip
    order = np.random.default_rng(cfg.seed).permutation(len(data))
    ref = ma.DataRef(datasets=(card.name,), sha256=push_dataset.content_hash(table), rows=len(data))
    return TransferTarget(card.name, card.object_variant, ref, data.subset(order[:test_count]),
                          data.subset(order[test_count:]))  # fmt: skip


def study_transfer(
    source: TrainingData, target: TransferTarget, cfg: LearnerConfig, runs: int = TRANSFER_RUNS,
    sizes: tuple[int, ...] = TRANSFER_SIZES, advance: Callable[[], None] = lambda: None,
) -> TransferStudy:  # fmt: skip
    """The hybrid of `source`'s training split, then per run and size: that many pushes of the target drawn
    (seeded by the run) from its pool, a hybrid fitted on them with the source's as prior and one without; every
    model on the target's test set."""
    w = cfg.rotation_weight_m_per_rad
    base = fit_hybrid(source.split.train, source.footprint, w, source.ref, 0)
    unchanged = evaluate(PushPredictor(base.artifact), target.test, w).se2_m
    advance()
    points = []
    for size in sizes:
        point = TransferPoint(size)
        for run in range(runs):
            draw = np.random.default_rng(1000 + run).choice(len(target.pool), size, replace=False)
            few = target.pool.subset(draw)
            adapted = fit_hybrid(few, source.footprint, w, target.ref, run, prior=base.artifact)
            alone = fit_hybrid(few, source.footprint, w, target.ref, run)
            point.adapted_m.append(evaluate(PushPredictor(adapted.artifact), target.test, w).se2_m)
            point.alone_m.append(evaluate(PushPredictor(alone.artifact), target.test, w).se2_m)
            advance()
        points.append(point)
    return TransferStudy(target.name, target.object_variant, len(target.test), unchanged, points)


def judge_transfer(study: TransferStudy, goal: Goal) -> None:
    """Adapted beats both alternatives at every size (means over the runs)."""
    shown = []
    ok = True
    for p in study.points:
        adapted, alone = float(np.mean(p.adapted_m)), float(np.mean(p.alone_m))
        ok &= adapted < alone and adapted < study.unchanged_m
        shown.append(f"{p.size}: adapted {adapted * 1000:.2f} mm, alone {alone * 1000:.2f} mm")
    runs = len(study.points[0].adapted_m) if study.points else 0
    goal.require(
        f"adapted beats alone and unchanged on object {study.object_variant} (mean of {runs} runs)",
        ok,
        "; ".join(shown) + f"; unchanged {study.unchanged_m * 1000:.2f} mm",
    )


def transfer_figure(study: TransferStudy, path: Path) -> Path:
    fig, ax = plt.subplots(figsize=(6, 4))
    sizes = [p.size for p in study.points]
    for label, values in (("adapted (A as prior)", [p.adapted_m for p in study.points]),
                          ("trained on these pushes alone", [p.alone_m for p in study.points])):  # fmt: skip
        mean = [np.mean(v) * 1000 for v in values]
        std = [np.std(v) * 1000 for v in values]
        ax.errorbar(sizes, mean, yerr=std, marker="o", capsize=4, label=label)
    ax.axhline(study.unchanged_m * 1000, ls="--", color="k", label="A's model unchanged")
    ax.set_xscale("log")
    ax.set_xticks(sizes, [str(s) for s in sizes])
    ax.set_xlabel(f"pushes of object {study.object_variant}")
    ax.set_ylabel(f"test SE(2) error on {study.test_count} pushes (mm)")
    ax.set_title(f"transfer to object {study.object_variant} (hybrid, mean and std over runs)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def print_transfer(study: TransferStudy, console: object) -> None:
    from rich.console import Console
    from rich.table import Table

    assert isinstance(console, Console)
    table = Table(title=f"transfer to object {study.object_variant} ({study.target}): hybrid, test SE(2) mm on "
                        f"{study.test_count} pushes, mean (std) over runs", title_justify="left")  # fmt: skip
    for col in ("pushes", "adapted (prior)", "alone", "unchanged"):
        table.add_column(col, justify="right")
    for p in study.points:
        table.add_row(str(p.size), f"{np.mean(p.adapted_m) * 1000:.2f} ({np.std(p.adapted_m) * 1000:.2f})",
                      f"{np.mean(p.alone_m) * 1000:.2f} ({np.std(p.alone_m) * 1000:.2f})",
                      f"{study.unchanged_m * 1000:.2f}")  # fmt: skip
    console.print(table)
