"""The experiments of the model report (thesis 5.2): each model trained `runs` times on the same split (the test
set fixed, the training seeds varied), filtered and unfiltered; a learning curve over training-set sizes; the
goals of the learner issue judged from them. No figures here (report.py draws them).

Every choice (the best model, the learned model set against the analytic one) is made on the validation set; the
test set is evaluated once per trained model, at the end, and only reported."""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from protocols.push_predictor import PushPredictor
from services.learner.config import LearnerConfig
from services.learner.evaluation import Errors, evaluate
from services.learner.features import Split
from services.learner.model_runs import train_model
from services.learner.networks import NetSpec
from services.learner.training_data import TrainingData, load_training_data
from services.runtime.goal_line import Goal as GoalLine
from services.tools.model_report.report_goals import LEARNED_VS_ANALYTIC_PUSHES, N2_VS_B0_PUSHES

CURVE_SIZES = (30, 100, 300, 1000, 3000)


@dataclass
class ModelRuns:
    name: str
    filtered: bool
    errors: list[Errors] = field(default_factory=list)  # on the test set
    seconds: list[float] = field(default_factory=list)
    validation_curves: list[list[float]] = field(default_factory=list)
    validation_errors: list[Errors] = field(default_factory=list)  # what choices are made on

    def mean(self, what: str) -> float:
        return float(np.mean([getattr(e, what) for e in self.errors]))

    def validation_mean(self, what: str = "se2_m") -> float:
        return float(np.mean([getattr(e, what) for e in self.validation_errors]))

    def std(self, what: str) -> float:
        return float(np.std([getattr(e, what) for e in self.errors]))


@dataclass(frozen=True)
class RunTask:
    """One training run of the report: a model on the unfiltered or filtered data, a seed, and optionally a
    training subset of `train_pushes` (the learning curve)."""

    name: str
    filtered: bool
    seed: int
    train_pushes: int | None = None


@dataclass(frozen=True)
class RunOutcome:
    task: RunTask
    errors: Errors  # test set
    seconds: float
    validation_curve: tuple[float, ...]
    validation: Errors  # the validation set: choices are made on it


class RunContext:
    """What every run needs, loaded once per worker process: the data (both filters), the config, the searched spec."""

    def __init__(self, datasets: list[str], cfg: LearnerConfig, searched: NetSpec | None) -> None:
        import torch

        torch.set_num_threads(1)
        self.cfg, self.searched = cfg, searched
        self.data = {f: load_training_data([Path(d) for d in datasets], cfg, f) for f in (False, True)}

    def run(self, task: RunTask) -> RunOutcome:
        data = self.data[task.filtered]
        if task.train_pushes is not None:
            train = data.split.train
            subset = np.random.default_rng(1000 + task.seed).permutation(len(train))[: task.train_pushes]
            small = Split(train.subset(subset), data.split.validation, data.split.test)
            data = TrainingData(small, data.ref, data.footprint, data.filtered, data.dropped_count)
        spec = self.searched if task.name == "searched" else None
        trained = train_model(task.name, data, self.cfg, task.seed, spec=spec)
        predictor, w = PushPredictor(trained.artifact), self.cfg.rotation_weight_m_per_rad
        validation = evaluate(predictor, data.split.validation, w)
        test = evaluate(predictor, data.split.test, w)
        return RunOutcome(task, test, trained.seconds, tuple(trained.validation_losses), validation)


_context: RunContext | None = None


def _init_worker(datasets: list[str], cfg_json: str, searched: dict[str, object] | None) -> None:
    global _context
    _context = RunContext(datasets, LearnerConfig.model_validate_json(cfg_json),
                          NetSpec.from_dict(searched) if searched else None)  # fmt: skip


def _run_in_worker(task: RunTask) -> RunOutcome:
    assert _context is not None
    return _context.run(task)


def run_tasks(
    tasks: list[RunTask], datasets: list[str], cfg: LearnerConfig, searched: NetSpec | None, workers: int,
    advance: Callable[[], None] = lambda: None,
) -> list[RunOutcome]:  # fmt: skip
    """Run the tasks in `workers` processes (one torch thread each; 1: in this process), longest models first."""
    order = sorted(tasks, key=lambda t: t.name in ("analytic", "hybrid", "B0"))
    if workers <= 1:
        context = RunContext(datasets, cfg, searched)
        outcomes = []
        for task in order:
            outcomes.append(context.run(task))
            advance()
        return outcomes
    env_threads = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    previous = {k: os.environ.get(k) for k in env_threads}
    os.environ.update(env_threads)
    try:
        spec = searched.as_dict() if searched else None
        with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"), initializer=_init_worker,
                                 initargs=(datasets, cfg.model_dump_json(), spec)) as pool:  # fmt: skip
            futures = [pool.submit(_run_in_worker, t) for t in order]
            outcomes = []
            for future in as_completed(futures):
                outcomes.append(future.result())
                advance()
            return outcomes
    finally:
        for k, v in previous.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def comparison_tasks(names: list[str], runs: int, searched: bool) -> list[RunTask]:
    models = [*names, *(["searched"] if searched else [])]
    return [RunTask(n, f, seed) for f in (False, True) for n in models for seed in range(runs)]


def comparison_of(outcomes: list[RunOutcome]) -> list[ModelRuns]:
    found: dict[tuple[bool, str], ModelRuns] = {}
    for o in sorted((o for o in outcomes if o.task.train_pushes is None), key=lambda o: o.task.seed):
        runs = found.setdefault((o.task.filtered, o.task.name), ModelRuns(o.task.name, o.task.filtered))
        runs.errors.append(o.errors)
        runs.validation_errors.append(o.validation)
        runs.seconds.append(o.seconds)
        if o.validation_curve:
            runs.validation_curves.append(list(o.validation_curve))
    order = {n: i for i, n in enumerate(("analytic", "hybrid", "B0", "N1", "N2", "searched"))}
    return sorted(found.values(), key=lambda r: (r.filtered, order.get(r.name, 99)))


@dataclass
class CurvePoint:
    name: str
    train_pushes: int
    se2_m: list[float] = field(default_factory=list)  # test
    validation_se2_m: list[float] = field(default_factory=list)


def curve_sizes(train_count: int) -> list[int]:
    sizes = [s for s in CURVE_SIZES if s < train_count]
    return [*sizes, train_count]


def curve_tasks(names: list[str], train_count: int, runs: int) -> list[RunTask]:
    """Test error vs the number of training pushes: a seeded subset of the training set per run; the same test and
    validation sets throughout."""
    return [RunTask(n, False, seed, size) for size in curve_sizes(train_count) for n in names for seed in range(runs)]


def curve_of(outcomes: list[RunOutcome]) -> list[CurvePoint]:
    found: dict[tuple[int, str], CurvePoint] = {}
    for o in outcomes:
        if o.task.train_pushes is not None:
            point = found.setdefault((o.task.train_pushes, o.task.name), CurvePoint(o.task.name, o.task.train_pushes))
            point.se2_m.append(o.errors.se2_m)
            point.validation_se2_m.append(o.validation.se2_m)
    return [found[k] for k in sorted(found)]


def curve_at(points: list[CurvePoint], name: str, pushes: int) -> float | None:
    """Mean SE(2) error of `name` at the largest curve size <= `pushes` (None if the curve has none)."""
    found = [p for p in points if p.name == name and p.train_pushes <= pushes]
    if not found:
        return None
    return float(np.mean(max(found, key=lambda p: p.train_pushes).se2_m))


#: models whose predictions are learned alone (the hybrid carries the analytic fit inside it)
LEARNED_MODELS = ("B0", "N1", "N2", "searched")


def best_on_validation(runs: list[ModelRuns]) -> ModelRuns:
    """The model with the lowest mean validation SE(2) error: the only choice the report makes."""
    return min(runs, key=lambda r: r.validation_mean())


@dataclass(frozen=True)
class Candidate:
    """A model in the running for the floor goal: its mean validation and test SE(2) errors (m)."""

    name: str
    validation_m: float
    test_m: float


def judge_goals(
    comparison: list[ModelRuns],
    curve: list[CurvePoint],
    floor_se2_m: float | None,
    goal: GoalLine,
    others: tuple[Candidate, ...] = (),
) -> None:
    """The learner's goals into `goal`: every choice on validation, every figure judged a test error. The floor
    goal takes the best on validation of the unfiltered point models and `others` (the probabilistic models,
    whose means are predictions too)."""
    unfiltered = [r for r in comparison if not r.filtered]
    candidates = [Candidate(r.name, r.validation_mean(), r.mean("se2_m")) for r in unfiltered] + list(others)
    best = min(candidates, key=lambda c: c.validation_m) if candidates else None
    if best is not None and floor_se2_m:
        ratio = best.test_m / floor_se2_m
        goal.judge("floor_factor", ratio, f"{best.name} (best on validation) test {best.test_m * 1000:.2f} "
                   f"mm = {ratio:.2f}x the floor {floor_se2_m * 1000:.2f} mm")  # fmt: skip
    else:
        goal.judge("floor_factor", None, "no noise floor measured" if best else "no model trained")
    at_size = [p for p in curve if p.train_pushes == N2_VS_B0_PUSHES]
    n2 = next((p for p in at_size if p.name == "N2"), None)
    b0 = next((p for p in at_size if p.name == "B0"), None)
    if n2 is not None and b0 is not None:
        n2_m, b0_m = float(np.mean(n2.se2_m)), float(np.mean(b0.se2_m))
        goal.judge(
            "n2_vs_b0_ratio", n2_m / b0_m, f"at {N2_VS_B0_PUSHES}: N2 {n2_m * 1000:.2f} mm, B0 {b0_m * 1000:.2f} mm"
        )
    else:
        goal.judge("n2_vs_b0_ratio", None, f"no curve point at {N2_VS_B0_PUSHES} training pushes")
    at_size = [p for p in curve if p.train_pushes == LEARNED_VS_ANALYTIC_PUSHES]
    analytic = next((p for p in at_size if p.name == "analytic"), None)
    learned = [p for p in at_size if p.name in LEARNED_MODELS]
    if analytic is not None and learned:
        chosen = min(learned, key=lambda p: float(np.mean(p.validation_se2_m)))
        chosen_m, analytic_m = float(np.mean(chosen.se2_m)), float(np.mean(analytic.se2_m))
        goal.judge(
            "learned_vs_analytic_ratio",
            chosen_m / analytic_m,
            f"at {LEARNED_VS_ANALYTIC_PUSHES}: {chosen.name} (best learned on validation) {chosen_m * 1000:.2f} mm, "
            f"analytic {analytic_m * 1000:.2f} mm",
        )
    else:
        goal.judge("learned_vs_analytic_ratio", None, f"no curve point at {LEARNED_VS_ANALYTIC_PUSHES} pushes")
