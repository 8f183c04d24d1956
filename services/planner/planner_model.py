"""Which push model the planner uses: a given artifact folder, the newest artifact in the learner's models_dir,
(benchmarks and reports on a fresh clone train one on the repository's dataset fixture: services/tools/plan_bench/
fixture_model.py)."""

from __future__ import annotations

from pathlib import Path

from lab_config import LabConfig
from protocols.push_predictor import PushPredictor
from services.planner.push_controls import ControlMap
from services.planner.push_rollouts import PushModel


def newest_artifact(models_dir: Path) -> Path:
    """The newest artifact the planner can use: one of the thesis's inputs alone (a pose model is skipped)."""
    from protocols.model_shelf import ModelShelf

    shelf = ModelShelf(models_dir)
    shelf.scan()
    usable = [shelf.models[i] for i in shelf.order if not shelf.models[i].manifest.takes_pose]
    if not usable:
        shelf.get("")  # no model at all: its error
        raise LookupError(f"no model in {models_dir} without the box's pose as input (the planner cannot use those)")
    return usable[-1].folder


def push_model(lab: LabConfig, artifact: Path, cache_size: int = 100_000) -> PushModel:
    """The artifact as a model in the planner's control space (thesis 3.4.1)."""
    from services.planner.config import PlannerConfig

    cfg = lab.services.get("planner")
    cfg = cfg if isinstance(cfg, PlannerConfig) else PlannerConfig()
    controls = ControlMap(lab.cell.box.footprint, cfg.push_angle_limit_rad, cfg.push_distance_range_m)
    predictor = PushPredictor.load(artifact, cache_size)
    if predictor.takes_pose:
        # the rollouts repeat one transform along a path (thesis 3.4): a model whose push depends on where the
        # box is would need a prediction per step, which the planner does not make
        raise ValueError(f"model {predictor.model_id} takes the box's pose as input; the planner plans with models "
                         "of the thesis's inputs alone (train without --pose)")  # fmt: skip
    return PushModel(predictor, controls)
