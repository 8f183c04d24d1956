"""The experiments of the model report (thesis 5.2): each model trained `runs` times on the same split (the test
set fixed, the training seeds varied), filtered and unfiltered; a learning curve over training-set sizes; the
goals of the learner issue judged from them. No figures here (report.py draws them)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from protocols.push_predictor import PushPredictor
from services.learner.config import LearnerConfig
from services.learner.evaluation import Errors, evaluate
from services.learner.features import Split
from services.learner.model_runs import train_model
from services.learner.networks import NetSpec
from services.learner.training_data import TrainingData

CURVE_SIZES = (30, 100, 300, 1000, 3000)
#: goals (learner issue): the best model within this factor of the noise floor on the full dataset ...
FLOOR_FACTOR = 1.25
#: ... N2 better than B0 with this many training pushes; a learned model better than the analytic one with at most
N2_VS_B0_PUSHES = 300
LEARNED_VS_ANALYTIC_PUSHES = 100


@dataclass
class ModelRuns:
    name: str
    filtered: bool
    errors: list[Errors] = field(default_factory=list)
    seconds: list[float] = field(default_factory=list)
    validation_curves: list[list[float]] = field(default_factory=list)

    def mean(self, what: str) -> float:
        return float(np.mean([getattr(e, what) for e in self.errors]))

    def std(self, what: str) -> float:
        return float(np.std([getattr(e, what) for e in self.errors]))


def compare_models(
    data: TrainingData, names: list[str], cfg: LearnerConfig, runs: int, searched: NetSpec | None,
    advance: Callable[[], None] = lambda: None,
) -> list[ModelRuns]:  # fmt: skip
    out = []
    for name in [*names, *(["searched"] if searched is not None else [])]:
        result = ModelRuns(name, data.filtered)
        for seed in range(runs):
            trained = train_model(name, data, cfg, seed, spec=searched if name == "searched" else None)
            result.errors.append(
                evaluate(PushPredictor(trained.artifact), data.split.test, cfg.rotation_weight_m_per_rad)
            )
            result.seconds.append(trained.seconds)
            if trained.validation_losses:
                result.validation_curves.append(trained.validation_losses)
            advance()
        out.append(result)
    return out


@dataclass
class CurvePoint:
    name: str
    train_pushes: int
    se2_m: list[float] = field(default_factory=list)


def curve_sizes(train_count: int) -> list[int]:
    sizes = [s for s in CURVE_SIZES if s < train_count]
    return [*sizes, train_count]


def learning_curve(
    data: TrainingData, names: list[str], cfg: LearnerConfig, runs: int, advance: Callable[[], None] = lambda: None
) -> list[CurvePoint]:
    """Test error vs the number of training pushes (a seeded subset of the training set per run; the same test
    and validation sets throughout)."""
    points = []
    train = data.split.train
    for size in curve_sizes(len(train)):
        for name in names:
            point = CurvePoint(name, size)
            for seed in range(runs):
                subset = np.random.default_rng(1000 + seed).permutation(len(train))[:size]
                small = Split(train.subset(subset), data.split.validation, data.split.test)
                sub_data = TrainingData(small, data.ref, data.footprint, data.filtered, data.dropped_count)
                trained = train_model(name, sub_data, cfg, seed)
                err = evaluate(PushPredictor(trained.artifact), data.split.test, cfg.rotation_weight_m_per_rad)
                point.se2_m.append(err.se2_m)
                advance()
            points.append(point)
    return points


def curve_at(points: list[CurvePoint], name: str, pushes: int) -> float | None:
    """Mean SE(2) error of `name` at the largest curve size <= `pushes` (None if the curve has none)."""
    found = [p for p in points if p.name == name and p.train_pushes <= pushes]
    if not found:
        return None
    return float(np.mean(max(found, key=lambda p: p.train_pushes).se2_m))


@dataclass(frozen=True)
class Goal:
    text: str
    met: bool | None  # None: could not be judged (too little data)
    detail: str

    def line(self) -> str:
        verdict = "met" if self.met else ("NOT met" if self.met is False else "not judged")
        return f"goal ({self.text}): {verdict} ({self.detail})"


def judge_goals(comparison: list[ModelRuns], curve: list[CurvePoint], floor_se2_m: float | None) -> list[Goal]:
    goals = []
    unfiltered = [r for r in comparison if not r.filtered]
    if floor_se2_m is not None and unfiltered:
        best = min(unfiltered, key=lambda r: r.mean("se2_m"))
        ratio = best.mean("se2_m") / floor_se2_m
        goals.append(Goal(f"the best model within {FLOOR_FACTOR}x of the noise floor on the whole dataset",
                          ratio <= FLOOR_FACTOR,
                          f"{best.name} {best.mean('se2_m') * 1000:.2f} mm = {ratio:.2f}x the floor "
                          f"{floor_se2_m * 1000:.2f} mm"))  # fmt: skip
    n2, b0 = curve_at(curve, "N2", N2_VS_B0_PUSHES), curve_at(curve, "B0", N2_VS_B0_PUSHES)
    has_size = any(p.train_pushes == N2_VS_B0_PUSHES for p in curve)
    if n2 is not None and b0 is not None and has_size:
        goals.append(Goal(f"N2 better than B0 with {N2_VS_B0_PUSHES} training pushes", n2 < b0,
                          f"N2 {n2 * 1000:.2f} mm, B0 {b0 * 1000:.2f} mm"))  # fmt: skip
    else:
        goals.append(Goal(f"N2 better than B0 with {N2_VS_B0_PUSHES} training pushes", None, "no curve point there"))
    analytic = {p.train_pushes: float(np.mean(p.se2_m)) for p in curve if p.name == "analytic"}
    wins = [
        (p.name, p.train_pushes, float(np.mean(p.se2_m)))
        for p in curve
        if p.name != "analytic" and p.train_pushes <= LEARNED_VS_ANALYTIC_PUSHES and p.train_pushes in analytic
        and float(np.mean(p.se2_m)) < analytic[p.train_pushes]
    ]  # fmt: skip
    judged = any(p.train_pushes <= LEARNED_VS_ANALYTIC_PUSHES for p in curve)
    detail = (
        (", ".join(f"{n} {e * 1000:.2f} mm at {s}" for n, s, e in wins) or "no learned model")
        + "; analytic "
        + ", ".join(f"{e * 1000:.2f} mm at {s}" for s, e in sorted(analytic.items()) if s <= LEARNED_VS_ANALYTIC_PUSHES)
    )
    goals.append(Goal(f"a learned model better than the analytic baseline with <= {LEARNED_VS_ANALYTIC_PUSHES} pushes",
                      bool(wins) if judged else None, detail if judged else "no curve point there"))  # fmt: skip
    return goals
