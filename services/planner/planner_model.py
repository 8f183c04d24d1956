"""Which push model the planner uses: a given artifact folder, the newest artifact in the learner's models_dir,
(benchmarks and reports on a fresh clone train one on the repository's dataset fixture: services/tools/plan_bench/
fixture_model.py)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from lab_config import LabConfig
from protocols.push_predictor import PushPredictor
from services.planner.push_controls import ControlMap
from services.planner.push_rollouts import PushModel

if TYPE_CHECKING:
    from services.planner.config import PlannerConfig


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
    return planner_push_model(PushPredictor.load(artifact, cache_size), lab, cfg)


def planner_push_model(predictor: PushPredictor, lab: LabConfig, cfg: PlannerConfig) -> PushModel:
    """A predictor in the planner's control space, with the chance constraint's quantile factor of `cfg`."""
    from services.planner.spread_margins import quantile_factor

    controls = ControlMap(lab.cell.box.footprint, cfg.push_angle_limit_rad, cfg.push_distance_range_m)
    factor = 0.0
    if cfg.spread_aware and predictor.has_uncertainty:
        factor = quantile_factor(cfg.spread_confidence_ratio, predictor.tail_dof)
    return PushModel(predictor, controls, spread_factor=factor)
