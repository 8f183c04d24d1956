"""The transfer part of `pushlab report models --transfer DATASET` (thesis 3.2.2's objects B and C): models of
the report's object adapted to another object with a few of its pushes, against the same model trained on those
pushes alone and against A's model unchanged, on a held-out test set of the other object. Two ways to adapt:
the hybrid with A's residual correction as the prior of the new one's (services/learner/analytic_fit.py), and
N1 fine-tuned from A's network for a short protocol (services/learner/training.py, `init`)."""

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
from services.learner.config import LearnerConfig, TrainingProtocol
from services.learner.evaluation import evaluate
from services.learner.features import FeatureError, PushData, Split, push_data
from services.learner.networks import N1
from services.learner.training import TrainedModel, train_net
from services.learner.training_data import TrainingData
from services.runtime.goal_line import Goal

TRANSFER_MODELS = ("hybrid", "N1")
TRANSFER_SIZES = (30, 100)
#: fine-tuning from A's network: a short run, so that A's weights stay the prior they are (an assumption; the
#: network trained on the few pushes alone gets the full thesis protocol)
FINE_TUNE_PROTOCOL = TrainingProtocol(epochs_count=5, train_steps_count=100)
TRANSFER_RUNS = 5
#: the other object's held-out test set (the issue: at least 500 pushes)
TARGET_TEST_COUNT = 500


@dataclass
class TransferPoint:
    """Test SE(2) errors (m) on the other object with `size` of its pushes, one per run."""

    size: int
    adapted_m: list[float] = field(default_factory=list)
    alone_m: list[float] = field(default_factory=list)

    def means(self) -> tuple[float, float]:
        return float(np.mean(self.adapted_m)), float(np.mean(self.alone_m))


@dataclass
class ModelTransfer:
    """One model kind: the report object's model on the other object as it is, and the points per size."""

    model: str
    unchanged_m: float
    points: list[TransferPoint]

    def beats_both(self) -> bool:
        return all(a < alone and a < self.unchanged_m for a, alone in (p.means() for p in self.points))


@dataclass
class TransferStudy:
    target: str
    object_variant: str
    test_count: int
    models: list[ModelTransfer]

    def best(self) -> ModelTransfer:
        """The kind one would use: the lowest adapted error with the most pushes."""
        return min(self.models, key=lambda m: m.points[-1].means()[0])

    def summary(self) -> dict[str, object]:
        return {
            "target": self.target,
            "object_variant": self.object_variant,
            "test_pushes": self.test_count,
            "models": [
                {"model": m.model, "unchanged_se2_m": m.unchanged_m,
                 "points": [{"pushes": p.size, "adapted_se2_m": p.adapted_m, "alone_se2_m": p.alone_m}
                            for p in m.points]}
                for m in self.models
            ],
            "best": self.best().model,
        }  # fmt: skip


def transfer_steps(
    runs: int, sizes: tuple[int, ...] = TRANSFER_SIZES, models: tuple[str, ...] = TRANSFER_MODELS
) -> int:
    return len(models) * (1 + runs * len(sizes))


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


def _source_model(name: str, source: TrainingData, cfg: LearnerConfig) -> TrainedModel:
    if name == "hybrid":
        return fit_hybrid(source.split.train, source.footprint, cfg.rotation_weight_m_per_rad, source.ref, 0)
    return train_net(N1, source.split, cfg, 0, source.ref)


def _adapt(name: str, few: PushData, base: TrainedModel, source: TrainingData, target: TransferTarget,
           cfg: LearnerConfig, run: int) -> tuple[TrainedModel, TrainedModel]:  # fmt: skip
    """(adapted, alone) from the few pushes."""
    w = cfg.rotation_weight_m_per_rad
    if name == "hybrid":
        return (fit_hybrid(few, source.footprint, w, target.ref, run, prior=base.artifact),
                fit_hybrid(few, source.footprint, w, target.ref, run))  # fmt: skip
    split = Split(few, few, few)  # the per-epoch validation loss is only reported: the few pushes themselves
    return (train_net(N1, split, cfg, run, target.ref, protocol=FINE_TUNE_PROTOCOL, init=base.artifact),
            train_net(N1, split, cfg, run, target.ref))  # fmt: skip


def study_transfer(
    source: TrainingData, target: TransferTarget, cfg: LearnerConfig, runs: int = TRANSFER_RUNS,
    sizes: tuple[int, ...] = TRANSFER_SIZES, advance: Callable[[], None] = lambda: None,
    models: tuple[str, ...] = TRANSFER_MODELS,
) -> TransferStudy:  # fmt: skip
    """Each kind's model of `source`'s training split, then per run and size: that many pushes of the target
    drawn (seeded by the run, the same draws for every kind) from its pool, the model adapted with them and one
    trained on them alone; every model on the target's test set."""
    w = cfg.rotation_weight_m_per_rad
    results = []
    for name in models:
        base = _source_model(name, source, cfg)
        unchanged = evaluate(PushPredictor(base.artifact), target.test, w).se2_m
        advance()
        points = []
        for size in sizes:
            point = TransferPoint(size)
            for run in range(runs):
                draw = np.random.default_rng(1000 + run).choice(len(target.pool), size, replace=False)
                adapted, alone = _adapt(name, target.pool.subset(draw), base, source, target, cfg, run)
                point.adapted_m.append(evaluate(PushPredictor(adapted.artifact), target.test, w).se2_m)
                point.alone_m.append(evaluate(PushPredictor(alone.artifact), target.test, w).se2_m)
                advance()
            points.append(point)
        results.append(ModelTransfer(name, unchanged, points))
    return TransferStudy(target.name, target.object_variant, len(target.test), results)


def judge_transfer(study: TransferStudy, goal: Goal) -> None:
    """The kind one would use (the lowest adapted error with the most pushes): adapted beats both alternatives
    at every size (means over the runs)."""
    best = study.best()
    shown = [f"{p.size}: adapted {p.means()[0] * 1000:.2f} mm, alone {p.means()[1] * 1000:.2f} mm" for p in best.points]
    runs = len(best.points[0].adapted_m) if best.points else 0
    goal.require(
        f"adapted beats alone and unchanged on object {study.object_variant} (mean of {runs} runs)",
        best.beats_both(),
        f"{best.model}: " + "; ".join(shown) + f"; unchanged {best.unchanged_m * 1000:.2f} mm",
    )


def transfer_figure(study: TransferStudy, path: Path) -> Path:
    fig, axes = plt.subplots(1, len(study.models), figsize=(5.5 * len(study.models), 4), squeeze=False)
    for ax, m in zip(axes[0], study.models, strict=True):
        sizes = [p.size for p in m.points]
        for label, values in (("adapted from A", [p.adapted_m for p in m.points]),
                              ("trained on these pushes alone", [p.alone_m for p in m.points])):  # fmt: skip
            ax.errorbar(sizes, [np.mean(v) * 1000 for v in values], yerr=[np.std(v) * 1000 for v in values],
                        marker="o", capsize=4, label=label)  # fmt: skip
        ax.axhline(m.unchanged_m * 1000, ls="--", color="k", label="A's model unchanged")
        ax.set_xscale("log")
        ax.set_xticks(sizes, [str(s) for s in sizes])
        ax.set_xlabel(f"pushes of object {study.object_variant}")
        ax.set_ylabel(f"test SE(2) error on {study.test_count} pushes (mm)")
        ax.set_title(f"{m.model}: transfer to object {study.object_variant}")
        ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def print_transfer(study: TransferStudy, console: object) -> None:
    from rich.console import Console
    from rich.table import Table

    assert isinstance(console, Console)
    table = Table(title=f"transfer to object {study.object_variant} ({study.target}): test SE(2) mm on "
                        f"{study.test_count} pushes, mean (std) over runs", title_justify="left")  # fmt: skip
    for col in ("model", "pushes", "adapted", "alone", "unchanged"):
        table.add_column(col, justify="left" if col == "model" else "right")
    for m in study.models:
        for p in m.points:
            table.add_row(m.model, str(p.size), f"{np.mean(p.adapted_m) * 1000:.2f} ({np.std(p.adapted_m) * 1000:.2f})",
                          f"{np.mean(p.alone_m) * 1000:.2f} ({np.std(p.alone_m) * 1000:.2f})",
                          f"{m.unchanged_m * 1000:.2f}")  # fmt: skip
    console.print(table)
