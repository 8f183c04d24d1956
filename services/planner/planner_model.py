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
    """The newest artifact in `models_dir` (a model with the box's pose as input too: the rollouts then predict
    every step from where the box has got to)."""
    from protocols.model_shelf import ModelShelf

    shelf = ModelShelf(models_dir)
    shelf.scan()
    return shelf.get("").folder


def push_model(lab: LabConfig, artifact: Path, cache_size: int = 100_000) -> PushModel:
    """The artifact as a model in the planner's control space (thesis 3.4.1)."""
    from services.planner.config import PlannerConfig

    cfg = lab.services.get("planner")
    cfg = cfg if isinstance(cfg, PlannerConfig) else PlannerConfig()
    controls = ControlMap(lab.cell.box.footprint, cfg.push_angle_limit_rad, cfg.push_distance_range_m)
    return PushModel(PushPredictor.load(artifact, cache_size), controls)
