"""The experiments of the model report (thesis 5.2): each model trained `runs` times on the same split (the test
set fixed, the training seeds varied), filtered and unfiltered; a learning curve over training-set sizes; the
goals of the learner issue judged from them. No figures here (report.py draws them)."""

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
    errors: Errors
    seconds: float
    validation_curve: tuple[float, ...]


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
        err = evaluate(PushPredictor(trained.artifact), data.split.test, self.cfg.rotation_weight_m_per_rad)
        return RunOutcome(task, err, trained.seconds, tuple(trained.validation_losses))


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
        runs.seconds.append(o.seconds)
        if o.validation_curve:
            runs.validation_curves.append(list(o.validation_curve))
    order = {n: i for i, n in enumerate(("analytic", "hybrid", "B0", "N1", "N2", "searched"))}
    return sorted(found.values(), key=lambda r: (r.filtered, order.get(r.name, 99)))


@dataclass
class CurvePoint:
    name: str
    train_pushes: int
    se2_m: list[float] = field(default_factory=list)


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
    return [found[k] for k in sorted(found)]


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
