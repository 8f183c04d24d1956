"""One run of `pushlab bench active`: an exploration of `pushes` pushes on the in-process cell (the sim's physics
with its process noise drawn from the run's seed, the robot's waypoints and rest point), chosen by one of the
explorer's strategies (`services/explorer/push_choice.py`), with the learner's online learning
(`services/learner/online_learning.train_one`, the same code the learner node runs) training a version at each
checkpoint and keeping it only when it validates better. Each announced version is judged on one held-out test set
of random pushes (the same for every run), and, for the online-vs-offline check, a model trained offline on the
same pushes (the same parts: the split by id), from scratch and for every epoch, is judged on the same set.

What the explorer sees of the box is the sim's true pose after the box has settled: the bench compares how pushes
are chosen, not the camera (whose error the localise bench measures); every run of a seed meets the same process
noise. Training runs between pushes, in the run's process: a version exists exactly at its checkpoint, so a run
depends on its seed alone and not on how fast this machine trained."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np

from lab_config import LabConfig, load_lab_config
from protocols import model_artifact as ma
from protocols import push_dataset
from protocols.messages import PushSample, now_ns
from protocols.model_uncertainty import se2_spreads
from protocols.push_geometry import thesis_inputs
from protocols.push_predictor import PushPredictor
from services.explorer.config import ExplorerConfig
from services.explorer.push_choice import coverage_of, draw_candidates, pick
from services.learner.config import LearnerConfig
from services.learner.features import PushData, push_data

Strategy = Literal["random", "coverage", "uncertainty"]
#: the held-out test set's exploration seed is this far from the runs' seeds (never one of theirs)
TEST_SEED_OFFSET = 10_000
#: seconds the box settles on its feet after a push before its pose is read
SETTLE_S = 0.2


@dataclass(frozen=True)
class RunSpec:
    strategy: Strategy
    seed: int
    pushes: int
    checkpoints: tuple[int, ...]  # push counts at which a version is trained
    config: str  # the lab file
    work: str  # this run's folder (dataset, models)
    test_set: str  # the held-out dataset's folder
    offline_check: bool = True


@dataclass
class VersionPoint:
    """One checkpoint: the version trained there and the one announced after it (itself when kept)."""

    pushes: int
    accepted: bool
    reason: str
    announced_test_m: float  # the announced version's SE(2) error on the held-out set
    online_test_m: float | None  # the version trained here, on the held-out set (None: kept back, not judged)
    offline_test_m: float | None  # trained from scratch on the same pushes and parts (with a kept version)
    probe_spread_m: float | None
    training_s: float


@dataclass
class RunResult:
    strategy: str
    seed: int
    points: list[VersionPoint] = field(default_factory=list)
    pushes: int = 0
    interventions: int = 0
    refused: int = 0
    stopped: int = 0  # protective stops (the arm touched the world): the push is not written
    model_choices: int = 0  # pushes chosen with the model's spreads (uncertainty strategy, a model announced)
    min_cell_share: float = 0.0
    min_yaw_bin_ratio: float = 0.0
    push_s: float = 0.0
    train_s: float = 0.0

    def as_json(self) -> dict[str, object]:
        return asdict(self)

    @classmethod
    def from_json(cls, raw: dict[str, object]) -> RunResult:
        raw = dict(raw)
        points = [VersionPoint(**p) for p in raw.pop("points")]  # type: ignore[attr-defined]
        return cls(points=points, **raw)  # type: ignore[arg-type]


def learner_config(lab: LabConfig) -> LearnerConfig:
    cfg = lab.services.get("learner")
    return cfg if isinstance(cfg, LearnerConfig) else LearnerConfig()


def _write_card(folder: Path, lab: LabConfig, explorer: ExplorerConfig) -> None:
    cell = lab.cell
    push_dataset.write_card(
        folder,
        push_dataset.DatasetCard(
            name=folder.name, protocol=explorer.protocol, object_variant=cell.box.variant, created_ns=now_ns(),
            config={"explorer": explorer.model_dump(mode="json"), "box": cell.box.model_dump(mode="json"),
                    "zones": cell.zones.model_dump(mode="json"), "bench": "active"},
        ),
    )  # fmt: skip


def explore(
    lab: LabConfig,
    folder: Path,
    strategy: Strategy,
    seed: int,
    pushes: int,
    at_count: Callable[[int], PushPredictor | None] = lambda n: None,
    result: RunResult | None = None,
) -> RunResult:
    """`pushes` written pushes into `folder` by `strategy`; `at_count(n)` after each, returning the model the
    explorer is to ask from then on (None: no change)."""
    from services.tools.in_process_cell import ProtectiveStop, PushRefused, in_process_cell

    cell = lab.cell
    base = lab.services.get("explorer")
    base = base if isinstance(base, ExplorerConfig) else ExplorerConfig(dataset_dir=str(folder))
    # the lab's explorer (protocol, candidates, weights, temperature) with this run's strategy, seed and folder
    explorer = base.model_copy(update={"dataset_dir": str(folder), "robot_id": "bench", "strategy": strategy,
                                       "seed": seed})  # fmt: skip
    w = learner_config(lab).rotation_weight_m_per_rad
    out = result or RunResult(strategy, seed)
    _write_card(folder, lab, explorer)
    model: PushPredictor | None = None
    started = time.perf_counter()
    with (
        in_process_cell(lab, watch_collisions=False) as rc,
        push_dataset.DatasetWriter(folder, "bench", explorer.part_size_count) as writer,
    ):
        pose = rc.start_run(cell.box.start_pose, seed)
        rc.settle(SETTLE_S)
        pose = rc.true_pose()
        rng = np.random.default_rng(explorer.seed)
        coverage = coverage_of(explorer, cell)
        while out.pushes < pushes:
            drawn = draw_candidates(rng, explorer, cell, pose)
            if drawn is None:  # the emergency zone: the box goes back to its start, as an operator would
                rc.reset_box(cell.box.start_pose)
                rc.settle(SETTLE_S)
                pose = rc.true_pose()
                out.interventions += 1
                continue
            spreads = None
            if strategy == "uncertainty" and model is not None and model.has_uncertainty:
                _, cov = model.predict_distribution(thesis_inputs([z.push for z in drawn]))
                spreads = se2_spreads(cov, w)
                out.model_choices += 1
            zoned = pick(rng, explorer, cell, pose, drawn, coverage, spreads)
            try:
                rc.push(pose, zoned.push)
            except PushRefused:
                out.refused += 1
                continue
            except ProtectiveStop:
                out.stopped += 1
                rc.settle(SETTLE_S)
                pose = rc.true_pose()
                continue
            rc.settle(SETTLE_S)
            after = rc.true_pose()
            writer.add(
                PushSample(
                    sample_id=f"bench-{out.pushes:06d}", dataset=folder.name, robot="bench",
                    protocol=explorer.protocol, object_variant=cell.box.variant, zone=zoned.zone, push=zoned.push,
                    start_pose=pose, result_pose=after,
                )
            )  # fmt: skip
            coverage.add(pose)
            pose = after
            out.pushes += 1
            t = time.perf_counter()
            out.push_s += t - started
            model = at_count(out.pushes) or model
            started = time.perf_counter()
    summary = coverage.summary()
    out.min_cell_share, out.min_yaw_bin_ratio = summary.min_cell_share, summary.min_yaw_bin_ratio
    return out


def held_out_set(config: str, folder: str, pushes: int, seed: int) -> int:
    """The held-out test set: `pushes` random pushes (thesis table 3.1) from an exploration of its own seed."""
    lab = load_lab_config(config)
    return explore(lab, Path(folder), "random", seed + TEST_SEED_OFFSET, pushes).pushes


def _test_data(folder: Path) -> PushData:

    return push_data(push_dataset.read_table(folder))


@dataclass
class _Announced:
    folder: Path | None = None
    model: PushPredictor | None = None
    stale: int = 0  # versions in a row without a real improvement (the stopping rule's count)


def run_one(spec: RunSpec, progress: Callable[[str, int], None] = lambda key, n: None) -> RunResult:
    """The run `spec` names (in a worker process of its own: one torch thread)."""
    import torch

    from services.learner.evaluation import evaluate
    from services.learner.model_runs import train_model
    from services.learner.online_learning import train_one
    from services.learner.training_data import load_training_data

    torch.set_num_threads(1)
    lab = load_lab_config(spec.config)
    cfg = learner_config(lab)
    w = cfg.rotation_weight_m_per_rad
    work = Path(spec.work)
    dataset, models = work / "dataset", work / "models"
    test = _test_data(Path(spec.test_set))
    result = RunResult(spec.strategy, spec.seed)
    state = _Announced()
    key = f"{spec.strategy} seed {spec.seed}"

    def at_count(n: int) -> PushPredictor | None:
        progress(key, n)
        if n not in spec.checkpoints:
            return None
        t0 = time.perf_counter()
        version, state.stale = train_one(cfg, dataset, models, state.folder, state.stale)
        online_m = offline_m = None
        if version.folder is not None:
            state.folder = version.folder
            state.model = PushPredictor(ma.load_artifact(version.folder))
            online_m = evaluate(state.model, test, w).se2_m
            if spec.offline_check:
                # the same pushes in the same parts (a split by `pushlab train`'s random draw differs by more
                # than the 10 % asked at 50-200 pushes), trained from scratch on every epoch: what the online
                # version's warm start and the dataset read while it grew changed
                data = load_training_data([dataset], cfg, filtered=False, stable_split=True)
                offline_m = evaluate(PushPredictor(train_model(cfg.online.model, data, cfg, cfg.seed).artifact),
                                     test, w).se2_m  # fmt: skip
        announced = state.model
        assert announced is not None  # the first version is always kept
        p = version.progress
        result.points.append(
            VersionPoint(
                pushes=n, accepted=p.accepted, reason=p.reason,
                announced_test_m=online_m if online_m is not None else evaluate(announced, test, w).se2_m,
                online_test_m=online_m, offline_test_m=offline_m, probe_spread_m=p.probe_spread_m,
                training_s=time.perf_counter() - t0,
            )
        )  # fmt: skip
        result.train_s += time.perf_counter() - t0
        return announced if version.folder is not None else None

    return explore(lab, dataset, spec.strategy, spec.seed, spec.pushes, at_count, result)
